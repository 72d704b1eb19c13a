#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>

#include "selfview/eval/evaluate_points.h"

using namespace selfview;

namespace {
const std::string kPaper = std::string(SELFVIEW_SOURCE_DIR) + "/config/scenarios/paper.yaml";
}

TEST(EvaluatePoints, IteratedFourPointUpdateIsWithinTenPercentOfTheCrlb) {
  // The acceptance figure: 2000 trials, both cases, every axis.
  const Scenario s = load_scenario(kPaper);
  EvaluationOptions o;
  o.trials = 2000;
  const EvaluationReport r = evaluate_points(s, o);
  ASSERT_EQ(r.cases.size(), 2u);
  for (const auto& c : r.cases) {
    const AxisStats& it = c.methods.at("4P-I");
    EXPECT_EQ(it.failures, 0);
    const Eigen::Vector3d bound = c.crlb_m.at("4P");
    for (int a = 0; a < 3; ++a)
      EXPECT_NEAR(it.rms(a) / bound(a), 1.0, 0.10) << c.name << " axis " << a;
    // More points never hurt the bound; with 3 points it is worse in every axis, and so is 3P-U.
    for (int a = 0; a < 3; ++a) {
      EXPECT_LE(c.crlb_m.at("6P")(a), c.crlb_m.at("4P")(a) * (1.0 + 1e-9));
      EXPECT_GT(c.crlb_m.at("3P")(a), c.crlb_m.at("4P")(a));
    }
    EXPECT_GT(c.methods.at("3P-U").rms.norm(), c.methods.at("4P-U").rms.norm());
    // The exact update moves the TCP exactly as the paper's (it differs in orientation only).
    EXPECT_NEAR(c.methods.at("4P-E").rms.norm(), c.methods.at("4P-U").rms.norm(), 1e-12);
    EXPECT_LE(it.rms.norm(), c.methods.at("4P-U").rms.norm() * 1.01);
  }
  EXPECT_GT(std::abs(r.cases[1].mean_tcp_displacement_m.y()), 0.004);
  EXPECT_GT(r.cases[0].mean_tcp_displacement_m.x(), 0.0012);
}

TEST(EvaluatePoints, NoiseFreeTheIterationRemovesThePapersLinearisationError) {
  const Scenario s = load_scenario(kPaper);
  EvaluationOptions o;
  o.trials = 20;
  o.corner_sigma_px = 0.0;
  const EvaluationReport r = evaluate_points(s, o);
  for (const auto& c : r.cases) {
    EXPECT_LT(c.methods.at("4P-I").max_abs.maxCoeff(), 1e-9) << c.name;
    EXPECT_LT(c.methods.at("6P-I").max_abs.maxCoeff(), 1e-9) << c.name;
    EXPECT_GT(c.methods.at("4P-U").max_abs.maxCoeff(), 1e-7) << c.name;  // first order: a bias
  }
  // The bias is second order: the same turn three times larger gives about nine times the bias.
  Scenario one = s;
  one.cases.resize(1);
  one.cases[0].spread = 0.0;
  one.cases[0].axis_jitter_rad = 0.0;
  one.cases[0].tcp_displacement_m = 0.0005;
  Scenario three = one;
  three.cases[0].tcp_displacement_m = 0.0015;
  const double b1 = evaluate_points(one, o).cases[0].methods.at("4P-U").rms.norm();
  const double b3 = evaluate_points(three, o).cases[0].methods.at("4P-U").rms.norm();
  EXPECT_NEAR(b3 / b1, 9.0, 1.5);
}

TEST(EvaluatePoints, SameSeedSameNumbersOtherSeedOtherNumbers) {
  const Scenario s = load_scenario(kPaper);
  EvaluationOptions o;
  o.trials = 50;
  const auto a = to_json(evaluate_points(s, o));
  const auto b = to_json(evaluate_points(s, o));
  EXPECT_EQ(a, b);
  o.seed = 99;
  EXPECT_NE(to_json(evaluate_points(s, o)), a);
}

TEST(EvaluatePoints, JsonHasTheDocumentedShape) {
  const Scenario s = load_scenario(kPaper);
  EvaluationOptions o;
  o.trials = 10;
  const nlohmann::json j = to_json(evaluate_points(s, o));
  EXPECT_EQ(j["scenario"], "paper");
  ASSERT_EQ(j["cases"].size(), 2u);
  for (const auto& c : j["cases"]) {
    EXPECT_TRUE(c["name"].is_string());
    EXPECT_EQ(c["tcp_displacement_mm"].size(), 3u);
    for (const char* m : {"3P-U", "4P-U", "5P-U", "3P-E", "4P-E", "5P-E", "4P-I", "6P-I"}) {
      ASSERT_TRUE(c["methods"].contains(m)) << m;
      for (const char* k : {"mean_mm", "max_mm", "rms_mm"}) EXPECT_EQ(c["methods"][m][k].size(), 3u);
    }
    for (const char* set : {"3P", "4P", "5P", "6P"}) EXPECT_EQ(c["crlb_mm"][set].size(), 3u) << set;
  }
}

TEST(Cli, EvaluateWritesJsonAtomicallyAndReportsBadInput) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::path(::testing::TempDir()) / "selfview_cli";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const fs::path out = dir / "out.json";
  const std::string cmd = std::string(SELFVIEW_CLI) + " evaluate " + kPaper +
                          " --mode points --trials 5 --quiet --json " + out.string();
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  std::ifstream in(out);
  const nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_EQ(j["cases"][0]["methods"]["4P-U"]["trials"], 5);
  for (const auto& e : fs::directory_iterator(dir)) EXPECT_EQ(e.path(), out) << "left behind: " << e.path();

  // A bad scenario fails with a message naming the file, and leaves the old output alone.
  const fs::path bad = dir / "bad.yaml";
  std::ofstream(bad) << "version: 1\nname: x\n";
  const std::string err = (dir / "err.txt").string();
  const std::string bad_cmd = std::string(SELFVIEW_CLI) + " evaluate " + bad.string() + " --json " +
                              out.string() + " 2> " + err;
  EXPECT_NE(std::system(bad_cmd.c_str()), 0);
  std::ifstream e(err);
  const std::string msg((std::istreambuf_iterator<char>(e)), {});
  EXPECT_NE(msg.find(bad.string()), std::string::npos) << msg;
  EXPECT_NE(msg.find("seed"), std::string::npos) << msg;
  std::ifstream again(out);
  EXPECT_EQ(nlohmann::json::parse(again), j);
}

// The on-line commands end to end: selfview pose and track (`evaluate --mode images`: test_evaluate).
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>

#include <nlohmann/json.hpp>

#include "cli_run.h"
#include "test_files.h"
#include "paper_scenario.h"
#include "selfview/camera.h"
#include "synthetic.h"

namespace selfview {
namespace {

namespace fs = std::filesystem;

std::string tmpdir(const std::string& name) { return test::fresh_test_dir("selfview_online_cli_" + name).string(); }
int run(const std::string& args) { return test::run_cli_quietly(args); }
using test::read_json;

Eigen::Isometry3d pose_of(const nlohmann::json& m) {
  Eigen::Isometry3d T;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) T.matrix()(r, c) = m[size_t(r)][size_t(c)].get<double>();
  return T;
}

TEST(OnlineCli, PoseFromCsvForEveryMethod) {
  const std::string dir = tmpdir("pose");
  ASSERT_EQ(run("export-config " + test::paper_scenario_path() + " --out " + dir), 0);
  const Scenario& s = test::paper_scenario();
  std::mt19937_64 rng(91);
  const Eigen::Isometry3d T = test::random_motion(rng, 0.03, 0.003) * s.mount.cam_from_gripper();
  {
    std::ofstream csv(dir + "/pts.csv");
    csv << "X,Y,Z,u,v\n";
    for (const auto& g : s.gripper_points) {
      const auto px = *project(s.camera, T * g.in_gripper);
      char line[160];
      std::snprintf(line, sizeof line, "%.9f,%.9f,%.9f,%.9f,%.9f\n", g.in_gripper.x(), g.in_gripper.y(),
                    g.in_gripper.z(), px.x(), px.y());
      csv << line;
    }
  }
  for (const char* m : {"visp", "ippe", "sqpnp", "iterated"}) {
    const std::string out = dir + "/pose_" + m + ".json";
    ASSERT_EQ(run("pose --camera " + dir + "/camera.yaml --points " + dir + "/pts.csv --method " + m + " --json " + out), 0) << m;
    const auto j = read_json(out);
    EXPECT_LT((pose_of(j["cam_from_model"]).translation() - T.translation()).norm(), 1e-6) << m;
    EXPECT_LT(j["rms_px"].get<double>(), 1e-3) << m;
  }
  // A broken row is an error naming the file and the line.
  {
    std::ofstream csv(dir + "/bad.csv");
    csv << "0,0,0,1,2\n0.01,0,0,3\n";
  }
  const std::string cmd = std::string(SELFVIEW_CLI) + " pose --camera " + dir + "/camera.yaml --points " + dir +
                          "/bad.csv 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  ASSERT_TRUE(p);
  std::string msg;
  char buf[256];
  while (fgets(buf, sizeof buf, p)) msg += buf;
  EXPECT_NE(pclose(p), 0);
  EXPECT_NE(msg.find("bad.csv: line 2"), std::string::npos) << msg;
}

TEST(OnlineCli, TrackARenderedSequence) {
  // A drift ramped over 4 rendered frames, tracked from the exported
  // reference: every frame measured, within 0.1 mm of the renderer's truth.
  const std::string dir = tmpdir("track");
  const std::string sc = test::paper_scenario_path();
  ASSERT_EQ(run("export-config " + sc + " --out " + dir), 0);
  ASSERT_EQ(run("render " + sc + " --kind online --count 4 --case table2 --sequence --seed 5 --out " + dir), 0);
  std::string images;
  for (int i = 0; i < 4; ++i) images += " " + dir + "/online_000" + std::to_string(i) + ".png";
  const std::string out = dir + "/track.json";
  ASSERT_EQ(run("track --camera " + dir + "/camera.yaml --gripper " + dir + "/gripper.yaml --hand-eye " + dir +
                "/hand_eye.yaml" + images + " --json " + out),
            0);
  const auto j = read_json(out);
  ASSERT_EQ(j["frames"].size(), 4u);
  for (int i = 0; i < 4; ++i) {
    const auto& f = j["frames"][size_t(i)];
    for (const char* key : {"image", "mode", "cam_from_gripper", "delta_deg", "d_mm", "residual_px", "corners"})
      EXPECT_TRUE(f.contains(key)) << key;
    EXPECT_TRUE(f["measured"].get<bool>()) << f["reason"];
    const auto truth = read_json(dir + "/online_000" + std::to_string(i) + ".json");
    const double err = (pose_of(f["cam_from_gripper"]).translation() - pose_of(truth["cam_from_gripper"]).translation()).norm();
    EXPECT_LT(err, 1e-4) << "frame " << i;
    EXPECT_TRUE(f["corners"].contains("inner_left_front"));
  }
  EXPECT_GT(j["frames"][3]["delta_deg"].get<double>(), 1.0);  // the ramp reached table 2's drift
}

}  // namespace
}  // namespace selfview

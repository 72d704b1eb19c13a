// The AX = XB comparison (`selfview evaluate --mode axxb`): the simulated
// arm, the harness (with no kinematic error every AX = XB method recovers
// the mount), the AX = XB errors' growth with the arm's error, and the PCC's
// indifference to it. Every run is seeded.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <regex>
#include <sstream>

#include "selfview/eval/evaluate_axxb.h"
#include "selfview/lie.h"
#include "selfview/sim/arm.h"
#include "test_files.h"

using namespace selfview;

namespace {
const std::string kPaper = std::string(SELFVIEW_SOURCE_DIR) + "/config/scenarios/paper.yaml";

const calib::MethodErrors& method(const calib::AxxbRow& r, const std::string& name) {
  for (const auto& m : r.methods)
    if (m.method == name) return m;
  throw std::runtime_error("no method " + name);
}
}  // namespace

TEST(Arm, MatchesTheUrdfJointOrigins) {
  // urdf/puma_like.urdf is the description the ROS example publishes; the model must be its chain.
  std::ifstream in(std::string(SELFVIEW_SOURCE_DIR) + "/urdf/puma_like.urdf");
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string urdf = ss.str();
  const std::regex origin(R"re(<origin xyz="([-0-9.e ]+)" rpy="0 0 0"/>(<axis xyz="([-0-9 ]+)"/>)?)re");
  std::vector<std::vector<double>> xyz, axes;
  for (auto it = std::sregex_iterator(urdf.begin(), urdf.end(), origin); it != std::sregex_iterator(); ++it) {
    std::istringstream a((*it)[1].str()), b((*it)[3].str());
    std::vector<double> v(3), w(3);
    a >> v[0] >> v[1] >> v[2];
    xyz.push_back(v);
    if ((*it)[3].matched) {
      b >> w[0] >> w[1] >> w[2];
      axes.push_back(w);
    }
  }
  const sim::ArmModel arm = sim::puma_like_arm();
  ASSERT_EQ(xyz.size(), 7u);  // six joints and the flange
  ASSERT_EQ(axes.size(), 6u);
  for (size_t i = 0; i < 6; ++i)
    for (int k = 0; k < 3; ++k) {
      EXPECT_DOUBLE_EQ(arm.joints[i].origin_xyz_m(k), xyz[i][size_t(k)]) << "joint " << i + 1;
      EXPECT_DOUBLE_EQ(arm.joints[i].axis(k), axes[i][size_t(k)]) << "joint " << i + 1;
    }
  for (int k = 0; k < 3; ++k) EXPECT_DOUBLE_EQ(arm.flange_xyz_m(k), xyz[6][size_t(k)]);
}

TEST(Arm, InverseKinematicsReachesWhatForwardKinematicsGives) {
  const sim::ArmModel arm = sim::puma_like_arm();
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-0.4, 0.4);
  sim::ArmJoints home;
  home << 0.0, 0.5, 0.0, 0.0, 1.5, 0.0;
  for (int k = 0; k < 20; ++k) {
    sim::ArmJoints q = home;
    for (int j = 0; j < 6; ++j) q(j) += u(rng);
    const Eigen::Isometry3d target = arm.flange(q);
    const auto sol = sim::inverse_kinematics(arm, target, home);
    ASSERT_TRUE(sol) << k;
    const Eigen::Isometry3d got = arm.flange(*sol);
    EXPECT_LT((got.translation() - target.translation()).norm(), 1e-8);
    EXPECT_LT(rotation_angle(got.linear() * target.linear().transpose()), 1e-8);
  }
}

TEST(Arm, ErrorsScaleWithTheLevelAndVanishAtZero) {
  const sim::ArmModel arm = sim::puma_like_arm();
  sim::ArmJoints q;
  q << 0.1, 0.5, 0.0, 0.2, 1.5, -0.3;
  auto tcp_error = [&](double scale) {
    sim::KinematicErrorLevel l{"x", 0.03 * scale, 0.2 * scale, 0.02 * scale, 0.0};
    std::mt19937_64 rng(11);
    return (sim::perturbed_arm(arm, l, rng).flange(q).translation() - arm.flange(q).translation()).norm();
  };
  EXPECT_EQ(tcp_error(0.0), 0.0);
  const double e1 = tcp_error(1.0), e2 = tcp_error(2.0);
  EXPECT_GT(e1, 1e-5);
  EXPECT_LT(e1, 5e-3);
  EXPECT_NEAR(e2 / e1, 2.0, 0.05);  // first order in the error: the same draws, twice the size
}

TEST(ErrorStats, MeanAndNinetyFifthPercentileSkipFailures) {
  std::vector<double> v;
  for (int i = 1; i <= 21; ++i) v.push_back(i);
  v.push_back(std::nan(""));
  const calib::ErrorStats s = calib::error_stats(v);
  EXPECT_EQ(s.n, 21);
  EXPECT_DOUBLE_EQ(s.mean, 11.0);
  EXPECT_DOUBLE_EQ(s.p95, 20.0);  // position 0.95 * 20 = 19 -> the 20th value
  EXPECT_DOUBLE_EQ(s.max, 21.0);
}

TEST(EvaluateAxxb, WithoutKinematicErrorEveryAxxbMethodRecoversTheMount) {
  // The harness check: no arm error, no encoder noise; only the rendered
  // views' measurement noise is left. A convention error (gripper2base
  // against base2gripper, target2cam against cam2target, the result's
  // direction) would put the errors at centimetres.
  const Scenario s = load_scenario(kPaper);
  calib::AxxbEvaluationOptions o;
  o.trials = 3;
  o.seed = 5;
  o.views = 8;
  o.view_counts = {};
  o.levels = {calib::default_kinematic_levels().front()};
  ASSERT_EQ(o.levels[0].joint_offset_deg + o.levels[0].link_length_mm + o.levels[0].link_twist_deg +
                o.levels[0].encoder_deg,
            0.0);
  o.typical_level = 0;
  o.online = false;
  const calib::AxxbEvaluation e = calib::evaluate_axxb(s, o);
  ASSERT_EQ(e.by_level.size(), 1u);
  const calib::AxxbRow& r = e.by_level[0];
  EXPECT_EQ(r.views_lost, 0);
  EXPECT_DOUBLE_EQ(r.robot_tcp_mm.max, 0.0);
  ASSERT_EQ(r.methods.size(), 7u);
  for (const auto& m : r.methods) {
    EXPECT_EQ(m.failures, 0) << m.method;
    EXPECT_EQ(m.tcp_mm.n, 3) << m.method;
    EXPECT_LT(m.tcp_mm.max, 0.05) << m.method;
    EXPECT_LT(m.rot_deg.max, 0.02) << m.method;
  }
}

TEST(EvaluateAxxb, AxxbErrorsGrowWithTheArmsErrorAndThePccsDoNot) {
  const Scenario s = load_scenario(kPaper);
  calib::AxxbEvaluationOptions o;
  o.trials = 4;
  o.seed = 9;
  o.views = 6;
  o.view_counts = {};
  const auto all = calib::default_kinematic_levels();
  o.levels = {all[0], all[2], all[3], all[4]};  // none, calibrated, typical, uncalibrated
  o.typical_level = 0;
  o.online = false;
  const calib::AxxbEvaluation e = calib::evaluate_axxb(s, o);
  ASSERT_EQ(e.by_level.size(), 4u);
  for (size_t l = 1; l < e.by_level.size(); ++l)
    EXPECT_GT(e.by_level[l].robot_tcp_mm.mean, e.by_level[l - 1].robot_tcp_mm.mean);
  for (const auto& name : e.method_order) {
    if (name == "PCC (one image)") continue;
    for (size_t l = 1; l < e.by_level.size(); ++l) {
      const auto& lo = method(e.by_level[l - 1], name);
      const auto& hi = method(e.by_level[l], name);
      EXPECT_GT(hi.tcp_mm.mean, lo.tcp_mm.mean) << name << " level " << e.by_level[l].level;
      EXPECT_GT(hi.rot_deg.mean, lo.rot_deg.mean) << name << " level " << e.by_level[l].level;
    }
    // And at the arm's largest error it is far beyond the PCC's.
    EXPECT_GT(method(e.by_level.back(), name).tcp_mm.mean, 0.2) << name;
  }
  // The PCC's errors (independent images at each level) agree within their
  // scatter: no trend with the arm's error, which it never uses.
  auto mean_sd = [](const std::vector<double>& v) {
    double m = 0.0, q = 0.0;
    for (double x : v) m += x;
    m /= double(v.size());
    for (double x : v) q += (x - m) * (x - m);
    return std::make_pair(m, std::sqrt(q / double(v.size() - 1)));
  };
  const auto& p0 = method(e.by_level.front(), "PCC (one image)");
  for (const auto& row : e.by_level) {
    const auto& p = method(row, "PCC (one image)");
    EXPECT_EQ(p.failures, 0) << row.level;
    EXPECT_LT(p.tcp_mm.max, 0.05) << row.level;
    for (const auto* v : {&p.tcp_mm_per_trial, &p.rot_deg_per_trial}) {
      const auto* v0 = v == &p.tcp_mm_per_trial ? &p0.tcp_mm_per_trial : &p0.rot_deg_per_trial;
      const auto [m, sd] = mean_sd(*v);
      const auto [m0, sd0] = mean_sd(*v0);
      EXPECT_LT(std::abs(m - m0), 3.0 * std::sqrt((sd * sd + sd0 * sd0) / double(v->size()))) << row.level;
    }
  }
}

TEST(EvaluateAxxb, OnlinePartComparesOneFrameWithAFullRecalibration) {
  const Scenario s = load_scenario(kPaper);
  calib::AxxbEvaluationOptions o;
  o.trials = 2;
  o.seed = 3;
  o.views = 5;
  o.view_counts = {};
  o.levels = {calib::default_kinematic_levels()[3]};
  o.typical_level = 0;
  const calib::AxxbEvaluation e = calib::evaluate_axxb(s, o);
  ASSERT_EQ(e.online.size(), s.cases.size());
  for (const auto& c : e.online) {
    EXPECT_GT(c.tcp_displacement_mm, 0.5) << c.name;
    EXPECT_EQ(c.online.failures, 0) << c.name;
    EXPECT_LT(c.online.tcp_mm.max, 0.05) << c.name;
    ASSERT_EQ(c.axxb.size(), 6u);
    // The robot's motion: at least the settling time of every pose.
    EXPECT_GE(c.robot_motion_s_mean, o.views * o.settle_s);
    EXPECT_GT(c.axxb_compute_ms_median, 0.0);
    EXPECT_GT(c.online_ms_median, 0.0);
  }
  const nlohmann::json j = calib::to_json(e);
  EXPECT_EQ(j["mode"], "axxb");
  EXPECT_EQ(j["online"].size(), s.cases.size());
  EXPECT_TRUE(j["by_level"][0]["methods"][0].contains("tcp_mm"));
}

TEST(Cli, AxxbOptionsAreRefusedByTheOtherModes) {
  namespace fs = std::filesystem;
  const fs::path dir = selfview::test::fresh_test_dir("selfview_cli_axxb");
  const std::string err = (dir / "err.txt").string();
  const std::string cmd = std::string(SELFVIEW_CLI) + " evaluate " + kPaper + " --mode points --trials 2 --quiet --png " +
                          (dir / "x.png").string() + " 2> " + err;
  EXPECT_NE(std::system(cmd.c_str()), 0) << cmd;
  std::ifstream e(err);
  const std::string msg((std::istreambuf_iterator<char>(e)), {});
  EXPECT_NE(msg.find("--mode axxb"), std::string::npos) << msg;
  EXPECT_FALSE(fs::exists(dir / "x.png"));
}

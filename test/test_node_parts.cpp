// The node's ROS-free parts: the simulation timeline (parsing, composition,
// blackouts), the radiance cache (exact), the pose covariance for ROS
// (checked against finite perturbations) and the debug drawing.
#include <gtest/gtest.h>

#include <random>

#include <opencv2/imgproc.hpp>

#include "paper_scenario.h"
#include "selfview/io.h"
#include "selfview/lie.h"
#include "selfview/node/covariance.h"
#include "selfview/node/debug_draw.h"
#include "selfview/node/sim_source.h"
#include "selfview/sim/imaging.h"

namespace selfview::node {
namespace {

const char* kTimeline = R"(
version: 1
duration_s: 20
events:
  - {name: late, t_s: 8.0, type: disturb, axis_in_cam: [2, 0, 0], pivot_in_cam_m: [0, 0.03, -0.02], angle_rad: -0.0175, ramp_s: 0.5}
  - {name: early, t_s: 3.0, axis_in_cam: [0, 1, 0], pivot_in_cam_m: [0, 0, -0.02], angle_rad: 0.0035}
  - {name: unplugged, t_s: 11.0, type: blackout, duration_s: 2.0}
)";

TEST(SimTimeline, ParsesSortsAndComposes) {
  const SimTimeline tl = parse_sim_timeline(kTimeline, "t.yaml");
  ASSERT_EQ(tl.events.size(), 3u);
  EXPECT_EQ(tl.events[0].name, "early");
  EXPECT_EQ(tl.events[1].name, "late");
  EXPECT_NEAR(tl.events[1].axis_in_cam.norm(), 1.0, 1e-15);
  EXPECT_TRUE(tl.cam_new_from_cam(2.9).isApprox(Eigen::Isometry3d::Identity()));
  const Eigen::Isometry3d d1 = disturbance_cam_new_from_cam(Eigen::Vector3d::UnitY(), Eigen::Vector3d(0, 0, -0.02), 0.0035);
  EXPECT_TRUE(tl.cam_new_from_cam(3.0).isApprox(d1, 1e-14));
  EXPECT_TRUE(tl.cam_new_from_cam(7.9).isApprox(d1, 1e-14));
  // Half-way through the ramp: half the angle, applied after the first.
  const Eigen::Isometry3d half = disturbance_cam_new_from_cam(Eigen::Vector3d::UnitX(), Eigen::Vector3d(0, 0.03, -0.02), -0.00875);
  EXPECT_TRUE(tl.cam_new_from_cam(8.25).isApprox(half * d1, 1e-12));
  EXPECT_TRUE(tl.ramping(8.25));
  EXPECT_FALSE(tl.ramping(8.6));
  const Eigen::Isometry3d full = disturbance_cam_new_from_cam(Eigen::Vector3d::UnitX(), Eigen::Vector3d(0, 0.03, -0.02), -0.0175);
  EXPECT_TRUE(tl.cam_new_from_cam(9.0).isApprox(full * d1, 1e-12));
  EXPECT_NEAR(rotation_angle(tl.cam_new_from_cam(9.0).linear()), rotation_angle((full * d1).linear()), 1e-12);
  EXPECT_FALSE(tl.dark(10.99));
  EXPECT_TRUE(tl.dark(11.0));
  EXPECT_TRUE(tl.dark(12.99));
  EXPECT_FALSE(tl.dark(13.0));
  EXPECT_TRUE(tl.dark(20.0));  // past duration_s
}

TEST(SimTimeline, ErrorsNameFileAndKey) {
  auto msg = [](const std::string& text) {
    try {
      parse_sim_timeline(text, "tl.yaml");
    } catch (const FileError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_EQ(msg("version: 1\nevents:\n  - {t_s: 1, axis_in_cam: [0, 1], angle_rad: 0.01}\n"),
            "tl.yaml: events[0].axis_in_cam: must be 3 numbers");
  EXPECT_EQ(msg("version: 1\nevents:\n  - {t_s: 1, axis_in_cam: [0, 1, 0]}\n"), "tl.yaml: events[0].angle_rad: missing");
  EXPECT_EQ(msg("version: 1\nevents:\n  - {t_s: 1, type: explode}\n"),
            "tl.yaml: events[0].type: 'explode' is not one of disturb, blackout");
  EXPECT_EQ(msg("version: 1\nevents:\n  - {t_s: x, axis_in_cam: [0, 1, 0], angle_rad: 0}\n"),
            "tl.yaml: events[0].t_s: must be a number, got 'x'");
  EXPECT_EQ(msg("events: []\n"), "tl.yaml: version: missing (must be 1)");
  // A list or a map where a string belongs (found by fuzz_timeline): a FileError, not yaml-cpp's exception.
  EXPECT_EQ(msg("version: 1\nevents:\n  - {t_s: 1, type: [0, 0, 1]}\n"), "tl.yaml: events[0].type: must be a string");
  EXPECT_EQ(msg("version: 1\nevents:\n  - {name: {a: 1}, t_s: 1, type: blackout, duration_s: 1}\n"),
            "tl.yaml: events[0].name: must be a string");
  EXPECT_EQ(msg("version: 1\nevents:\n  - {t_s: 1, type: blackout}\n"), "tl.yaml: events[0].duration_s: missing");
  EXPECT_THROW(load_sim_timeline("/nonexistent/timeline.yaml"), FileError);
  // The shipped demo timeline parses.
  EXPECT_NO_THROW(load_sim_timeline(std::string(SELFVIEW_SOURCE_DIR) + "/config/sim/demo_timeline.yaml"));
}

TEST(SimSource, CachedFramesEqualFullRendersAndTruthFollowsTheTimeline) {
  const Scenario sc = test::paper_scenario();
  SimSourceOptions o;
  o.supersamples = 8;
  SimSource cached(sc, parse_sim_timeline(kTimeline, "t.yaml"), o);
  o.cache = false;
  SimSource full(sc, parse_sim_timeline(kTimeline, "t.yaml"), o);
  for (double t : {0.5, 1.0, 4.0, 8.2}) {
    const auto a = cached.frame(t, 17);
    const auto b = full.frame(t, 17);
    ASSERT_TRUE(a && b);
    EXPECT_EQ(cv::norm(a->grey, b->grey, cv::NORM_INF), 0.0) << t;
    EXPECT_TRUE(a->cam_from_gripper.isApprox(b->cam_from_gripper, 1e-15));
    EXPECT_TRUE(a->cam_from_gripper.isApprox(cached.truth(t), 1e-15));
  }
  // 0.5 and 1.0 share one render; 4.0 another; 8.2 ramps (rendered, not cached).
  EXPECT_EQ(cached.renders(), 3);
  EXPECT_EQ(full.renders(), 4);
  // Fresh noise per frame number.
  const auto c1 = cached.frame(1.0, 1), c2 = cached.frame(1.0, 2);
  EXPECT_GT(cv::norm(c1->grey, c2->grey, cv::NORM_L1), 0.0);
  EXPECT_FALSE(cached.frame(12.0, 3).has_value());  // blackout
  EXPECT_TRUE(cached.truth(0.0).isApprox(sc.mount.cam_from_gripper(), 1e-15));
}

TEST(SimSource, HoldsOneRadianceImageHoweverManySegmentsPass) {
  // A soak run slips the mount every 30 s for an hour: one image per segment
  // would grow the node by 1.8 MB a slip.
  std::string tl = "version: 1\nevents:\n";
  for (int k = 1; k <= 6; ++k)
    tl += "  - {name: s" + std::to_string(k) + ", t_s: " + std::to_string(k) +
          ", type: disturb, axis_in_cam: [0, 1, 0], pivot_in_cam_m: [0, 0, -0.02], angle_rad: " +
          (k % 2 ? "0.0035" : "-0.0035") + "}\n";
  SimSourceOptions o;
  o.supersamples = 2;
  const Scenario sc = test::paper_scenario();
  SimSource src(sc, parse_sim_timeline(tl, "t.yaml"), o);
  for (int k = 0; k <= 6; ++k) {
    ASSERT_TRUE(src.frame(k + 0.5, 1).has_value());
    ASSERT_TRUE(src.frame(k + 0.7, 2).has_value());  // the same segment: no new render
    EXPECT_EQ(src.cached_values(), size_t(sc.camera.width) * size_t(sc.camera.height)) << "after segment " << k;
  }
  EXPECT_EQ(src.renders(), 7);
}

TEST(RosPoseCovariance, MatchesFinitePerturbations) {
  std::mt19937_64 rng(7);
  std::normal_distribution<double> n(0.0, 1.0);
  const Scenario sc = test::paper_scenario();
  const Eigen::Isometry3d cam_from_gripper = sc.mount.cam_from_gripper();
  const Eigen::Isometry3d gripper_from_cam = cam_from_gripper.inverse();
  // The linear map the covariance uses, column by column, against Exp of a small xi.
  Eigen::Matrix<double, 6, 6> J_num;
  const double h = 1e-7;
  for (int i = 0; i < 6; ++i) {
    Vector6d xi = Vector6d::Zero();
    xi[i] = h;
    const Eigen::Isometry3d g_true = (motion_exp(xi) * cam_from_gripper).inverse();
    const Eigen::Vector3d dp = g_true.translation() - gripper_from_cam.translation();
    const Eigen::Vector3d dth = so3_log(g_true.linear() * gripper_from_cam.linear().transpose());
    J_num.col(i) << dp / h, dth / h;
  }
  Eigen::Matrix<double, 6, 6> A;
  for (int r = 0; r < 6; ++r)
    for (int c = 0; c < 6; ++c) A(r, c) = n(rng);
  const Eigen::Matrix<double, 6, 6> sigma = A * A.transpose() * 1e-8;
  const Eigen::Matrix<double, 6, 6> expected = J_num * sigma * J_num.transpose();
  const Eigen::Matrix<double, 6, 6> got = ros_pose_covariance(gripper_from_cam, sigma);
  EXPECT_LT((got - expected).norm(), 1e-6 * expected.norm()) << got << "\n\n" << expected;
  EXPECT_TRUE(got.isApprox(got.transpose(), 1e-12));
}

TEST(DebugDraw, DrawsPredictionsObservationsAndText) {
  const Scenario sc = test::paper_scenario();
  cv::Mat grey(sc.camera.height, sc.camera.width, CV_8UC1, cv::Scalar(100));
  const Eigen::Isometry3d T = sc.mount.cam_from_gripper();
  detect::CornerObservation used;
  used.name = "a";
  used.px = *project(sc.camera, T * sc.gripper_points[0].in_gripper);
  used.visible = true;
  const cv::Mat out = draw_debug_image(grey, sc.camera, sc.gripper_points, T, {used}, {"mode update"});
  ASSERT_EQ(out.type(), CV_8UC3);
  cv::Mat diff;
  cv::cvtColor(grey, diff, cv::COLOR_GRAY2BGR);
  EXPECT_GT(cv::norm(out, diff, cv::NORM_L1), 0.0);
  // The used corner's cross is green at its pixel.
  const cv::Vec3b c = out.at<cv::Vec3b>(static_cast<int>(std::lround(used.px.y())), static_cast<int>(std::lround(used.px.x())) + 3);
  EXPECT_GT(c[1], 150);
}

}  // namespace
}  // namespace selfview::node

// Exterior orientation (recalibration) and the jaw-opening Jacobian.
#include <gtest/gtest.h>

#include <random>

#include "paper_scenario.h"
#include "selfview/online/jaw.h"
#include "selfview/online/pose.h"
#include "synthetic.h"

namespace selfview {
namespace {

using online::RecalibrationMethod;

std::vector<Eigen::Vector2d> project_all(const CameraModel& cam, const Eigen::Isometry3d& T,
                                         const std::vector<Eigen::Vector3d>& pts, double sigma, std::mt19937_64& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  std::vector<Eigen::Vector2d> px;
  for (const auto& p : pts) px.push_back(*project(cam, T * p) + sigma * Eigen::Vector2d(n(rng), n(rng)));
  return px;
}

const RecalibrationMethod kAll[] = {RecalibrationMethod::kVisp, RecalibrationMethod::kIppe,
                                    RecalibrationMethod::kSqpnp, RecalibrationMethod::kIterated};

TEST(OnlinePose, ExactCorrespondencesGiveThePoseForEveryMethod) {
  std::mt19937_64 rng(61);
  const CameraModel cam = test::paper_camera();
  const auto all = test::paper_gripper_points();
  for (int trial = 0; trial < 10; ++trial) {
    const Eigen::Isometry3d T = test::random_motion(rng, 0.05, 0.004) * test::paper_cam_from_gripper();
    for (size_t n : {4u, 5u, 6u}) {
      const std::vector<Eigen::Vector3d> pts(all.begin(), all.begin() + long(n));
      const auto px = project_all(cam, T, pts, 0.0, rng);
      for (const auto m : kAll) {
        const auto r = online::solve_pose(cam, pts, px, m);
        ASSERT_TRUE(r.ok) << online::to_string(m) << ": " << r.reason;
        // The TCP to a micrometre: the linear starts are exact on exact data
        // up to the solvers' own tolerances.
        EXPECT_LT((r.cam_from_model.translation() - T.translation()).norm(), 1e-6) << online::to_string(m) << " n=" << n;
        EXPECT_LT(r.rms_px, 1e-3) << online::to_string(m);
      }
    }
  }
}

TEST(OnlinePose, IteratedIsNoWorseThanTheOthersUnderNoise) {
  // Gauss-Newton on the distorted pixels is the maximum-likelihood estimate:
  // its rms reprojection error is the smallest reachable (up to tolerance).
  std::mt19937_64 rng(62);
  const CameraModel cam = test::paper_camera();
  const auto pts = test::paper_gripper_points();
  for (int trial = 0; trial < 20; ++trial) {
    const Eigen::Isometry3d T = test::random_motion(rng, 0.05, 0.004) * test::paper_cam_from_gripper();
    const auto px = project_all(cam, T, pts, 0.3, rng);
    const auto it = online::solve_pose(cam, pts, px, RecalibrationMethod::kIterated);
    ASSERT_TRUE(it.ok) << it.reason;
    for (const auto m : kAll) {
      const auto r = online::solve_pose(cam, pts, px, m);
      ASSERT_TRUE(r.ok) << online::to_string(m) << ": " << r.reason;
      EXPECT_LE(it.rms_px, r.rms_px + 1e-9) << online::to_string(m);
    }
  }
}

TEST(OnlinePose, BadGeometryIsAStatusNotAPose) {
  const CameraModel cam = test::paper_camera();
  const auto pts = test::paper_gripper_points();
  std::mt19937_64 rng(63);
  const auto px = project_all(cam, test::paper_cam_from_gripper(), pts, 0.0, rng);
  for (const auto m : kAll) {
    // Three points.
    EXPECT_FALSE(online::solve_pose(cam, {pts[0], pts[1], pts[2]}, {px[0], px[1], px[2]}, m).ok);
    // Collinear: the front edge's three corners (inner_left, inner_right, outer_right are all at y = -8 mm).
    const auto r = online::solve_pose(cam, {pts[0], pts[1], pts[4], pts[5]}, {px[0], px[1], px[4], px[5]}, m);
    EXPECT_FALSE(r.ok) << online::to_string(m);
    EXPECT_FALSE(r.reason.empty());
  }
  EXPECT_THROW(online::solve_pose(cam, pts, {px[0]}, RecalibrationMethod::kVisp), std::invalid_argument);
  EXPECT_EQ(online::parse_recalibration_method("sqpnp"), RecalibrationMethod::kSqpnp);
  EXPECT_THROW(online::parse_recalibration_method("epnp"), std::invalid_argument);
}

TEST(OnlinePose, CovarianceMatchesTheScatter) {
  // The reported covariance of the TCP agrees with the Monte-Carlo scatter.
  std::mt19937_64 rng(64);
  const CameraModel cam = test::paper_camera();
  const auto pts = test::paper_gripper_points();
  const Eigen::Isometry3d T = test::paper_cam_from_gripper();
  const double sigma = 0.2;
  online::PoseOptions po;
  po.sigma_px = sigma;
  Eigen::Vector3d var = Eigen::Vector3d::Zero(), pred = Eigen::Vector3d::Zero();
  const int n = 400;
  for (int i = 0; i < n; ++i) {
    const auto r = online::solve_pose(cam, pts, project_all(cam, T, pts, sigma, rng), RecalibrationMethod::kIterated, po);
    ASSERT_TRUE(r.ok);
    var += (r.cam_from_model.translation() - T.translation()).cwiseAbs2();
    pred += point_covariance(r.covariance, r.cam_from_model.translation()).diagonal();
  }
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(std::sqrt(var(k) / n), std::sqrt(pred(k) / n), 0.15 * std::sqrt(pred(k) / n)) << k;
}

TEST(OnlineJaw, JacobianMatchesCentralDifferences) {
  std::mt19937_64 rng(65);
  const CameraModel cam = test::paper_camera();
  const Scenario& s = test::paper_scenario();
  const auto dirs = online::opening_directions(s.gripper_points);
  for (int trial = 0; trial < 5; ++trial) {
    const Eigen::Isometry3d base = test::random_motion(rng, 0.03, 0.003) * test::paper_cam_from_gripper();
    const Eigen::Isometry3d M = test::random_motion(rng, 0.01, 0.002);
    const double o0 = s.fingers.opening_m, o = o0 + 0.004 * (trial - 2);
    const auto g = online::points_for_opening(s.gripper_points, o0, o);
    const auto J = online::motion_opening_jacobian(cam, M, base, g, dirs);
    ASSERT_TRUE(J);
    const auto f = [&](const Eigen::VectorXd& x) {
      const Eigen::Isometry3d Mx = motion_exp(x.head<6>()) * M;
      const auto gx = online::points_for_opening(s.gripper_points, o0, o + x(6));
      Eigen::VectorXd out(2 * gx.size());
      for (size_t i = 0; i < gx.size(); ++i) out.segment<2>(2 * i) = *project(cam, Mx * (base * gx[i]));
      return out;
    };
    const Eigen::MatrixXd Jn = test::numeric_jacobian(f, Eigen::VectorXd::Zero(7), 1e-7);
    EXPECT_LT(test::rel_error(*J, Jn), 1e-5) << "trial " << trial;
  }
}

TEST(OnlineJaw, JointSolveRecoversMotionAndOpening) {
  std::mt19937_64 rng(66);
  const CameraModel cam = test::paper_camera();
  const Scenario& s = test::paper_scenario();
  const double o0 = s.fingers.opening_m;
  const Eigen::Isometry3d base = test::paper_cam_from_gripper();
  for (int trial = 0; trial < 5; ++trial) {
    const Eigen::Isometry3d M = test::random_motion(rng, 0.01, 0.002);
    const double o = o0 + 0.003 * (trial - 2);
    const auto g = online::points_for_opening(s.gripper_points, o0, o);
    std::vector<Eigen::Vector2d> px;
    for (const auto& p : g) px.push_back(*project(cam, M * (base * p)));
    const auto est = online::refine_motion_and_opening(cam, base, s.gripper_points, o0, px,
                                                       Eigen::Isometry3d::Identity(), o0);
    ASSERT_TRUE(est.motion.ok()) << to_string(est.motion.status);
    EXPECT_NEAR(est.opening_m, o, 1e-9);
    EXPECT_LT(((est.motion.cam_new_from_cam * base).translation() - (M * base).translation()).norm(), 1e-9);
  }
}

// The joint solve with point weights: weights of I are no weights, and weights of k I move
// nothing but scale the covariance that a given sigma_px reports by 1/k.
TEST(OnlineJaw, PointWeightsInTheJointSolve) {
  std::mt19937_64 rng(67);
  std::normal_distribution<double> nd(0.0, 1.0);
  const CameraModel cam = test::paper_camera();
  const Scenario& s = test::paper_scenario();
  const double o0 = s.fingers.opening_m;
  const Eigen::Isometry3d base = test::paper_cam_from_gripper();
  const Eigen::Isometry3d M = test::random_motion(rng, 0.01, 0.002);
  const auto g = online::points_for_opening(s.gripper_points, o0, o0 + 0.002);
  std::vector<Eigen::Vector2d> px;
  for (const auto& p : g) px.push_back(*project(cam, M * (base * p)) + 0.05 * Eigen::Vector2d(nd(rng), nd(rng)));
  IterationOptions plain;
  plain.sigma_px = 0.05;
  IterationOptions ones = plain, fours = plain, turned = plain;
  ones.point_weights.assign(g.size(), Eigen::Matrix2d::Identity());
  fours.point_weights.assign(g.size(), 4.0 * Eigen::Matrix2d::Identity());
  turned.point_weights.assign(g.size(), Eigen::Matrix2d::Identity());
  turned.point_weights[1] << 9.0, 2.0, 2.0, 1.0;
  const auto solve = [&](const IterationOptions& io) {
    return online::refine_motion_and_opening(cam, base, s.gripper_points, o0, px, Eigen::Isometry3d::Identity(), o0,
                                             io);
  };
  const auto a = solve(plain), b = solve(ones), c = solve(fours), d = solve(turned);
  ASSERT_TRUE(a.motion.ok() && b.motion.ok() && c.motion.ok() && d.motion.ok());
  EXPECT_LT((a.motion.cam_new_from_cam.matrix() - b.motion.cam_new_from_cam.matrix()).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_NEAR(a.opening_m, b.opening_m, 1e-12);
  EXPECT_LT((a.motion.cam_new_from_cam.matrix() - c.motion.cam_new_from_cam.matrix()).cwiseAbs().maxCoeff(), 1e-10);
  EXPECT_LT((0.25 * a.motion.covariance - c.motion.covariance).cwiseAbs().maxCoeff(),
            1e-9 * a.motion.covariance.cwiseAbs().maxCoeff());
  EXPECT_NEAR(0.5 * a.opening_sigma_m, c.opening_sigma_m, 1e-9 * a.opening_sigma_m);
  // A weight that is not I moves the estimate (it is used).
  EXPECT_GT((a.motion.cam_new_from_cam.matrix() - d.motion.cam_new_from_cam.matrix()).cwiseAbs().maxCoeff(), 1e-9);
  IterationOptions short_w = plain;
  short_w.point_weights.assign(g.size() - 1, Eigen::Matrix2d::Identity());
  EXPECT_THROW(solve(short_w), std::invalid_argument);
}

}  // namespace
}  // namespace selfview

// The on-line calibrator on simulated corner observations (fast) and on a
// few rendered frames.
#include <gtest/gtest.h>

#include <random>

#include <Eigen/Eigenvalues>

#include "paper_scenario.h"
#include "selfview/differential.h"
#include "selfview/io.h"
#include "selfview/online/calibrator.h"
#include "selfview/online/jaw.h"
#include "selfview/online/options_file.h"
#include "selfview/sim/self_viewing.h"
#include "synthetic.h"
#include "test_files.h"

namespace selfview {
namespace {

using online::OnlineCalibrator;
using online::OnlineMode;
using online::OnlineOptions;
using online::OnlineResult;

const Scenario& S() { return test::paper_scenario(); }

/// Observations of every gripper point at cam_from_gripper T with pixel noise;
/// `hide` lists indices left out (occluded).
std::vector<detect::CornerObservation> observe(const Eigen::Isometry3d& T, double sigma, std::mt19937_64& rng,
                                               const std::vector<int>& hide = {}, double opening = 0.0) {
  std::normal_distribution<double> n(0.0, 1.0);
  const auto g = online::points_for_opening(S().gripper_points, S().fingers.opening_m,
                                            opening > 0.0 ? opening : S().fingers.opening_m);
  std::vector<detect::CornerObservation> out;
  for (size_t i = 0; i < g.size(); ++i) {
    detect::CornerObservation o;
    o.name = S().gripper_points[i].name;
    o.px = *project(S().camera, T * g[i]) + sigma * Eigen::Vector2d(n(rng), n(rng));
    o.visible = std::find(hide.begin(), hide.end(), int(i)) == hide.end();
    out.push_back(o);
  }
  return out;
}

OnlineCalibrator make(const OnlineOptions& o = {}) {
  return OnlineCalibrator(S().camera, S().gripper_points, S().fingers, S().mount.cam_from_gripper(), o);
}

/// A camera drift moving the TCP by about `tcp_mm` (turn about the case's pivot).
Eigen::Isometry3d drifted(double tcp_mm, const Eigen::Vector3d& axis = Eigen::Vector3d(0.3, -1.0, 0.1)) {
  const Eigen::Isometry3d ref = S().mount.cam_from_gripper();
  const Eigen::Vector3d pivot(0.0, -0.010, -0.025);
  const double angle = angle_for_displacement(axis.normalized(), pivot, ref.translation(), tcp_mm * 1e-3);
  return disturbance_cam_new_from_cam(axis.normalized(), pivot, angle) * ref;
}

double tcp_error_mm(const OnlineResult& r, const Eigen::Isometry3d& truth) {
  return (r.cam_from_gripper.translation() - truth.translation()).norm() * 1e3;
}

/// 5 sigma of the 3D TCP error the CRLB allows for the given points.
double tolerance_mm(const Eigen::Isometry3d& truth, double sigma, const std::vector<int>& idx = {0, 1, 2, 3, 4, 5}) {
  std::vector<Eigen::Vector3d> pts;
  for (int i : idx) pts.push_back(S().gripper_points[size_t(i)].in_gripper);
  const auto cov = crlb_tcp_covariance(S().camera, truth, pts, sigma);
  return 5.0 * std::sqrt(cov->trace()) * 1e3;
}

TEST(OnlineCalibrator, TracksADisturbedSequenceWithinTolerance) {
  std::mt19937_64 rng(71);
  auto cal = make();
  const double sigma = 0.05;
  int recalibrations = 0;
  for (int k = 0; k <= 30; ++k) {
    const Eigen::Isometry3d truth = drifted(5.0 * k / 30.0);  // a slow drift to 5 mm
    const OnlineResult r = cal.process_observations(observe(truth, sigma, rng), 0.04 * k);
    ASSERT_TRUE(r.measured) << "frame " << k << ": " << r.reason;
    EXPECT_EQ(r.corners_used, 6);
    EXPECT_LT(tcp_error_mm(r, truth), tolerance_mm(truth, sigma)) << "frame " << k;
    EXPECT_LT(r.residual_px, 4 * sigma);
    recalibrations += r.mode == OnlineMode::kRecalibrate;
    // The reported drift relative to the reference follows the truth.
    const Eigen::Isometry3d drift = truth * S().mount.cam_from_gripper().inverse();
    const double d_sigma_mm = std::sqrt(r.covariance.bottomRightCorner<3, 3>().trace()) * 1e3;
    EXPECT_GT(d_sigma_mm, 0.0);
    EXPECT_NEAR(r.d_mm, drift.translation().norm() * 1e3, 5.0 * d_sigma_mm) << "frame " << k;
  }
  // A slow drift past the limits recalibrates, but not on every frame.
  EXPECT_LE(recalibrations, 3);
}

TEST(OnlineCalibrator, SuddenLargeDriftRecalibratesOnceThenUpdates) {
  std::mt19937_64 rng(72);
  auto cal = make();
  const double sigma = 0.05;
  const Eigen::Isometry3d rest = drifted(0.2), jumped = drifted(8.0, Eigen::Vector3d(1.0, 0.1, 0.0));
  std::vector<OnlineMode> modes;
  for (int k = 0; k < 12; ++k) {
    const Eigen::Isometry3d truth = k < 4 ? rest : jumped;
    const OnlineResult r = cal.process_observations(observe(truth, sigma, rng), 0.04 * k);
    ASSERT_TRUE(r.measured) << "frame " << k << ": " << r.reason;
    EXPECT_LT(tcp_error_mm(r, truth), tolerance_mm(truth, sigma)) << "frame " << k;
    modes.push_back(r.mode);
  }
  for (int k = 0; k < 12; ++k)
    EXPECT_EQ(modes[size_t(k)], k == 4 ? OnlineMode::kRecalibrate : OnlineMode::kUpdate) << "frame " << k;
  // The recalibrated pose is the new base: the reported drift stays the jump's.
  const Eigen::Isometry3d drift = jumped * S().mount.cam_from_gripper().inverse();
  const double angle_deg = rotation_angle(drift.linear()) * 180.0 / M_PI;
  EXPECT_GT(angle_deg, 2.0);
  // Within 5 sigma of the reported covariance (the step: of two estimates).
  const OnlineResult& last = cal.last_result();
  const double rot_sigma_deg = std::sqrt(last.covariance.topLeftCorner<3, 3>().trace()) * 180.0 / M_PI;
  const double d_sigma_mm = std::sqrt(last.covariance.bottomRightCorner<3, 3>().trace()) * 1e3;
  EXPECT_NEAR(last.delta_deg, angle_deg, 5.0 * rot_sigma_deg);
  EXPECT_NEAR(last.d_mm, drift.translation().norm() * 1e3, 5.0 * d_sigma_mm);
  EXPECT_LT(last.step_delta_deg, 5.0 * std::sqrt(2.0) * rot_sigma_deg);
  EXPECT_LT(rot_sigma_deg, 0.05);
}

TEST(OnlineCalibrator, OcclusionDegradesFromFourToThreePointsToHold) {
  std::mt19937_64 rng(73);
  OnlineOptions o;
  o.stale_after_s = 0.1;
  o.lost_after_s = 0.3;
  auto cal = make(o);
  const double sigma = 0.05;
  const Eigen::Isometry3d truth = drifted(1.5);
  // Only the four inner corners are visible; then one, two, three of them are hidden.
  const std::vector<std::vector<int>> hide = {{4, 5}, {4, 5, 0}, {4, 5, 0, 1}, {4, 5, 0, 1, 2}};
  OnlineResult r = cal.process_observations(observe(truth, sigma, rng, hide[0]), 0.0);
  ASSERT_TRUE(r.measured) << r.reason;
  EXPECT_EQ(r.corners_used, 4);
  EXPECT_LT(tcp_error_mm(r, truth), tolerance_mm(truth, sigma, {0, 1, 2, 3}));
  r = cal.process_observations(observe(truth, sigma, rng, hide[1]), 0.04);
  ASSERT_TRUE(r.measured) << r.reason;
  EXPECT_EQ(r.corners_used, 3);
  EXPECT_EQ(r.mode, OnlineMode::kUpdate);
  EXPECT_LT(tcp_error_mm(r, truth), tolerance_mm(truth, sigma, {1, 2, 3}));
  const Eigen::Isometry3d last = cal.estimate();
  double t = 0.08;
  for (int h : {2, 3}) {
    for (int k = 0; k < 4; ++k, t += 0.04) {
      // The held transform is exactly the last measured one, whatever the
      // (far off) remaining corners say.
      r = cal.process_observations(observe(drifted(6.0), sigma, rng, hide[size_t(h)]), t);
      EXPECT_FALSE(r.measured);
      EXPECT_TRUE(r.mode == OnlineMode::kHold || r.mode == OnlineMode::kLost);
      EXPECT_TRUE(r.cam_from_gripper.isApprox(last, 0.0));
      EXPECT_FALSE(r.reason.empty());
      EXPECT_EQ(r.stale, t - 0.04 > o.stale_after_s + 1e-12) << t;
    }
  }
  EXPECT_EQ(r.mode, OnlineMode::kLost);  // 0.36 s > lost_after_s since the last measurement
  // Visible again: measured at once.
  r = cal.process_observations(observe(truth, sigma, rng), t);
  EXPECT_TRUE(r.measured);
  EXPECT_FALSE(r.stale);
}

// With sigma_px <= 0 the noise comes from the residual, which three corners
// (six equations, six unknowns) cannot give: the frame is held, never
// reported as measured with a made-up (zero) covariance.
TEST(OnlineCalibrator, NoCovarianceNoMeasurement) {
  std::mt19937_64 rng(79);
  OnlineOptions o;
  o.sigma_px = -1.0;
  auto cal = make(o);
  const Eigen::Isometry3d truth = drifted(0.2);
  OnlineResult r = cal.process_observations(observe(truth, 0.05, rng, {4, 5, 0}), 0.0);
  EXPECT_FALSE(r.measured) << "3 corners with an estimated sigma gave covariance diagonal "
                           << r.covariance.diagonal().transpose();
  EXPECT_EQ(r.mode, OnlineMode::kHold);
  EXPECT_NE(r.reason.find("covariance"), std::string::npos) << r.reason;
  // With redundancy the residual gives a covariance: measured, positive definite.
  r = cal.process_observations(observe(truth, 0.05, rng), 0.04);
  ASSERT_TRUE(r.measured) << r.reason;
  EXPECT_TRUE(r.covariance.allFinite());
  using Solver = Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>>;
  EXPECT_GT(Solver(r.covariance).eigenvalues().minCoeff(), 0.0);
}

TEST(OnlineCalibrator, CorruptedCornerIsGatedOut) {
  std::mt19937_64 rng(74);
  const double sigma = 0.05;
  const Eigen::Isometry3d truth = drifted(2.0);
  for (const double shift : {2.0, 8.0, 200.0}) {
    for (int bad = 0; bad < 6; ++bad) {
      auto cal = make();
      auto obs = observe(truth, sigma, rng);
      obs[size_t(bad)].px += Eigen::Vector2d(shift * 0.6, -shift * 0.8);
      const OnlineResult r = cal.process_observations(obs, 0.0);
      ASSERT_TRUE(r.measured) << r.reason;
      EXPECT_EQ(r.corners_used, 5) << "shift " << shift << " corner " << bad;
      EXPECT_FALSE(r.corners[size_t(bad)].visible);
      EXPECT_NE(r.corners[size_t(bad)].reason.find("gated"), std::string::npos);
      EXPECT_LT(tcp_error_mm(r, truth), tolerance_mm(truth, sigma)) << "shift " << shift << " corner " << bad;
    }
  }
}

TEST(OnlineCalibrator, JawOpeningChangesAndTheEstimateStaysPut) {
  std::mt19937_64 rng(75);
  const double sigma = 0.05;
  const Eigen::Isometry3d truth = drifted(1.0);
  const double o0 = S().fingers.opening_m;
  OnlineOptions joint;
  joint.estimate_jaw_opening = true;
  auto given = make(), estimated = make(joint), ignorant = make();
  double worst_ignorant = 0.0;
  for (int k = 0; k < 10; ++k) {
    const double opening = o0 + 0.002 * k;  // the jaw opens 18 mm; the camera does not move
    const auto obs = observe(truth, sigma, rng, {}, opening);
    const OnlineResult rg = given.process_observations(obs, 0.04 * k, opening);
    const OnlineResult re = estimated.process_observations(obs, 0.04 * k);
    const OnlineResult ri = ignorant.process_observations(obs, 0.04 * k);
    ASSERT_TRUE(rg.measured && re.measured) << rg.reason << " / " << re.reason;
    EXPECT_LT(tcp_error_mm(rg, truth), tolerance_mm(truth, sigma)) << k;
    EXPECT_LT(tcp_error_mm(re, truth), 2.0 * tolerance_mm(truth, sigma)) << k;
    EXPECT_NEAR(re.jaw_opening_m, opening, 2e-4) << k;
    EXPECT_DOUBLE_EQ(rg.jaw_opening_m, opening);
    if (ri.measured) worst_ignorant = std::max(worst_ignorant, tcp_error_mm(ri, truth));
  }
  // Not telling the calibrator would have moved the estimate (or been gated).
  EXPECT_GT(worst_ignorant, 5.0 * tolerance_mm(truth, sigma));
}

TEST(OnlineCalibrator, FilterBeatsTheSingleFrameAndResetsOnAJump) {
  std::mt19937_64 rng(76);
  const double sigma = 0.1;
  OnlineOptions f;
  f.filter = true;
  f.sigma_px = sigma;
  f.filter_time_constant_s = 100.0;
  f.update_limit_deg = f.recalibrate_limit_deg = 5.0;  // this test is about the filter: no recalibration
  f.update_limit_mm = f.recalibrate_limit_mm = 20.0;
  OnlineOptions plain = f;
  plain.filter = false;
  const std::vector<int> hide = {4, 5};  // the 4P set
  double ss_single = 0.0, ss_filtered = 0.0;
  const int sequences = 40, frames = 16;
  for (int s = 0; s < sequences; ++s) {
    const Eigen::Isometry3d truth = drifted(1.5);
    auto single = make(plain), filtered = make(f);
    OnlineResult rs, rf;
    for (int k = 0; k < frames; ++k) {
      const auto obs = observe(truth, sigma, rng, hide);
      rs = single.process_observations(obs, 0.04 * k);
      rf = filtered.process_observations(obs, 0.04 * k);
    }
    EXPECT_TRUE(rf.filtered);
    EXPECT_EQ(rf.mode, OnlineMode::kUpdate);
    ss_single += std::pow(tcp_error_mm(rs, truth), 2);
    ss_filtered += std::pow(tcp_error_mm(rf, truth), 2);
    // The reported covariance shrinks with the frames.
    EXPECT_LT(rf.tcp_covariance.trace(), 0.2 * rs.tcp_covariance.trace());
  }
  // 16 frames: 1/4 of the single-frame error in theory; demand 1/2.
  EXPECT_LT(std::sqrt(ss_filtered / sequences), 0.5 * std::sqrt(ss_single / sequences));

  // A jump of the camera resets the filter: the next estimate is the new pose's.
  auto cal = make(f);
  const Eigen::Isometry3d a = drifted(1.0), b = drifted(2.5);
  for (int k = 0; k < 10; ++k) cal.process_observations(observe(a, sigma, rng, hide), 0.04 * k);
  const OnlineResult r = cal.process_observations(observe(b, sigma, rng, hide), 0.4);
  ASSERT_TRUE(r.measured);
  EXPECT_FALSE(r.filtered);
  EXPECT_LT(tcp_error_mm(r, b), tolerance_mm(b, sigma, {0, 1, 2, 3}));
}

// Corners whose predicted covariances differ (a back corner known well only across its tip
// edge) weigh by them in the iterated update: the TCP error falls against equal weights, on the
// 4P set and on all six, and an observation without a covariance weighs as before.
TEST(OnlineCalibrator, CornersWeighByTheirOwnCovariance) {
  std::mt19937_64 rng(79);
  std::normal_distribution<double> nd(0.0, 1.0);
  const double sigma = 0.05;
  std::vector<Eigen::Matrix2d> covs(S().gripper_points.size(), sigma * sigma * Eigen::Matrix2d::Identity());
  covs[2] = Eigen::Vector2d(0.4, 8.0).asDiagonal() * (sigma * sigma);
  covs[3] = Eigen::Vector2d(0.5, 6.0).asDiagonal() * (sigma * sigma);
  OnlineOptions weighted;
  weighted.sigma_px = sigma;
  weighted.update_limit_deg = weighted.recalibrate_limit_deg = 5.0;  // updates only
  weighted.update_limit_mm = weighted.recalibrate_limit_mm = 20.0;
  weighted.max_corner_std_sigmas = 10.0;
  OnlineOptions plain = weighted;
  plain.weigh_corners_by_covariance = false;
  for (const std::vector<int>& hide : {std::vector<int>{4, 5}, std::vector<int>{}}) {
    double ss_w = 0.0, ss_p = 0.0;
    const int trials = 300;
    for (int t = 0; t < trials; ++t) {
      const Eigen::Isometry3d truth = drifted(1.0);
      auto obs = observe(truth, 0.0, rng, hide);
      for (size_t i = 0; i < obs.size(); ++i) {
        obs[i].px += covs[i].llt().matrixL() * Eigen::Vector2d(nd(rng), nd(rng));
        obs[i].quality.covariance_px2 = covs[i];
      }
      const OnlineResult rw = make(weighted).process_observations(obs, 0.0);
      const OnlineResult rp = make(plain).process_observations(obs, 0.0);
      ASSERT_TRUE(rw.measured && rp.measured) << rw.reason << " / " << rp.reason;
      ss_w += std::pow(tcp_error_mm(rw, truth), 2);
      ss_p += std::pow(tcp_error_mm(rp, truth), 2);
    }
    // 0.75 measured on the 4P set; ignoring the weights gives 1.
    EXPECT_LT(ss_w, 0.85 * ss_p) << hide.size() << " hidden: weighted " << std::sqrt(ss_w / trials)
                                << " mm, equal weights " << std::sqrt(ss_p / trials) << " mm";
  }
  // Without covariances (zero: an observation that has none) both agree exactly.
  const Eigen::Isometry3d truth = drifted(1.0);
  const auto obs = observe(truth, sigma, rng);
  const OnlineResult a = make(weighted).process_observations(obs, 0.0), b = make(plain).process_observations(obs, 0.0);
  ASSERT_TRUE(a.measured && b.measured);
  EXPECT_LT((a.cam_from_gripper.matrix() - b.cam_from_gripper.matrix()).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(OnlineCalibrator, UpdateMethodsAgreeForSmallDrift) {
  // The paper's first-order update and the exact one are within their
  // second-order error of the iterated one at a small drift.
  std::mt19937_64 rng(77);
  const Eigen::Isometry3d truth = drifted(0.5);
  const auto obs = observe(truth, 0.0, rng);
  for (const auto m : {online::UpdateMethod::kFirstOrder, online::UpdateMethod::kExact, online::UpdateMethod::kIterated}) {
    OnlineOptions o;
    o.update_method = m;
    auto cal = make(o);
    const OnlineResult r = cal.process_observations(obs, 0.0);
    ASSERT_TRUE(r.measured) << online::to_string(m);
    EXPECT_EQ(r.mode, OnlineMode::kUpdate);
    EXPECT_LT(tcp_error_mm(r, truth), m == online::UpdateMethod::kIterated ? 1e-6 : 0.02) << online::to_string(m);
  }
}

TEST(OnlineCalibrator, OptionsResetAndReference) {
  OnlineOptions bad;
  bad.recalibrate_limit_mm = bad.update_limit_mm - 1.0;
  EXPECT_THROW(make(bad), std::invalid_argument);
  bad = {};
  bad.min_corners = 2;
  EXPECT_THROW(make(bad), std::invalid_argument);
  EXPECT_THROW(online::parse_update_method("second_order"), std::invalid_argument);
  std::vector<GripperPoint> not_corner = S().gripper_points;
  not_corner[0].in_gripper.x() = 0.0;
  EXPECT_THROW(OnlineCalibrator(S().camera, not_corner, S().fingers, S().mount.cam_from_gripper()),
               std::invalid_argument);

  std::mt19937_64 rng(78);
  auto cal = make();
  const Eigen::Isometry3d truth = drifted(2.0);
  cal.process_observations(observe(truth, 0.0, rng), 0.0);
  EXPECT_LT((cal.estimate().translation() - truth.translation()).norm(), 1e-8);
  cal.reset();
  EXPECT_TRUE(cal.estimate().isApprox(S().mount.cam_from_gripper()));
  cal.set_reference(truth);
  EXPECT_TRUE(cal.estimate().isApprox(truth));
  OnlineOptions o;
  o.update_method = online::UpdateMethod::kExact;
  cal.set_options(o);
  EXPECT_EQ(cal.options().update_method, online::UpdateMethod::kExact);
  bad = {};
  bad.sigma_px = std::nan("");
  EXPECT_THROW(cal.set_options(bad), std::invalid_argument);
  EXPECT_THROW(cal.process(cv::Mat(), 0.0), std::invalid_argument);
  std::vector<detect::CornerObservation> unknown(1);
  unknown[0].name = "thumb";
  EXPECT_THROW(cal.process_observations(unknown, 0.0), std::invalid_argument);
}

TEST(OnlineCalibrator, OptionsFileRoundTripAndErrors) {
  OnlineOptions o;
  o.update_limit_mm = 1.25;
  o.recalibrate_limit_mm = 2.5;
  o.update_method = online::UpdateMethod::kFirstOrder;
  o.filter = true;
  o.corners.gamma = 2.2;
  o.max_corner_std_sigmas = 4.5;
  o.weigh_corners_by_covariance = false;
  const std::string dir = selfview::test::test_dir("online_options").string();
  const std::string good = dir + "/online_ok.yaml", unknown = dir + "/online_unknown.yaml";
  write_file_atomic(good, online::online_options_yaml(o, "test"));
  const OnlineOptions back = online::load_online_options(good);
  EXPECT_DOUBLE_EQ(back.update_limit_mm, 1.25);
  EXPECT_EQ(back.update_method, online::UpdateMethod::kFirstOrder);
  EXPECT_TRUE(back.filter);
  EXPECT_DOUBLE_EQ(back.corners.gamma, 2.2);
  EXPECT_DOUBLE_EQ(back.max_corner_std_sigmas, 4.5);
  EXPECT_FALSE(back.weigh_corners_by_covariance);
  write_file_atomic(unknown, "version: 1\ncorner_gamma: 0\n");
  try {
    online::load_online_options(unknown);
    FAIL();
  } catch (const FileError& e) {
    EXPECT_NE(std::string(e.what()).find("corner_gamma"), std::string::npos) << e.what();
  }
  write_file_atomic(unknown, "version: 1\nupdate_limit_cm: 3\n");
  try {
    online::load_online_options(unknown);
    FAIL();
  } catch (const FileError& e) {
    EXPECT_NE(std::string(e.what()).find("update_limit_cm"), std::string::npos);
  }
  write_file_atomic(unknown, "version: 1\nupdate_limit_mm: 5\nrecalibrate_limit_mm: 4\n");
  EXPECT_THROW(online::load_online_options(unknown), FileError);
  // Keys that are not names (the first found by fuzz_online_options): a FileError.
  for (const char* text : {"? : \n", "[a]: 1\n", "{a: 1}: 2\n"}) {
    write_file_atomic(unknown, text);
    EXPECT_THROW(online::load_online_options(unknown), FileError) << text;
  }
  // The shipped defaults load.
  EXPECT_NO_THROW(online::load_online_options(std::string(SELFVIEW_SOURCE_DIR) + "/config/online.yaml"));
}

TEST(OnlineCalibratorImages, RenderedFramesFromTheReference) {
  // Rendered on-line frames after the paper's table-2 drift (about 4.5 mm):
  // extracted from the stale reference, measured, within a tenth of a
  // millimetre of the truth, then tracked.
  const sim::SelfViewSimulator sim(S());
  std::mt19937_64 rng(79);
  auto cal = make();
  const sim::Disturbance d = sim.draw_disturbance(1, rng);
  for (int k = 0; k < 3; ++k) {
    const sim::Frame f = sim.render(sim.online_shot(rng(), d));
    const OnlineResult r = cal.process(f.image, 0.04 * k);
    ASSERT_TRUE(r.measured) << "frame " << k << ": " << r.reason;
    EXPECT_GE(r.corners_used, 4);
    EXPECT_LT(tcp_error_mm(r, f.truth.shot.cam_from_gripper), 0.1) << "frame " << k;
    // The 2-degree drift is beyond the default limits: one recalibration, then updates.
    EXPECT_EQ(r.mode, k == 0 ? OnlineMode::kRecalibrate : OnlineMode::kUpdate) << "frame " << k;
    EXPECT_GT(r.time_ms, 0.0);
    EXPECT_EQ(r.corners.size(), S().gripper_points.size());
  }
}

TEST(OnlineCalibratorImages, SideLinesReduceTheRotationError) {
  // Rendered on-line frames, seeded, update- and recalibration-sized drifts,
  // each measured from the reference by a fresh calibrator with and without
  // the vertical finger edges (use_side_lines): the lines are found and used,
  // and the rms camera rotation error drops (the corners alone leave the turn
  // about the fingertips weakly observed).
  const sim::SelfViewSimulator sim(S());
  std::mt19937_64 rng(83);
  double sq[2] = {0.0, 0.0};
  int n = 0, lines = 0;
  for (int k = 0; k < 8; ++k) {
    const sim::Disturbance d = sim.draw_disturbance(size_t(k % 2), rng);
    const sim::Frame f = sim.render(sim.online_shot(rng(), d));
    for (int use = 0; use < 2; ++use) {
      OnlineOptions o;
      o.use_side_lines = use == 1;
      OnlineCalibrator cal(S().camera, S().gripper_points, S().fingers, S().mount.cam_from_gripper(), o);
      const OnlineResult r = cal.process(f.image, 0.0);
      ASSERT_TRUE(r.measured) << "frame " << k << ": " << r.reason;
      if (use) lines += r.side_lines_used;
      else EXPECT_EQ(r.side_lines_used, 0);
      const double e = rotation_angle((r.cam_from_gripper * f.truth.shot.cam_from_gripper.inverse()).linear());
      sq[use] += e * e;
    }
    ++n;
  }
  const double rms0 = std::sqrt(sq[0] / n) * 180.0 / M_PI, rms1 = std::sqrt(sq[1] / n) * 180.0 / M_PI;
  std::printf("rotation error rms over %d frames: corners only %.4f deg, with side lines %.4f deg (%.1f lines a frame)\n", n,
              rms0, rms1, double(lines) / n);
  EXPECT_GE(lines, 2 * n);
  EXPECT_LT(rms1, 0.5 * rms0);  // 0.0100 vs 0.0342 deg measured
}

TEST(OnlineCalibratorImages, CornersNoisierThanItsNoiseAreNotUsed) {
  // The update's weights are relative, so sigma_px stands for a typical corner; the extractor
  // reports corners up to 0.5 px std. On
  // rendered frames at read noise 8 the calibrator uses only those within max_corner_std_sigmas x
  // sigma_px (3 x 0.05 px), and with a looser limit it gets the noisier ones too.
  Scenario s = S();
  s.imaging.read_noise_grey = 8.0;
  const sim::SelfViewSimulator sim(s);
  std::mt19937_64 rng(89);
  int kept_noisy[2] = {0, 0}, used[2] = {0, 0};
  for (int k = 0; k < 12; ++k) {
    const sim::Frame f = sim.render(sim.online_shot(rng(), sim.draw_disturbance(size_t(k % 2), rng)));
    for (int loose = 0; loose < 2; ++loose) {
      OnlineOptions o;
      if (loose) o.max_corner_std_sigmas = 10.0;
      OnlineCalibrator cal(s.camera, s.gripper_points, s.fingers, s.mount.cam_from_gripper(), o);
      const OnlineResult r = cal.process(f.image, 0.0);
      for (const auto& c : r.corners) {
        if (!c.visible) continue;
        ++used[loose];
        kept_noisy[loose] += c.quality.std_px > 3.0 * o.sigma_px;
      }
    }
  }
  std::printf("corners used: %d with the limit 3 sigma_px (%d over it), %d with 10 sigma_px (%d over 3 sigma_px)\n",
              used[0], kept_noisy[0], used[1], kept_noisy[1]);
  EXPECT_EQ(kept_noisy[0], 0);
  EXPECT_GT(kept_noisy[1], 0);
  // The looser limit uses more corners, though not always exactly the noisy ones more: a corner
  // refused at 0.16 px std may be found by the wider search at 0.149 px, and the pose gate then
  // judges another set of corners.
  EXPECT_GT(used[1], used[0]);
  OnlineOptions bad;
  bad.max_corner_std_sigmas = 0.0;
  EXPECT_THROW(bad.validate(), std::invalid_argument);
}

}  // namespace
}  // namespace selfview

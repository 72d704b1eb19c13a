// Accuracy of the off-line calibration on rendered images:
// `selfview evaluate SCENARIO --mode offline`. Each trial renders, with the
// scenario's imaging effects and its own seed, several plate-only views and
// one PCC image (random gripper turn and offset on the plate), then
//   several-views: intrinsics (fx, fy, cx, cy, kappa all free) from the
//                  plate views, then the PCC image with that camera;
//   single-image:  f and kappa from the PCC image itself, as the paper does
//                  (principal point at the image centre, aspect 1);
// each solved sequentially (the paper's eqs 8-10 after the plate fit) and by
// the joint refinement. It compares cam_from_gripper with the truth and the
// empirical scatter with the covariance each solve predicts.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "selfview/calib/camera_calib.h"
#include "selfview/calib/hand_eye.h"
#include "selfview/scenario.h"
#include "selfview/sim/renderer.h"

namespace selfview::calib {

struct OfflineEvaluationOptions {
  int trials = 20;
  std::uint64_t seed = 1;
  int plate_views = 6;
  /// The corner noise the covariance assumes (HandEyeOptions): the detector's
  /// covariance scaled, plus a bias term; corner_sigma_px > 0 replaces both by one sigma.
  double corner_cov_scale = kPccCornerCovScale;
  double corner_bias_px = kPccCornerBiasPx;
  double corner_sigma_px = 0.0;
  double focal_excess_variance = kDiscFocalExcessVariance;  ///< HandEyeOptions::focal_excess_variance
  /// Keep a record of every trial (errors, covariances, the corner and disc
  /// detections against the truth) for analysing the noise model.
  bool per_trial = false;
  /// The renderer's samples per edge pixel (sim::RenderOptions::supersamples, a Fibonacci
  /// number): the truth is as exact as the lattice (CornerEvaluationOptions::supersamples).
  int supersamples = sim::kEvaluationSupersamples;
};

struct OfflineModeStats {
  std::string mode;    ///< "several-views" or "single-image"
  std::string method;  ///< "sequential" or "joint"
  int trials = 0, failures = 0;
  Eigen::Vector3d tcp_err_mean_mm = Eigen::Vector3d::Zero();  ///< per camera axis
  Eigen::Vector3d tcp_err_rms_mm = Eigen::Vector3d::Zero();
  Eigen::Vector3d tcp_pred_std_mm = Eigen::Vector3d::Zero();  ///< rms over trials of the predicted std
  Eigen::Vector3d rot_err_rms_axis_deg = Eigen::Vector3d::Zero();   ///< rotation error per camera axis
  Eigen::Vector3d rot_pred_std_axis_deg = Eigen::Vector3d::Zero();  ///< predicted, per camera axis
  std::vector<std::string> failure_reasons;  ///< the first few
  double rot_err_rms_deg = 0.0;   ///< rms of the rotation error angle
  double rot_pred_deg = 0.0;      ///< sqrt(mean trace of the predicted rotation covariance)
  double mahalanobis_mean = 0.0;  ///< mean of the 6-d chi^2 / 6 (1 when the covariance is right)
  double f_err_rms_px = 0.0, f_pred_std_px = 0.0;
  double kappa_err_rms_px2 = 0.0, kappa_pred_std_px2 = 0.0;
};

struct OfflineEvaluation {
  OfflineEvaluationOptions options;
  std::string scenario;
  std::vector<OfflineModeStats> rows;
  double corner_err_rms_px = 0.0;  ///< measured corner error per coordinate (all trials)
  /// The corner noise measured against the truth (several-views mode), in the
  /// model's terms: the scale of the detector's covariance about each
  /// corner's own mean error (sqrt of mean (e - m)^T Q^-1 (e - m) / 2), and
  /// the rms per coordinate of those means over the corners (their spread of
  /// estimation removed). What kPccCornerCovScale and kPccCornerBiasPx hold.
  double corner_cov_scale_measured = 0.0, corner_bias_px_measured = 0.0;
  /// Single-image mode: the PCC image's disc-only camera fit, mean f error^2
  /// over mean predicted f variance with white noise (1 when white; minus 1:
  /// what kDiscFocalExcessVariance holds).
  double single_view_focal_variance_ratio = 0.0;
  int single_view_focal_trials = 0;
  double corner_chi2_per_coordinate = 0.0;  ///< mean e^T C^-1 e / 2 with the assumed model (1 when right)
  double camera_rms_px = 0.0;      ///< mean rms of the several-views camera calibration
  nlohmann::json per_trial = nlohmann::json::array();  ///< with options.per_trial
};

OfflineEvaluation evaluate_offline(const Scenario& s, const OfflineEvaluationOptions& options = {});
nlohmann::json to_json(const OfflineEvaluation& e);
std::string format_table(const OfflineEvaluation& e);

}  // namespace selfview::calib

// Accuracy of the off-line calibration on rendered images (issue #5):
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

#include "selfview/scenario.h"

namespace selfview::calib {

struct OfflineEvaluationOptions {
  int trials = 20;
  std::uint64_t seed = 1;
  int plate_views = 6;
  double corner_sigma_px = 0.07;  ///< the corner noise the covariance assumes, per coordinate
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
  double camera_rms_px = 0.0;      ///< mean rms of the several-views camera calibration
};

OfflineEvaluation evaluate_offline(const Scenario& s, const OfflineEvaluationOptions& options = {});
nlohmann::json to_json(const OfflineEvaluation& e);
std::string format_table(const OfflineEvaluation& e);

}  // namespace selfview::calib

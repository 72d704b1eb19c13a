// The off-line PCC hand-eye calibration from one image (paper
// section 3, eqs 5-10): the fingertips pressed flat on the disc plate.
//
//  1. detect the (occluded) plate; fix cam_from_plate from it with the
//     camera known, or - the single-image mode, as the paper does - f and
//     kappa with it (principal point and aspect ratio held);
//  2. extract the fingertip corners (the front-end's extract_corners around
//     the nominal mount, acquire_corners when that finds too few);
//  3. sequential (the paper): back-project the corners to the plate plane
//     (eq 8), infer their gripper coordinates from the fingertip rectangle
//     when the gripper file does not give them, solve eq 10 in its exact
//     constrained form (2D Procrustes, PccMethod::kProcrustes), compose eq 6;
//  4. joint (beyond the paper): one Ceres problem over disc and corner
//     observations with the plate pose and plate_from_gripper = (theta, sx,
//     sy) of eq 7 as parameters - the PCC built into the parameterisation -
//     (and f, kappa in the single-image mode; the rectangle's half sides when
//     the gripper points are inferred), each observation weighted by its
//     noise (discs: estimated from their residuals, plus in the single-image
//     mode their measured systematic error in f, kDiscFocalExcessVariance;
//     corners: each one's covariance from the extractor, scaled as measured,
//     kPccCornerCovScale), giving cam_from_gripper with its covariance.
// The covariance of the sequential solve is propagated to first order from
// the plate fit's covariance and the corner noise, for comparison.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "selfview/calib/camera_calib.h"
#include "selfview/calib/files.h"
#include "selfview/camera.h"
#include "selfview/detect/corners.h"
#include "selfview/detect/plate.h"
#include "selfview/lie.h"
#include "selfview/pcc.h"

namespace selfview::calib {

/// Any failure of the hand-eye calibration that is the input's fault (no
/// plate, too few corners): the message says what and why.
class HandEyeError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// The fingertip corner noise in the PCC image, measured on the scenario
/// config/scenarios/paper.yaml (its camera, imaging effects and plate): each
/// corner's covariance is the extractor's own prediction from its two edge
/// fits (CornerQuality::covariance_px2) scaled by kPccCornerCovScale^2. A
/// scenario sets its own as `noise.pcc_corner_cov_scale`
/// (Scenario::pcc_corner_cov_scale, hand_eye_options()).
/// The scale is measured about each corner's own mean error: every corner
/// also has a steady offset of its own (0.002-0.003 px rms per coordinate
/// over the six here, 0.005-0.009 px on the Baxter and Franka scenarios, in
/// the same runs), which is not white noise. Modelled as independent white
/// noise (kPccCornerBiasPx > 0) it over-predicts the rotation (the offsets
/// mostly shift the gripper, they hardly turn it), so it is left out (0) and its
/// effect shows as the TCP's mean error in `selfview evaluate --mode
/// offline`. Measured by `selfview evaluate config/scenarios/paper.yaml
/// --mode offline --trials N --seed S` ("corner_noise": cov_scale, bias_px),
/// seeds the README's figures do not use: 0.98 and 0.99 (N 150, S 7 and 1995),
/// with the off-line extractor's every-pixel line fit
/// (detect::offline_corner_options), whose corners scatter less than the
/// scan-line fit's covariance predicts. Remeasure when the extractor or the
/// camera changes.
/// The corners are taken as independent, with one scale for all six. Neither
/// holds exactly. Two corners on one finger edge each fit that edge over
/// pixels they share, so their errors correlate: the left finger's two front
/// corners along v at r = -0.50 (paper) and -0.51 (Franka). And the scale each
/// corner's own scatter asks for ranges over 0.86-1.03 (paper) and 0.79-1.37
/// (Franka), each within about 0.05, while all six together give 0.96 and 1.02
/// (`selfview evaluate SCENARIO --mode offline --trials 120 --seed 31
/// --per-trial --json F`, then `scripts/dev/corner-noise F`). The covariance
/// check of `evaluate --mode offline` measures what that leaves.
constexpr double kPccCornerCovScale = 0.98;
constexpr double kPccCornerBiasPx = 0.0;

struct HandEyeOptions {
  /// Estimate f and kappa from the PCC image itself (principal point and
  /// aspect ratio held at the given camera's), as the paper does.
  bool single_image = false;
  /// The corner noise model (see kPccCornerCovScale): covariance =
  /// corner_cov_scale^2 CornerQuality::covariance_px2 + corner_bias_px^2 I.
  double corner_cov_scale = kPccCornerCovScale;
  double corner_bias_px = kPccCornerBiasPx;
  /// > 0: one isotropic standard deviation per coordinate (pixels) for every
  /// corner instead of the model above.
  double corner_sigma_px = 0.0;
  /// Single-image mode with a disc plate: the discs' systematic error in f
  /// (CameraCalibOptions::focal_excess_variance), in both solves' covariance.
  double focal_excess_variance = kDiscFocalExcessVariance;
  /// Covariance of the given camera's (fx, fy, cx, cy, kdu), e.g. camera.yaml's
  /// `covariance`: propagated into the result when not in the single-image mode.
  Eigen::Matrix<double, 5, 5> camera_covariance = Eigen::Matrix<double, 5, 5>::Zero();
  double huber = 0.0;  ///< > 0: Huber loss on the whitened residuals (units of sigma)
  detect::PlateDetectOptions plate;
  detect::CornerOptions corners = detect::offline_corner_options();
  int min_corners = 2;
};

/// The default options with the noise-model constants a scenario sets
/// (Scenario::pcc_corner_cov_scale, disc_focal_excess_variance) in place of
/// kPccCornerCovScale and kDiscFocalExcessVariance.
HandEyeOptions hand_eye_options(const Scenario& s);

/// One estimate of cam_from_gripper with its first-order covariance.
struct HandEyeEstimate {
  Eigen::Isometry3d cam_from_gripper = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d cam_from_plate = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d plate_from_gripper = Eigen::Isometry3d::Identity();
  CameraModel camera;
  /// Left tangent [rotation; translation] in the camera frame (files.h).
  Matrix6d covariance = Matrix6d::Zero();
  Eigen::Matrix3d tcp_covariance_m2 = Eigen::Matrix3d::Zero();
  double disc_rms_px = 0.0;    ///< sqrt(mean |r|^2) over the discs
  double corner_rms_px = 0.0;  ///< sqrt(mean |r|^2) over the corners
  double rms_px = 0.0;         ///< over both
  /// Standard deviations of f and kappa when estimated (single-image mode), else 0.
  double f_std_px = 0.0, kappa_std_px2 = 0.0;
  std::vector<GripperPoint> gripper_points;  ///< as used (inferred coordinates when inferred)
};

struct HandEyeResult {
  detect::PlateDetection plate;
  std::vector<detect::CornerObservation> corners;  ///< all modelled corners (visible or not)
  bool inferred_points = false;  ///< gripper coordinates from the fingertip rectangle
  HandEyeEstimate sequential;    ///< the paper's eqs 8-10 after the plate calibration
  HandEyeEstimate joint;         ///< the joint refinement
  double disc_sigma_px = 0.0;    ///< disc noise used for the weights (estimated)
  std::vector<Eigen::Vector2d> disc_residuals_px, corner_residuals_px;  ///< of the joint solve
  std::vector<std::string> corner_names;  ///< of the corners used, in corner_residuals_px order
  std::vector<Eigen::Matrix2d> corner_covariances_px2;  ///< the noise assumed for them, same order
};

/// The covariance (pixels^2) a corner is weighted with: the options' model.
Eigen::Matrix2d corner_covariance(const detect::CornerQuality& q, const HandEyeOptions& options);

/// Runs the whole calibration on one 8-bit grey PCC image. Throws
/// HandEyeError for an image without the plate or with fewer than
/// `min_corners` fingertip corners (or, when inferring, without all four
/// inner corners), std::invalid_argument for bad arguments.
HandEyeResult calibrate_hand_eye(const cv::Mat& gray, const CameraModel& camera,
                                 const detect::PlatePattern& pattern, const GripperFile& gripper,
                                 const HandEyeOptions& options = {});

/// TCP (gripper origin) covariance in the camera from the left-tangent
/// covariance of cam_from_gripper: J C J^T, J = [-hat(t), I].
Eigen::Matrix3d tcp_covariance(const Eigen::Isometry3d& cam_from_gripper, const Matrix6d& covariance);

/// The hand_eye.yaml record of an estimate.
HandEyeFile to_hand_eye_file(const HandEyeEstimate& e, const std::string& image, const std::string& method,
                             bool include_camera);

}  // namespace selfview::calib

// Exterior orientation from 2D-3D correspondences (the paper's on-line
// "recalibration", section 4: cam_from_gripper from >= 4 coplanar fingertip
// corners, here with ViSP's vpPose as the paper's stand-in, OpenCV's IPPE and
// SQPnP, or Gauss-Newton on the distorted reprojection error). One code path
// for `selfview pose`, the calibrator's recalibration and the benchmarks.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "selfview/camera.h"
#include "selfview/lie.h"

namespace selfview::online {

enum class RecalibrationMethod {
  kVisp,      ///< ViSP vpPose: Dementhon and Lagrange starts, virtual visual servoing, lower residual kept
  kIppe,      ///< OpenCV solvePnP SOLVEPNP_IPPE (coplanar points)
  kSqpnp,     ///< OpenCV solvePnP SOLVEPNP_SQPNP
  kIterated,  ///< IPPE start (SQPnP for non-coplanar points), then Gauss-Newton on the distorted pixels
};

const char* to_string(RecalibrationMethod m);
/// "visp" | "ippe" | "sqpnp" | "iterated"; throws std::invalid_argument naming the value.
RecalibrationMethod parse_recalibration_method(const std::string& s);

struct PoseOptions {
  /// Pixel noise for the covariance; <= 0: from the residual when 2n > 6.
  double sigma_px = 0.0;
  /// Points whose spread across their best-fit plane, relative to their
  /// extent, is below this are coplanar (IPPE's and ViSP's planar path).
  double coplanar_ratio = 1e-6;
};

struct PoseResult {
  bool ok = false;
  std::string reason;  ///< why not ok
  /// Maps model coordinates to the camera frame.
  Eigen::Isometry3d cam_from_model = Eigen::Isometry3d::Identity();
  /// rms / largest reprojection error of the points, distorted pixels.
  double rms_px = 0.0;
  double max_px = 0.0;
  /// Left-perturbation covariance [w; v] of cam_from_model (as OnlineResult).
  Matrix6d covariance = Matrix6d::Constant(std::numeric_limits<double>::quiet_NaN());
};

/// Exterior orientation of n >= 4 model points (metres, model frame) seen at
/// distorted pixels. Never throws for bad geometry (too few, collinear,
/// coincident points, a solver failure, a pose with points behind the
/// camera): ok = false with a reason. Throws std::invalid_argument on a size
/// mismatch.
PoseResult solve_pose(const CameraModel& cam, const std::vector<Eigen::Vector3d>& model_points,
                      const std::vector<Eigen::Vector2d>& distorted_px, RecalibrationMethod method,
                      const PoseOptions& options = {});

/// rms and max reprojection error of a pose; +inf if a point is not imageable.
void reprojection_error(const CameraModel& cam, const Eigen::Isometry3d& cam_from_model,
                        const std::vector<Eigen::Vector3d>& model_points,
                        const std::vector<Eigen::Vector2d>& distorted_px, double* rms_px, double* max_px);

}  // namespace selfview::online

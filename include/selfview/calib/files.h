// The three calibration files of the off-line calibration, read by
// every later command and by the node. Format, keys and units: config/README.md.
//
//   camera.yaml    the intrinsics (selfview calibrate-camera), with their
//                  standard deviations and, per view, the plate pose.
//   gripper.yaml   the gripper: the fingers' geometry and the fingertip
//                  corners (names; gripper coordinates when known, else they
//                  are inferred from the fingertip rectangle).
//   hand_eye.yaml  cam_from_gripper (selfview calibrate-hand-eye) with its
//                  covariance.
//
// All three: YAML, SI units (metres, radians, pixels), a `version` key (1),
// 4x4 transforms as 16 numbers row-major. Loading rejects a missing required
// key, a NaN or infinity, a wrong type or size, with a FileError naming the
// file and the key; saving goes through write_file_atomic (temporary file +
// rename), so a failed save leaves the old file as it was.
#pragma once

#include <limits>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "selfview/camera.h"
#include "selfview/io.h"
#include "selfview/scenario.h"

namespace selfview {

inline constexpr int kCalibFileVersion = 1;

/// One calibration view in camera.yaml.
struct CameraView {
  std::string image;  ///< the image file as given on the command line
  int points = 0;     ///< plate points used
  double rms_px = 0.0;
  Eigen::Isometry3d cam_from_plate = Eigen::Isometry3d::Identity();
};

/// camera.yaml.
struct CameraFile {
  int version = kCalibFileVersion;
  CameraModel camera;
  double rms_px = std::numeric_limits<double>::quiet_NaN();  ///< NaN: not calibrated (key omitted)
  int views = 0;                                            ///< 0: not calibrated (e.g. exported)
  /// Standard deviation per parameter, keys among fx, fy, cx, cy, kdu,
  /// kappa_px2 (pixels, pixel^-2); a parameter held fixed has none.
  std::map<std::string, double> std;
  /// Covariance of (fx, fy, cx, cy, kdu), 5x5 (zero rows for fixed ones); absent when not calibrated.
  std::optional<Eigen::Matrix<double, 5, 5>> covariance;
  std::vector<double> per_view_rms_px;
  std::vector<CameraView> per_view;   ///< may be empty
  std::vector<std::string> fixed;     ///< parameters held fixed, e.g. "cx", "cy", "aspect"
  std::string pattern;                ///< plate spec used ("" when not known)
  std::string source;                 ///< free text: what produced the file
};

CameraFile load_camera_file(const std::string& path);                 ///< throws FileError naming file and key
void save_camera_file(const std::string& path, const CameraFile& f);  ///< atomic

/// gripper.yaml.
struct GripperFile {
  int version = kCalibFileVersion;
  /// Fingertip corners with their gripper coordinates (inner corners first).
  /// May be empty: then `corners` names the corners to look for, and their
  /// gripper coordinates are inferred from the fingertip rectangle.
  std::vector<GripperPoint> points;
  /// The corners to detect when `points` is empty, named as
  /// fingertip_corner() understands ({inner|outer}_{left|right}_{front|back}).
  std::vector<std::string> corners;
  Fingers fingers;
  /// A rough mount (from the drawing, to a few degrees and millimetres): the
  /// corner search's prediction of the fingertips' edge directions. Without it
  /// the gripper is assumed to lie with its x axis along image x.
  std::optional<Eigen::Isometry3d> nominal_cam_from_gripper;
};

GripperFile load_gripper_file(const std::string& path);
void save_gripper_file(const std::string& path, const GripperFile& f);

/// The nominal gripper coordinates of a fingertip corner named
/// {inner|outer}_{left|right}_{front|back}: left = -x, front = -y, on the
/// contact plane z = 0 (the convention of config/scenarios/paper.yaml).
/// Throws std::invalid_argument for another name.
GripperPoint fingertip_corner(const std::string& name, const Fingers& fingers);

/// The gripper points a gripper file stands for: `points` when given, else
/// the nominal fingertip_corner() of every name in `corners` (whose true
/// coordinates a calibration then infers from the rectangle).
std::vector<GripperPoint> nominal_gripper_points(const GripperFile& f);

/// hand_eye.yaml.
///
/// Tangent order of `covariance` (6x6, SI): xi = [rotation (rad, 3); translation (m, 3)],
/// both in the camera frame, as a left perturbation:
///   true cam_from_gripper = motion_exp(xi) * cam_from_gripper   (lie.h)
/// so the TCP (gripper origin) in the camera moves by d + rotation x t, and
/// tcp_covariance_m2 = J covariance J^T with J = [-hat(t), I], t the TCP in the camera.
struct HandEyeFile {
  int version = kCalibFileVersion;
  Eigen::Isometry3d cam_from_gripper = Eigen::Isometry3d::Identity();
  Eigen::Matrix3d tcp_covariance_m2 = Eigen::Matrix3d::Zero();  ///< TCP position in the camera, m^2
  Eigen::Matrix<double, 6, 6> covariance = Eigen::Matrix<double, 6, 6>::Zero();
  std::vector<GripperPoint> gripper_points;  ///< the points used (inferred ones included)
  double rms_px = 0.0;                       ///< reprojection rms of the final solve
  std::string image;                         ///< the PCC image ("" when not from an image)
  std::string method;                        ///< "joint", "sequential" or "scenario"
  /// The camera the result belongs to (in the single-image mode f and kappa
  /// come from the PCC image itself); absent: the camera.yaml it was made with.
  std::optional<CameraModel> camera;
  std::optional<Eigen::Isometry3d> cam_from_plate;  ///< the plate in the PCC image
  std::string source;
};

HandEyeFile load_hand_eye_file(const std::string& path);
void save_hand_eye_file(const std::string& path, const HandEyeFile& f);

/// The three files for a scenario's simulated camera, from its ground truth:
/// camera.yaml (the scenario camera, views 0), gripper.yaml (its points,
/// fingers and mount as the nominal pose) and hand_eye.yaml (the mount's
/// cam_from_gripper, zero covariance, method "scenario"). Creates `dir`.
struct ExportedConfig {
  std::string camera, gripper, hand_eye;  ///< the paths written
};
ExportedConfig export_scenario_config(const Scenario& s, const std::string& dir);

/// The gripper file a scenario stands for (its points, fingers, mount).
GripperFile gripper_file_from_scenario(const Scenario& s);

/// A Scenario carrying only what the image front-end (corner_models) reads:
/// camera, gripper points (inner first) and fingers.
Scenario front_end_scenario(const CameraModel& camera, const std::vector<GripperPoint>& points,
                            const Fingers& fingers);

}  // namespace selfview

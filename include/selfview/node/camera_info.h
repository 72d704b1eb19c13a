// Layer 2, ROS-free: the node's camera_info in and out (config/README.md, "camera_info").
// Out: camera.yaml's model as sensor_msgs/CameraInfo holds it. K and P carry f and the principal
// point (pixel centres at integers in both conventions); the distortion is selfview's own model,
// undistorted = distorted (1 + kdu r^2), which is NOT plumb_bob's distorted = undistorted
// (1 + k1 r^2 + ...): it goes out as the plumb_bob model fitted to it over the whole image
// (calib::plumb_bob_from_kappa, worst error <= 0.05 px), or, when no such fit exists, under its own
// name, distortion_model "selfview_kdu", D = [kdu].
// In: a camera's CameraInfo compared with the node's model, as the pixels the two put a ray at; or,
// with the camera_info_url parameter, a ROS calibration as the node's model (fitted to it).
#pragma once

#include <string>

#include "selfview/calib/camera_info.h"
#include "selfview/calib/files.h"
#include "selfview/camera.h"

namespace selfview::node {

/// The distortion_model the node publishes (D = [kdu]).
inline constexpr const char* kKduDistortionModel = "selfview_kdu";

/// `cam` as a CameraInfo (the message's fields, calib/camera_info.h): K = P's left 3x3 =
/// [fx 0 cx; 0 fy cy; 0 0 1], R = I; distortion_model plumb_bob with D = [k1 k2 0 0 k3] fitted to
/// kdu (calib::plumb_bob_from_kappa), or kKduDistortionModel with D = [kdu] when that fit is refused.
calib::CameraInfo camera_info_of(const CameraModel& cam);

struct CameraInfoComparison {
  bool compared = false;      ///< false: the message's distortion model is not one the node knows
  double max_px = 0.0;        ///< largest pixel distance between the two models over the image
  double at_u = 0.0, at_v = 0.0;  ///< the (distorted, node's model) pixel where it is largest
  std::string message;        ///< human-readable: what differs (K, D) and by how much
};

/// Where `info` and `cam` put the same rays, over a 17 x 13 grid of `cam`'s image: each grid pixel is
/// undistorted with `cam` (eq 4) and projected with `info` (plumb_bob D = [k1 k2 p1 p2 k3 ...], an
/// empty model or D as no distortion, or kKduDistortionModel). K alone is compared for other models.
CameraInfoComparison compare_camera_info(const calib::CameraInfo& info, const CameraModel& cam);

/// Why a frame that came with `info` is refused (empty: it is not): the camera_info's size (when
/// given, i.e. non-zero) is not the calibrated size of `cam`. Names both sizes.
std::string camera_info_size_refusal(const calib::CameraInfo& info, const CameraModel& cam);

/// A ROS calibration (the CameraInfo a camera_info_url names) as the node's camera file: the kappa model
/// fitted to it over the whole image (calib::fit_kappa_from_plumb_bob, as `selfview import-camera-info`),
/// with `where` and the fit's rms and worst error in its source. Throws std::invalid_argument naming
/// `where` when the CameraInfo is not a calibration (e.g. K all zero) or the fit is refused (> 0.05 px).
CameraFile camera_file_from_camera_info(const calib::CameraInfo& info, const std::string& where);

}  // namespace selfview::node

// Sub-pixel fingertip corners by intersecting edges (paper section 5: "the
// corresponding subpixel image coordinates we get from intersecting the
// adjacent edges"). For each named corner of the gripper model, from a
// predicted cam_from_gripper: scan across the two adjacent straight edges
// near their predicted image lines, locate each edge to sub-pixel precision,
// fit a line to each robustly in undistorted coordinates (where a 3D line is
// exactly straight), intersect, and distort the intersection back. A corner
// is reported visible only when the evidence is honest; no corner is invented.
//
// Cost grows with the search region, not the image: only scan lines around
// the predicted corners are sampled. On failure the search widens through
// corner candidates in a larger window; acquire_corners() finds the
// fingertips in the whole image without a position prediction.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "selfview/camera.h"
#include "selfview/scenario.h"

namespace selfview::detect {

/// A fingertip corner and the two edges of its finger box that meet there
/// and are seen by the camera, as unit directions from the corner along the
/// edges (gripper frame) and the edges' lengths.
struct CornerModel {
  std::string name;
  Eigen::Vector3d in_gripper = Eigen::Vector3d::Zero();
  Eigen::Vector3d edge_dir[2] = {Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY()};
  double edge_len_m[2] = {0.0, 0.0};
};

/// The corner models of a scenario's gripper points (which must be fingertip
/// corners of its `fingers`) for a camera at cam_from_gripper: of the three
/// box edges at each corner, those with a face towards the camera; of three,
/// the two in the contact plane. Throws std::invalid_argument for a point
/// that is not a fingertip corner.
std::vector<CornerModel> corner_models(const Scenario& s, const Eigen::Isometry3d& cam_from_gripper);
/// The same from the gripper model alone (no scenario): the on-line
/// calibrator's form, with the jaw opening in `fingers`.
std::vector<CornerModel> corner_models(const std::vector<GripperPoint>& gripper_points, const Fingers& fingers,
                                       const Eigen::Isometry3d& cam_from_gripper);

struct CornerOptions {
  double search_radius_px = 6.0;       ///< first search: the prediction is this good
  std::vector<double> widen_px = {24.0, 64.0};  ///< then candidates within these radii
  double near_px = 3.0;                ///< first scan line this far from the corner (blur)
  double far_px = 90.0;                ///< last scan line (or the edge's end, if nearer)
  double step_px = 3.0;                ///< between scan lines
  double min_gradient = 6.0;           ///< grey levels per pixel at the edge
  int min_edge_points = 8;             ///< inliers per edge
  double max_residual_px = 0.35;       ///< rms of an edge's inliers about its line
  double min_angle_deg = 15.0;         ///< between the two edges
  double support_px = 6.0;             ///< both edges must have inliers this close to the corner
  double min_coverage = 0.6;           ///< inliers / scan lines inside the image, per edge
  double max_turn_deg = 6.0;           ///< fitted edge direction vs predicted
  /// With at least 5 corners found: fit one camera pose to them (iterated
  /// update from the prediction) and reject those it does not explain within
  /// this many pixels (an occluder's own corner that looks like a fingertip's). 0: off.
  double max_pose_residual_px = 0.6;
};

struct CornerQuality {
  double residual_px[2] = {0.0, 0.0};  ///< rms distance of each edge's inliers from its line
  int inliers[2] = {0, 0};
  int scanned[2] = {0, 0};
  double angle_deg = 0.0;              ///< between the two edges
  double gradient = 0.0;               ///< mean edge strength, grey levels per pixel
  double offset_px = 0.0;              ///< distance from the prediction
  double search_radius_px = 0.0;       ///< the search radius that found it
};

struct CornerObservation {
  std::string name;
  Eigen::Vector2d px = Eigen::Vector2d::Zero();  ///< distorted pixel, when visible
  bool visible = false;
  std::string reason;  ///< why not visible
  CornerQuality quality;
};

/// Extracts every modelled corner near its prediction from cam_from_gripper.
/// Throws std::invalid_argument on an empty or non-8-bit image.
std::vector<CornerObservation> extract_corners(const cv::Mat& gray, const CameraModel& cam,
                                               const std::vector<CornerModel>& models,
                                               const Eigen::Isometry3d& cam_from_gripper,
                                               const CornerOptions& options = {});

/// Acquisition: the fingertip corners anywhere in the image, using only the
/// edge directions of the nominal view (not its positions): every image
/// corner candidate is tried as each model corner; the best are kept when a
/// single camera pose explains them (iterated update, eq 17 start).
std::vector<CornerObservation> acquire_corners(const cv::Mat& gray, const CameraModel& cam,
                                               const std::vector<CornerModel>& models,
                                               const Eigen::Isometry3d& nominal_cam_from_gripper,
                                               const CornerOptions& options = {});

}  // namespace selfview::detect

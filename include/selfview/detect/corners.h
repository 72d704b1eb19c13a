// Sub-pixel fingertip corners by intersecting edges (paper section 5: "the
// corresponding subpixel image coordinates we get from intersecting the
// adjacent edges"). For each named corner of the gripper model, from a
// predicted cam_from_gripper: scan across the two adjacent straight edges
// near their predicted image lines, locate each edge crossing to sub-pixel
// precision (a blurred-step fit to the raw pixels of the column or row
// through the scan position), fit a line to each edge robustly in
// undistorted coordinates (where a 3D line is exactly straight; least median
// of squares start, then median-band passes), intersect, and distort the
// intersection back. A corner
// is reported visible only when the evidence is honest; no corner is invented.
//
// Cost grows with the search region, not the image: only scan lines around
// the predicted corners are sampled. On failure the search widens through
// corner candidates in a larger window; acquire_corners() finds the
// fingertips in the whole image without a position prediction.
#pragma once

#include <optional>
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
  /// The corner's third box edge when the camera sees it too (it leaves the
  /// contact plane): not fitted, but kept out of the two edges' scans.
  bool has_side = false;
  Eigen::Vector3d side_dir = Eigen::Vector3d::UnitZ();
  double side_len_m = 0.0;
  /// The finger's edges rounded to this radius (Fingers::edge_radius_m; 0:
  /// sharp). The image lines of rounded edges meet off the sharp corner (see
  /// edge_line_corner_px); the extractor measures where they meet and
  /// reports the sharp corner, `in_gripper`, by that offset at the predicted
  /// pose.
  double edge_radius_m = 0.0;
  /// The box's outward face normals at the corner, gripper frame: the x face
  /// (inner or outer side of the finger), the y face (front or back), the z
  /// face (the fingertip). Each edge leaves the corner along minus one of
  /// them and lies between the other two faces.
  Eigen::Vector3d face_normal[3] = {Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY(), Eigen::Vector3d::UnitZ()};
};

/// Where the image lines of a corner's two edges meet (distorted pixels), for
/// fingers whose edges are rounded to m.edge_radius_m: the point that
/// intersecting the edges finds. Each rounded edge is a cylinder of that
/// radius about the sharp edge moved inwards by the radius along both of its
/// faces' normals. Where one of its two faces is towards the camera, the
/// edge's image line is the cylinder's outline: the generator whose plane
/// through the camera centre touches the cylinder on the sharp edge's side.
/// Where both are, it is the generator midway round the arc (a shading edge,
/// where the step between the faces' shades falls near the middle of the
/// arc). For sharp fingers, the corner's projection. nullopt where an edge is
/// unseen (neither face towards the camera) or the image lines are parallel.
/// Invariant: equals project(cam, cam_from_gripper * m.in_gripper) at radius 0;
/// the offset from it grows in proportion to the radius (to first order).
std::optional<Eigen::Vector2d> edge_line_corner_px(const CameraModel& cam, const CornerModel& m,
                                                   const Eigen::Isometry3d& cam_from_gripper);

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

/// The plate under the fingertips in a PCC image: its disc lattice (disc
/// (i, j) centred at (i pitch, j pitch, 0) in the lattice frame, for
/// 0 <= i < cols and 0 <= j < rows) and the pose that the plate's detection
/// gives it. The fingertips' contact-plane edges lie on the plate. Where such
/// an edge runs over a disc as dark as the finger it shows no step. Given
/// the plate, the extractor does not count that stretch next to the corner
/// against the edge's reach (CornerOptions::support_px): the corner is where
/// the rest of the edge's line leads, with the larger covariance of that
/// extrapolation. Only where the stretch lies over a disc's image and is
/// dark on both sides of the edge: a corner hidden by anything brighter is
/// still refused.
///
/// The fingertips lie on the plate, so their pose there has three degrees of
/// freedom (eqs 8-10): given the plate, extract_corners solves it from the
/// corners it found and, if any are missing, looks for them again from that
/// pose (a corner over a disc shows no corner feature for the wider search to
/// start from); acquire_corners needs three consistent corners, not four.
struct ContactPlate {
  Eigen::Isometry3d cam_from_plate = Eigen::Isometry3d::Identity();
  int cols = 0, rows = 0;
  double pitch_m = 0.0, disc_radius_m = 0.0;
};

struct CornerOptions {
  double search_radius_px = 6.0;       ///< first search: the prediction is this good
  std::vector<double> widen_px = {24.0, 64.0};  ///< then candidates within these radii
  double near_px = 3.0;                ///< first scan line this far from the corner (blur)
  double far_px = 130.0;               ///< last scan line (or the edge's end, if nearer)
  double step_px = 3.0;                ///< between scan lines
  /// Scan lines are `step_px` apart in the 30% of the edge next to the corner
  /// and the 30% at its far end, this many times sparser in between: the
  /// corner's offset is best pinned by points at both ends of the fit.
  double middle_step_factor = 1.0;
  double min_gradient = 6.0;           ///< grey levels per pixel at the edge
  int min_edge_points = 8;             ///< inliers per edge
  /// An edge is straight when the rms of its inliers about their line is
  /// within max_residual_px, or within max_residual_sigmas times the rms of
  /// the points' own standard deviations (each from its step fit's residual:
  /// the image's noise and the edge's contrast and blur there), if that is
  /// more: a dim or noisy edge scatters its points more without bending.
  double max_residual_px = 0.20;
  double max_residual_sigmas = 2.0;
  /// An edge point is used only where the gradient 2.5-3.5 px either side
  /// of it stays below this fraction of its peak (a clean step, nothing else
  /// within reach of the centroid). 1 or more: off.
  double max_flank_ratio = 0.25;
  /// The flank test of a scan line also allows for the image's noise: a
  /// flank gradient below this many standard deviations of the
  /// gradient's noise is taken as noise, not as a second edge. The noise is
  /// measured in the pixels around the corner (Immerkaer's mask, median).
  /// Without it, at a read noise of 8 grey the flank test refuses most lines:
  /// their noise exceeds a quarter of the edge's gradient. 0: off (the fixed
  /// ratios alone).
  double flank_noise_sigmas = 4.0;
  /// Locate each edge crossing by a least-squares fit of a blurred step to
  /// the raw pixel column (or row) through the scan position, rather than by
  /// the gradient centroid of interpolated samples across the edge. The fit
  /// is free of the centroid's pixel-phase bias, which does not average out
  /// along an edge aligned with the pixel grid (the fingertips' front edges).
  bool step_fit = true;
  /// With step_fit: each edge's line, once found and checked on its scan
  /// lines, is fitted again to every pixel of the band along it at once:
  /// the maximum-likelihood line of docs/crb.md's image model, with each
  /// pixel run's own level and step height and the edge's blur width from
  /// its scan lines. The scan lines see about a third of the edge's pixel
  /// runs; this fit sees them all. On seeded frames of three scenarios the
  /// corners' rms is 0.7-0.8 of the scan lines', but for one camera's
  /// on-line back corners (docs/crb.md), for about 20 us more per edge. Off
  /// by default: with it on, the node's frame-to-tf p99 at 60 Hz measured
  /// 2.46 ms on a 2-core machine (scripts/bench-node), over its 2 ms target.
  /// An off-line extraction, with no frame budget, turns it on
  /// (offline_corner_options). The checks and the predicted covariance
  /// (CornerQuality) stay those of the scan-line fit.
  bool pixel_line_fit = false;
  /// With pixel_line_fit: the band's half-width across the edge at the nominal blur (blur_scale times
  /// it for a blurrier edge; CornerQuality::band_half_px). Each run's level and step height come from
  /// the band's pixels, so a wider band keeps more of the offset's information (docs/crb.md, what the
  /// levels cost) but reaches farther onto the table's texture and the finger's shading.
  double pixel_fit_half_px = 3.5;
  /// The camera's encoding gamma: a pixel is 255 (linear / 255)^(1 / gamma)
  /// (scenario.h ImagingModel::gamma); 1 = linear. The step fit models a
  /// blurred step in linear light, so it fits the pixels mapped back through
  /// this curve: fitted to gamma-encoded pixels, the step's asymmetric
  /// shoulders pull the crossing towards the dark side. The gradient tests
  /// (min_gradient, max_flank_ratio) stay on the pixels as they are.
  double gamma = 1.0;
  /// A corner whose predicted standard deviation (CornerQuality::std_px)
  /// exceeds this is not reported. The prediction stays as honest above
  /// 0.15 px as below it: at read noise 8 on three scenarios the corners
  /// with a std over 0.15 px show a mean squared Mahalanobis error of
  /// 2.2-3.3 against 3.4-3.6 for the rest (docs/crb.md). So a noisy corner
  /// is reported with its covariance, and its user weighs it. A consumer that
  /// weighs every corner alike gates on its own noise
  /// (online::OnlineOptions::max_corner_std_sigmas).
  double max_std_px = 0.5;
  /// Between the two edges. The intersection's covariance carries the
  /// 1 / sin(angle) by which a small angle amplifies the edges' errors, and
  /// max_std_px refuses what that makes too uncertain. This limit only keeps
  /// out nearly parallel edges. One Baxter corner meets its edges at 14.6-15
  /// degrees under blur or noise, and its mean squared Mahalanobis error
  /// there is that of the others (docs/crb.md).
  double min_angle_deg = 10.0;
  double support_px = 10.0;            ///< both edges must have inliers this close to the corner
  /// Per edge, inliers / scan lines inside the image. In a PCC image a disc
  /// beside a fingertip edge hides up to its diameter of it, 40 px of a
  /// 110 px edge on the Franka scenario's camera, and a dim stretch of edge
  /// loses more; the straightness, reach and std gates judge what is left.
  double min_coverage = 0.4;
  double max_turn_deg = 6.0;           ///< fitted edge direction vs predicted
  /// With at least 5 corners found: fit one camera pose to them (iterated
  /// update from the prediction) and reject those it does not explain within
  /// this many pixels (an occluder's own corner that looks like a fingertip's). 0: off.
  double max_pose_residual_px = 0.6;

  // --- the side edge (non-coplanar evidence) -------------------------------
  /// Measure the box edge that leaves the contact plane towards the camera as
  /// a line in ideal pixels: the third edge of a corner whose model has_side
  /// (from near the corner), or the corner's own vertical edge beyond far_px
  /// (the part its corner fit did not use). The corner itself is unchanged; the line goes into CornerObservation::side
  /// for the pose solve (differential.h refine_motion_with_lines).
  bool side_edges = true;
  double side_far_px = 280.0;      ///< last scan line along the side edge
  /// Between its scan lines: the crease between two lit faces of one finger
  /// has a weak step (~10 grey levels/px against ~50 at the contact-plane
  /// edges), so its points scatter by ~0.2 px; dense lines make up for it.
  double side_step_px = 1.0;
  double side_max_residual_px = 0.4;  ///< rms of its inliers about the line
  double side_min_coverage = 0.4;     ///< inliers / scan lines inside the image
  double side_half_px = 4.0;       ///< first pass: scan half-width about the predicted line
  int side_min_points = 20;        ///< inliers
};

struct CornerQuality {
  double residual_px[2] = {0.0, 0.0};  ///< rms distance of each edge's inliers from its line
  /// The rms of each edge's inliers' own standard deviations across the edge,
  /// each from its step fit (the residual_px a straight edge would show).
  double point_sigma_px[2] = {0.0, 0.0};
  int inliers[2] = {0, 0};
  int scanned[2] = {0, 0};
  /// The stretch of each edge the fine pass scans and its line is fitted to:
  /// from its first scan line to its last, px from the corner along the edge
  /// (CornerOptions::near_px, wider at an acute corner or for a blurrier
  /// edge, to far_px or 2 px before the edge's end).
  double span_px[2][2] = {{0.0, 0.0}, {0.0, 0.0}};
  /// How far either side of each edge the pixels its line was fitted to reach, px across it: the
  /// every-pixel fit's band (CornerOptions::pixel_fit_half_px, scaled with the blur) where that line
  /// is the one intersected, else the scan lines' step fits' span. Each run's two levels are found
  /// within it.
  double band_half_px[2] = {0.0, 0.0};
  double angle_deg = 0.0;              ///< between the two edges
  double gradient = 0.0;               ///< mean edge strength, grey levels per pixel
  double offset_px = 0.0;              ///< distance from the prediction
  double search_radius_px = 0.0;       ///< the search radius that found it
  /// The two fitted edges in undistorted pixel coordinates (where they are
  /// straight): a point on each and its unit direction.
  Eigen::Vector2d edge_point[2] = {Eigen::Vector2d::Zero(), Eigen::Vector2d::Zero()};
  Eigen::Vector2d edge_dir[2] = {Eigen::Vector2d::UnitX(), Eigen::Vector2d::UnitY()};
  /// Covariance of the corner (pixels^2) predicted from the two edge fits'
  /// scatter, and the standard deviation along its major axis.
  Eigen::Matrix2d covariance_px2 = Eigen::Matrix2d::Zero();
  double std_px = 0.0;
};

/// A measured side edge: a straight line in ideal (undistorted) pixels. Its
/// offset along the normal n = (-dir.y, dir.x) at a point s along the line
/// from `point` has the error e0 + s e1 with independent e0 (variance
/// offset_var_px2) and e1 (slope_var), from the fit's scatter.
struct SideLine {
  bool visible = false;
  std::string reason;                               ///< why not visible
  Eigen::Vector2d point = Eigen::Vector2d::Zero();  ///< centroid of the inliers, ideal px
  Eigen::Vector2d dir = Eigen::Vector2d::UnitY();   ///< unit, pointing away from the corner
  double offset_var_px2 = 0.0;
  double slope_var = 0.0;
  double s_min_px = 0.0, s_max_px = 0.0;            ///< the inliers' extent along dir from point
  double residual_px = 0.0;
  int inliers = 0;
  int scanned = 0;
  /// The 3D edge's direction from the corner (gripper frame).
  Eigen::Vector3d dir_in_gripper = Eigen::Vector3d::UnitZ();
  /// Variance of the offset at s (px^2) and the covariance of the offsets at s and t.
  double offset_covariance(double s, double t) const { return offset_var_px2 + s * t * slope_var; }
};

struct CornerObservation {
  std::string name;
  Eigen::Vector2d px = Eigen::Vector2d::Zero();  ///< distorted pixel, when visible
  bool visible = false;
  std::string reason;  ///< why not visible
  CornerQuality quality;
  SideLine side;       ///< the side edge, when the model has one and options.side_edges
};

/// `o` for an image that no frame rate waits on (the off-line PCC image): with
/// pixel_line_fit, which the on-line tracking leaves off for its latency.
CornerOptions offline_corner_options(CornerOptions o = {});

/// Extracts every modelled corner near its prediction from cam_from_gripper;
/// in a PCC image, given the plate the fingertips stand on (see ContactPlate).
/// Throws std::invalid_argument on an empty or non-8-bit image.
std::vector<CornerObservation> extract_corners(const cv::Mat& gray, const CameraModel& cam,
                                               const std::vector<CornerModel>& models,
                                               const Eigen::Isometry3d& cam_from_gripper,
                                               const CornerOptions& options = {},
                                               const ContactPlate* plate = nullptr);

/// Acquisition: the fingertip corners anywhere in the image, using only the
/// edge directions of the nominal view (not its positions): every image
/// corner candidate is tried as each model corner; the best are kept when a
/// single camera pose explains them (iterated update, eq 17 start: at least
/// four corners), or in a PCC view, given the plate, a single pose on it
/// (eqs 8-10: at least three).
std::vector<CornerObservation> acquire_corners(const cv::Mat& gray, const CameraModel& cam,
                                               const std::vector<CornerModel>& models,
                                               const Eigen::Isometry3d& nominal_cam_from_gripper,
                                               const CornerOptions& options = {},
                                               const ContactPlate* plate = nullptr);

}  // namespace selfview::detect

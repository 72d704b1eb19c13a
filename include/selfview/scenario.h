// Scenario files: one self-viewing set-up (camera, gripper, mount, plate) and
// the disturbance cases to evaluate on it. Format: config/scenarios/README.md.
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "selfview/camera.h"

namespace selfview {

/// Any problem with a scenario file; the message names the file and key.
class ScenarioError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct GripperPoint {
  std::string name;
  Eigen::Vector3d in_gripper = Eigen::Vector3d::Zero();  ///< metres, gripper frame
  bool inner = false;  ///< one of the four corners of the fingertip rectangle
};

/// Where the camera sits on the wrist, in readable terms. Before the turns
/// the camera frame is aligned with the gripper frame (x along the jaw, z
/// along the approach). The camera is then turned by R_x(-tilt) R_y(pan)
/// R_z(roll), so a positive tilt puts it on the gripper's -y side looking
/// towards +y, and placed `distance` behind `aim` along its optical axis.
struct Mount {
  double tilt_rad = 0.0;
  double pan_rad = 0.0;
  double roll_rad = 0.0;
  double distance_m = 0.1;
  Eigen::Vector3d aim_in_gripper = Eigen::Vector3d::Zero();

  Eigen::Isometry3d gripper_from_cam() const;
  Eigen::Isometry3d cam_from_gripper() const { return gripper_from_cam().inverse(); }
};

struct Plate {
  int rows = 8;
  int cols = 8;
  double pitch_m = 0.01;
  double disc_diameter_m = 0.005;
};

/// The paper's mean and max TCP errors (mm, camera axes) for one method.
struct PaperFigures {
  Eigen::Vector3d mean_mm = Eigen::Vector3d::Zero();
  Eigen::Vector3d max_mm = Eigen::Vector3d::Zero();
};

/// A disturbance of the camera mount: the camera body turns about an axis
/// through a pivot, both in the (undisturbed) camera frame. The size is given
/// either as an angle or as the TCP displacement it causes; `spread` is the
/// standard deviation of that size over the trials (same unit).
struct DisturbanceCase {
  std::string name;
  std::string description;
  Eigen::Vector3d axis_in_cam = Eigen::Vector3d::UnitY();  ///< unit vector
  Eigen::Vector3d pivot_in_cam = Eigen::Vector3d::Zero();  ///< metres
  std::optional<double> angle_rad;
  std::optional<double> tcp_displacement_m;
  double spread = 0.0;          ///< radians or metres, as the size
  double axis_jitter_rad = 0.0; ///< standard deviation of the axis direction
  int trials = 20;
  std::map<std::string, PaperFigures> paper;  ///< the paper's table, when it has one
};

/// The parallel-jaw fingers as boxes in the gripper frame: inner faces at
/// x = +-opening/2, `thickness` thick along x, `depth` deep along y (centred),
/// tip faces on z = 0 and the fingers running back along -z for `length`.
struct Fingers {
  double opening_m = 0.050;
  double thickness_m = 0.010;
  double depth_m = 0.016;
  double length_m = 0.120;
  /// Every edge rounded to this radius, in [0, 0.002] and under half the thickness and depth (see
  /// edge_radius_problem). The gripper points stay the sharp box's corners; the renderer draws the
  /// rounding, and the corner extractor corrects for the offset it gives where the edge lines meet
  /// (detect::edge_line_corner_px).
  double edge_radius_m = 0.0;
};

/// Why `r` cannot be the edge radius of fingers `f` (a sentence naming the limits), or empty.
std::string edge_radius_problem(const Fingers& f, double r);

/// What the synthetic camera sees besides the gripper (renderer only).
struct SceneSettings {
  double plate_albedo = 0.80;
  double disc_albedo = 0.06;
  double plate_margin_m = 0.008;       ///< board beyond the outer discs' centres
  double finger_albedo = 0.70;
  double finger_specular = 0.0;        ///< peak radiance of the fingers' Blinn-Phong highlight, [0, 1]
  double finger_shininess = 40.0;      ///< its exponent, [1, 10000]: larger, a smaller, sharper highlight
  double table_albedo = 0.75;
  /// The table top's texture contrast, times the default's (value noise of
  /// about +-0.3 and a faint grain about the albedo); 0: a plain table, <= 3.
  double table_texture = 1.0;
  double plate_table_gap_m = 0.030;    ///< the foam block under the plate (PCC image)
  double table_distance_m = 0.080;     ///< table beyond the fingertips (on-line frames)
  Eigen::Vector3d to_light_in_cam = Eigen::Vector3d(0.25, 0.50, -0.83);
  double ambient = 0.40;
  bool object = true;                  ///< a block on the table between the fingers
  Eigen::Vector3d object_size_m = Eigen::Vector3d(0.018, 0.014, 0.030);
  Eigen::Vector3d object_centre_in_gripper_m = Eigen::Vector3d(0.0, 0.002, 0.065);
  double object_albedo = 0.25;
  // Real prints (defaults: an ideal flat print).
  double ink_bleed = 0.0;              ///< printed disc radius = (1 + this) * nominal, in [-0.1, 0.1]
  /// Marks printed beside the discs: "none", "digits" (a disc's index in
  /// seven-segment strokes), "lines" (a stroke along one side) or "both".
  std::string plate_marks = "none";
  double plate_mark_clearance_m = 0.0005;  ///< gap between a mark and the nearest disc rim
  double plate_mark_stroke_m = 0.0004;     ///< stroke width of the marks
  double plate_bend_m = 0.0;           ///< sagitta of a cylindrical bend of the sheet (along its x), |.| <= 0.005
};

/// Imaging effects of the synthetic camera (an ordinary industrial CCD).
struct Imaging {
  double psf_sigma_px = 0.7;        ///< Gaussian optical blur; 0 = none
  double read_noise_grey = 2.0;     ///< standard deviation, grey levels
  bool shot_noise = true;
  double electrons_per_grey = 60.0; ///< conversion gain for the shot noise
  double gain_grey = 220.0;         ///< grey levels of radiance 1
  double offset_grey = 12.0;        ///< black level
  double vignetting = 0.15;         ///< relative fall-off at the image corners
  double motion_blur_px = 0.0;      ///< length of a linear motion blur; 0 = none
  double motion_blur_angle_rad = 0.0;
  // Harsh effects of real prints and cameras (defaults: none). Light falls
  // on the scene as a multiplier of the radiance, smooth in the image.
  double illumination_ratio = 1.0;     ///< brightest : darkest light of a linear ramp across the image (>= 1)
  double illumination_angle_rad = 0.0; ///< direction of the ramp towards the bright side (0: +u)
  double shadow_depth = 0.0;           ///< fraction of the light a soft shadow takes away, [0, 1)
  double shadow_position = 0.5;        ///< the shadow's edge, as a fraction of the image along its direction
  double shadow_width_px = 40.0;       ///< width of its penumbra (smoothstep), pixels
  double shadow_angle_rad = 0.0;       ///< direction from the lit side into the shadow (0: +u)
  double gamma = 1.0;                  ///< encoding gamma: out = 255 (grey / 255)^(1 / gamma); 1 = linear
  double auto_exposure_grey = 0.0;     ///< > 0: the gain is set so the mean expected grey is this
  int jpeg_quality = 0;                ///< 1..100: JPEG-compressed (OpenCV imencode/imdecode); 0 = none
};

struct Scenario {
  std::string name;
  std::string file;  ///< where it was read from
  CameraModel camera;
  std::vector<GripperPoint> gripper_points;  ///< inner corners first, in file order
  Mount mount;
  Plate plate;
  Fingers fingers;
  SceneSettings scene;
  Imaging imaging;
  double corner_sigma_px = 0.05;
  /// Noise-model constants of the off-line calibration measured on this set-up
  /// (`noise.pcc_corner_cov_scale`, `noise.disc_focal_excess_variance`); unset:
  /// calib::kPccCornerCovScale and calib::kDiscFocalExcessVariance, measured on
  /// config/scenarios/paper.yaml. The off-line and images evaluations use them.
  std::optional<double> pcc_corner_cov_scale;
  std::optional<double> disc_focal_excess_variance;
  std::uint64_t seed = 1;
  std::vector<DisturbanceCase> cases;

  /// Indices of the inner (rectangle) corners, then the others, in file order.
  std::vector<int> inner_indices() const;
  std::vector<int> outer_indices() const;
};

/// Reads and validates a scenario; throws ScenarioError naming file and key.
Scenario load_scenario(const std::string& path);

/// The camera motion of a disturbance of a given size (radians) about the
/// case's axis and pivot: cam_new_from_cam, i.e. the inverse of the body
/// motion p -> R (p - pivot) + pivot.
Eigen::Isometry3d disturbance_cam_new_from_cam(const Eigen::Vector3d& axis_in_cam,
                                               const Eigen::Vector3d& pivot_in_cam, double angle_rad);

/// One draw of a case's disturbance: the axis (jittered) and the signed angle.
struct DisturbanceDraw {
  Eigen::Vector3d axis_in_cam = Eigen::Vector3d::UnitY();
  double angle_rad = 0.0;
};

/// Draws a case's disturbance as the evaluation does: the axis turned by a
/// Gaussian angle of std axis_jitter_rad, then the size (angle, or the TCP
/// displacement turned into an angle for the TCP at tcp_in_cam) with its spread.
DisturbanceDraw draw_disturbance(const DisturbanceCase& c, const Eigen::Vector3d& tcp_in_cam,
                                 std::mt19937_64& rng);

/// Angle (radians, signed like the displacement) that moves a point at
/// `point_in_cam` by |tcp_displacement_m| about the given axis and pivot: the
/// chord 2 r sin(angle/2) with r the point's distance from the axis.
/// Throws std::invalid_argument if the displacement exceeds 2 r.
double angle_for_displacement(const Eigen::Vector3d& axis_in_cam, const Eigen::Vector3d& pivot_in_cam,
                              const Eigen::Vector3d& point_in_cam, double tcp_displacement_m);

}  // namespace selfview

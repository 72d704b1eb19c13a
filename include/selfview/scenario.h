// Scenario files: one self-viewing set-up (camera, gripper, mount, plate) and
// the disturbance cases to evaluate on it. Format: config/scenarios/README.md.
#pragma once

#include <cstdint>
#include <map>
#include <optional>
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

struct Scenario {
  std::string name;
  std::string file;  ///< where it was read from
  CameraModel camera;
  std::vector<GripperPoint> gripper_points;  ///< inner corners first, in file order
  Mount mount;
  Plate plate;
  double corner_sigma_px = 0.05;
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

/// Angle (radians, signed like the displacement) that moves a point at
/// `point_in_cam` by |tcp_displacement_m| about the given axis and pivot: the
/// chord 2 r sin(angle/2) with r the point's distance from the axis.
/// Throws std::invalid_argument if the displacement exceeds 2 r.
double angle_for_displacement(const Eigen::Vector3d& axis_in_cam, const Eigen::Vector3d& pivot_in_cam,
                              const Eigen::Vector3d& point_in_cam, double tcp_displacement_m);

}  // namespace selfview

// PCC from one image against AX = XB hand-eye calibration from many robot
// poses, as the robot's kinematic error grows: `selfview evaluate SCENARIO
// --mode axxb`.
//
// The arm (sim/arm.h) is urdf/puma_like.urdf with the gripper's TCP 0.17 m
// beyond its flange and the camera on the gripper by the scenario's mount.
// Per trial:
//  - the true arm is one seeded draw of the level's errors (joint zero
//    offsets, link lengths and twists; encoder noise per reading). The same
//    standard-normal draws are scaled at every level (common random
//    numbers), so the levels differ by the size of the error only;
//  - the views: N camera poses looking at the plate (the pose strategy
//    below), reached by the nominal model's inverse kinematics. The robot
//    reports the nominal model's flange pose of its joint readings; the
//    camera really sits where the perturbed model puts it;
//  - each view is rendered (the plate alone: the fingers are not drawn,
//    which only helps the detector), the plate found by the front-end
//    (detect_plate with the camera known) and its pose taken by exterior
//    orientation (online::solve_pose, iterated). The discs are identified
//    (given their lattice index) by the renderer's truth, as a coded target
//    (ChArUco, an asymmetric grid) identifies its points in practice: the
//    symmetric disc grid alone leaves the lattice's turn ambiguous between
//    views, which AX = XB cannot tolerate. Positions are the detector's;
//  - AX = XB: OpenCV calibrateHandEye with each of its five methods (Tsai,
//    Park, Horaud, Andreff, Daniilidis) and ViSP vpHandEyeCalibration, from
//    the reported gripper poses and the measured plate poses;
//  - PCC: one rendered PCC image through calib::calibrate_hand_eye (the
//    `selfview calibrate-hand-eye` code path, its joint estimate), camera
//    known as for the AX = XB views. It takes no robot pose.
// Both are compared with the true cam_from_gripper: TCP error = the
// distance between the estimated and the true TCP in the camera frame (mm),
// rotation error = the angle of R_true R_est^T (deg).
//
// Pose strategy, after Tsai & Lenz (1989) and the easy_handeye / MoveIt
// calibration advice (large rotations between stations, about non-parallel
// axes; the target near the camera; many stations): view i looks at the
// plate centre (+-5 mm) from 0.12-0.16 m, tilted 15-35 deg from the plate's
// normal towards azimuth i x 137.5 deg (the golden angle: any first N views
// are spread round the circle, so the tilt axes are non-parallel), and
// turned about its optical axis by +-(10-40) deg, alternating in sign; a
// view the arm cannot reach within its joint limits is drawn again. The
// views of a smaller N are the first N of the larger ones.
//
// The on-line part: the mount drifts by a scenario case's amount (the
// paper's Tables 1 and 2). AX = XB must recalibrate: N new poses (robot
// motion at the URDF's joint speed limit, each move as long as its largest
// joint turn, plus a settling time per pose; compute measured) - against
// the on-line calibrator's update on one frame (measured).
#pragma once

#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "selfview/scenario.h"
#include "selfview/sim/arm.h"
#include "selfview/sim/renderer.h"

namespace selfview::calib {

/// The levels of the table; the figures they stand for are in
/// docs/axxb.md (published repeatability and absolute accuracy of arms).
std::vector<sim::KinematicErrorLevel> default_kinematic_levels();

struct AxxbEvaluationOptions {
  int trials = 50;
  std::uint64_t seed = 1;
  int views = 15;                                 ///< N of the level table
  std::vector<int> view_counts = {5, 10, 15, 20, 30};  ///< the N table (at the typical level)
  std::vector<sim::KinematicErrorLevel> levels = default_kinematic_levels();
  int typical_level = 3;   ///< index into levels: the N table and the on-line part
  bool online = true;      ///< the on-line part (the scenario's cases)
  /// Trials of the on-line part (the first ones): each renders N more views
  /// per case, and its contrast needs fewer than the tables' percentiles.
  int online_trials = 20;
  double settle_s = 1.0;   ///< per pose: the arm settles, the image is taken
  double joint_speed_rad_s = sim::kPumaLikeJointSpeedRadS;
  /// The renderer's samples per edge pixel (sim::RenderOptions::supersamples, a Fibonacci
  /// number): the truth is as exact as the lattice (CornerEvaluationOptions::supersamples).
  int supersamples = sim::kEvaluationSupersamples;
};

struct ErrorStats {
  int n = 0;
  double mean = std::numeric_limits<double>::quiet_NaN();
  double p95 = std::numeric_limits<double>::quiet_NaN();
  double max = std::numeric_limits<double>::quiet_NaN();
};
ErrorStats error_stats(std::vector<double> v);

struct MethodErrors {
  std::string method;
  ErrorStats tcp_mm, rot_deg;
  int failures = 0;
  std::vector<std::string> failure_reasons;  ///< the first few
  std::vector<double> tcp_mm_per_trial, rot_deg_per_trial;  ///< NaN: failed
};

/// One row of a table: a level (at options.views views) or a view count (at the typical level).
struct AxxbRow {
  std::string level;
  int views = 0;
  ErrorStats robot_tcp_mm, robot_rot_deg;  ///< the arm's own error at the views (reported vs true flange)
  std::vector<MethodErrors> methods;       ///< the AX = XB methods, then "PCC"
  int views_lost = 0;                      ///< views whose plate was not found
};

struct AxxbOnlineCase {
  std::string name;
  double tcp_displacement_mm = 0.0;  ///< mean |TCP shift| the drift causes
  MethodErrors online;               ///< the on-line calibrator, one frame
  double online_ms_median = 0.0;     ///< its process() time
  std::string online_modes;          ///< update / recalibrate counts
  std::vector<MethodErrors> axxb;    ///< full recalibration, options.views poses, typical level
  double robot_motion_s_mean = 0.0;  ///< the N moves and settling
  double axxb_compute_ms_median = 0.0;  ///< detection + pose of the N views + one solve (all six: the slowest)
};

struct AxxbEvaluation {
  AxxbEvaluationOptions options;
  std::string scenario;
  std::vector<AxxbRow> by_level;  ///< options.levels, options.views views
  std::vector<AxxbRow> by_views;  ///< options.view_counts at the typical level
  std::vector<AxxbOnlineCase> online;
  double render_ms_mean = 0.0, measure_ms_mean = 0.0;  ///< per plate view
  std::vector<std::string> method_order;
  int views_redrawn = 0;  ///< planned views the arm could not reach (drawn again)
  double seconds = 0.0;
};

AxxbEvaluation evaluate_axxb(const Scenario& s, const AxxbEvaluationOptions& options = {});
nlohmann::json to_json(const AxxbEvaluation& e);
std::string format_table(const AxxbEvaluation& e);
/// Four panels: TCP and rotation error against the level and against N
/// (mean solid, 95th percentile dashed, the robot's own TCP error grey),
/// with `command` (what made it) at the foot.
cv::Mat plot_axxb(const AxxbEvaluation& e, const std::string& command);

}  // namespace selfview::calib

// The jaw opening as a seventh unknown of the on-line solve. The
// fingertip corners sit at x = +-opening/2 (inner) and +-(opening/2 +
// thickness) (outer) in the gripper frame (scenario.h, Fingers), so opening
// the jaw by Delta moves every corner by sign(x) Delta/2 along gripper x and
// leaves the TCP (the origin, centred between the jaws) where it is.
#pragma once

#include <optional>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "selfview/camera.h"
#include "selfview/differential.h"
#include "selfview/scenario.h"

namespace selfview::online {

/// The gripper points of a jaw opening, from points modelled at `nominal_opening_m`.
std::vector<Eigen::Vector3d> points_for_opening(const std::vector<GripperPoint>& points, double nominal_opening_m,
                                                double opening_m);

/// d G_p / d opening for each point: (sign(x)/2, 0, 0).
std::vector<Eigen::Vector3d> opening_directions(const std::vector<GripperPoint>& points);

/// Stacked Jacobian (2n x 7) of the distorted pixels of
/// cam_new_from_base * base_cam_from_gripper * (G_p_i + (o - o0) a_i) with
/// respect to a left perturbation [w; v] of cam_new_from_base (columns 0-5,
/// as motion_jacobian in differential.h) and the opening o (column 6), at
/// the points `gripper_points_at_o` = G_p_i + (o - o0) a_i. nullopt if a point
/// is not imageable. `projected` receives the 2n pixels.
std::optional<Eigen::MatrixXd> motion_opening_jacobian(const CameraModel& cam,
                                                       const Eigen::Isometry3d& cam_new_from_base,
                                                       const Eigen::Isometry3d& base_cam_from_gripper,
                                                       const std::vector<Eigen::Vector3d>& gripper_points_at_o,
                                                       const std::vector<Eigen::Vector3d>& opening_dirs,
                                                       Eigen::VectorXd* projected = nullptr);

struct MotionOpeningEstimate {
  MotionEstimate motion;          ///< cam_new_from_base, its status, residual, covariance (6x6 marginal)
  double opening_m = 0.0;
  double opening_sigma_m = 0.0;   ///< NaN without a noise level
};

/// Gauss-Newton over (motion, opening), n >= 4 points (8 equations for 7
/// unknowns), from `initial_motion` and `initial_opening_m`, the points
/// weighted by options.point_weights. Same statuses as refine_motion; the
/// motion covariance is the 6x6 block of the joint one.
MotionOpeningEstimate refine_motion_and_opening(const CameraModel& cam, const Eigen::Isometry3d& base_cam_from_gripper,
                                                const std::vector<GripperPoint>& points, double nominal_opening_m,
                                                const std::vector<Eigen::Vector2d>& observed_px,
                                                const Eigen::Isometry3d& initial_motion, double initial_opening_m,
                                                const IterationOptions& options = {});

}  // namespace selfview::online

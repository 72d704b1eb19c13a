// Layer 2, ROS-free: the calibrator's covariance in the form
// geometry_msgs/PoseWithCovariance wants for the published gripper_from_cam.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace selfview::node {

/// The calibrator's covariance is a left perturbation of cam_from_gripper in
/// the camera frame, xi = [w; v] (rad, m):  cam_from_gripper_true =
/// Exp(xi) * cam_from_gripper. The published pose is gripper_from_cam (the
/// camera in the gripper frame); ROS orders its covariance (x, y, z, rot X,
/// rot Y, rot Z) about the parent's (gripper's) fixed axes:
///   p_true = p + dp,  R_true = Exp(dtheta) * R.
/// Inverting, gripper_from_cam_true = gripper_from_cam * Exp(-xi), i.e. to
/// first order dp = -R v and dtheta = -R w with R the camera's rotation in
/// the gripper. Returns J Sigma J^T, J = -[[0, R], [R, 0]].
inline Eigen::Matrix<double, 6, 6> ros_pose_covariance(const Eigen::Isometry3d& gripper_from_cam,
                                                       const Eigen::Matrix<double, 6, 6>& cov_cam_left) {
  const Eigen::Matrix3d R = gripper_from_cam.linear();
  Eigen::Matrix<double, 6, 6> J = Eigen::Matrix<double, 6, 6>::Zero();
  J.block<3, 3>(0, 3) = -R;
  J.block<3, 3>(3, 0) = -R;
  return J * cov_cam_left * J.transpose();
}

}  // namespace selfview::node

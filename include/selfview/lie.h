// SO(3) / SE(3) helpers used by the differential update (paper section 4).
//
// Conventions
// - A motion vector xi = [delta_x, delta_y, delta_z, d_x, d_y, d_z]^T is ordered
//   as the unknowns of eq 17: rotation first (radians), translation second (metres).
// - `motion_exp(xi)` is the exact rigid motion  p -> Exp(delta) p + d, i.e.
//   Trans(d) * Rot(delta) with the rotation taken by the exponential map. Its
//   first-order expansion is the paper's Delta* of eq 12, so it is the
//   orthonormal counterpart of eq 13.
// - `motion_log` is its inverse: delta = Log(R), d = t.
#pragma once

#include <algorithm>
#include <cmath>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace selfview {

using Vector6d = Eigen::Matrix<double, 6, 1>;
using Matrix6d = Eigen::Matrix<double, 6, 6>;

/// Skew-symmetric matrix: hat(w) * v == w.cross(v).
inline Eigen::Matrix3d hat(const Eigen::Vector3d& w) {
  Eigen::Matrix3d m;
  m << 0.0, -w.z(), w.y(),  //
      w.z(), 0.0, -w.x(),   //
      -w.y(), w.x(), 0.0;
  return m;
}

/// SO(3) exponential (Rodrigues). Exact for any |w|; uses the Taylor series
/// below 1e-8 rad so that the result is orthonormal to machine precision.
inline Eigen::Matrix3d so3_exp(const Eigen::Vector3d& w) {
  const double theta2 = w.squaredNorm();
  const Eigen::Matrix3d W = hat(w);
  if (theta2 < 1e-16) {
    // R = I + W + W^2/2 + O(theta^3); re-orthonormalise to keep det = 1.
    Eigen::Matrix3d r = Eigen::Matrix3d::Identity() + W + 0.5 * W * W;
    return Eigen::Quaterniond(r).normalized().toRotationMatrix();
  }
  return Eigen::AngleAxisd(std::sqrt(theta2), w / std::sqrt(theta2)).toRotationMatrix();
}

/// SO(3) logarithm: the rotation vector of R (|result| in [0, pi]).
/// Precondition: R is a rotation matrix (orthonormal, det +1).
inline Eigen::Vector3d so3_log(const Eigen::Matrix3d& R) {
  const Eigen::AngleAxisd aa(R);
  return aa.angle() * aa.axis();
}

/// The exact differential motion of eq 11 without linearisation:
/// p -> Exp(delta) p + d.
inline Eigen::Isometry3d motion_exp(const Vector6d& xi) {
  Eigen::Isometry3d m = Eigen::Isometry3d::Identity();
  m.linear() = so3_exp(xi.head<3>());
  m.translation() = xi.tail<3>();
  return m;
}

/// Inverse of motion_exp: [Log(R); t].
inline Vector6d motion_log(const Eigen::Isometry3d& m) {
  Vector6d xi;
  xi.head<3>() = so3_log(m.linear());
  xi.tail<3>() = m.translation();
  return xi;
}

/// The paper's Delta* (eq 12): the first-order motion matrix. Its 3x3 block
/// is I + hat(delta), which is NOT orthonormal for delta != 0.
inline Eigen::Matrix4d delta_star(const Vector6d& xi) {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() += hat(xi.head<3>());
  m.topRightCorner<3, 1>() = xi.tail<3>();
  return m;
}

/// || R^T R - I ||_F of the upper-left 3x3 block: how far a "rotation" is
/// from orthonormal.
inline double orthonormality_error(const Eigen::Matrix4d& m) {
  const Eigen::Matrix3d r = m.topLeftCorner<3, 3>();
  return (r.transpose() * r - Eigen::Matrix3d::Identity()).norm();
}

/// Angle of a rotation in radians, in [0, pi].
inline double rotation_angle(const Eigen::Matrix3d& R) {
  const double c = std::clamp((R.trace() - 1.0) * 0.5, -1.0, 1.0);
  // acos loses precision near 0; use the norm of the log for small angles.
  return c > 0.999 ? so3_log(R).norm() : std::acos(c);
}

}  // namespace selfview

// Seeded synthetic problems for the tests: the paper's geometry with random
// variations, and a central-difference Jacobian checker.
#pragma once

#include <random>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "selfview/camera.h"
#include "selfview/lie.h"

namespace selfview::test {

inline CameraModel paper_camera() { return CameraModel::paper(768, 576, 962.0, 1.9e-7); }

/// The six fingertip corners of config/scenarios/paper.yaml (inner four first).
inline std::vector<Eigen::Vector3d> paper_gripper_points() {
  return {{-0.025, -0.008, 0.0}, {0.025, -0.008, 0.0}, {0.025, 0.008, 0.0},
          {-0.025, 0.008, 0.0},  {0.035, -0.008, 0.0}, {-0.035, -0.008, 0.0}};
}

/// cam_from_gripper of the paper's mount: tilted 32 deg, 0.1 m from the TCP.
inline Eigen::Isometry3d paper_cam_from_gripper() {
  const double tilt = 32.0 * M_PI / 180.0;
  Eigen::Isometry3d gripper_from_cam = Eigen::Isometry3d::Identity();
  gripper_from_cam.linear() = Eigen::AngleAxisd(-tilt, Eigen::Vector3d::UnitX()).toRotationMatrix();
  gripper_from_cam.translation() = -0.1 * gripper_from_cam.linear().col(2);
  return gripper_from_cam.inverse();
}

inline Eigen::Vector3d random_unit(std::mt19937_64& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  return Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized();
}

/// A random rigid motion with rotation angle `angle` and translation length `dist`.
inline Eigen::Isometry3d random_motion(std::mt19937_64& rng, double angle, double dist) {
  Eigen::Isometry3d m = Eigen::Isometry3d::Identity();
  m.linear() = so3_exp(random_unit(rng) * angle);
  m.translation() = random_unit(rng) * dist;
  return m;
}

/// A plate pose seen from the camera: plate origin ~0.1 m ahead, normal
/// tilted up to `max_tilt` from the optical axis, z pointing away from the camera.
inline Eigen::Isometry3d random_plate_pose(std::mt19937_64& rng, double max_tilt = 0.8) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Eigen::Isometry3d p = Eigen::Isometry3d::Identity();
  const Eigen::Vector3d tilt_axis(u(rng), u(rng), 0.0);
  p.linear() = so3_exp(tilt_axis.normalized() * (max_tilt * std::abs(u(rng)))) *
               so3_exp(Eigen::Vector3d::UnitZ() * M_PI * u(rng));
  p.translation() << 0.01 * u(rng), 0.01 * u(rng), 0.1 + 0.02 * u(rng);
  return p;
}

/// Central-difference Jacobian of f: R^n -> R^m at x.
template <typename F>
Eigen::MatrixXd numeric_jacobian(F f, const Eigen::VectorXd& x, double h) {
  const Eigen::VectorXd f0 = f(x);
  Eigen::MatrixXd J(f0.size(), x.size());
  for (int i = 0; i < x.size(); ++i) {
    Eigen::VectorXd xp = x, xm = x;
    xp(i) += h;
    xm(i) -= h;
    J.col(i) = (f(xp) - f(xm)) / (2.0 * h);
  }
  return J;
}

/// Largest entry of |A - B| relative to the largest entry of |B| (or 1).
inline double rel_error(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B) {
  return (A - B).cwiseAbs().maxCoeff() / std::max(1.0, B.cwiseAbs().maxCoeff());
}

}  // namespace selfview::test

// Private: the Ceres cost functions of the off-line calibration.
#pragma once

#include <ceres/ceres.h>

#include "selfview/calib/camera_calib.h"

namespace selfview::calib {

/// Residual (predicted - observed) / sigma of one plate point, analytic
/// Jacobians. With a tied aspect, fy = aspect * fx and
/// the fy column is folded into fx.
class ReprojectionCost final : public ceres::SizedCostFunction<2, 5, 6> {
 public:
  ReprojectionCost(int w, int h, Eigen::Vector3d p, Eigen::Vector2d obs, double aspect, double sigma = 1.0)
      : w_(w), h_(h), p_(std::move(p)), obs_(std::move(obs)), aspect_(aspect), inv_sigma_(1.0 / sigma) {}

  bool Evaluate(double const* const* params, double* residuals, double** jacobians) const override {
    Eigen::Matrix<double, 5, 1> q = Eigen::Map<const Eigen::Matrix<double, 5, 1>>(params[0]);
    if (aspect_ > 0.0) q(1) = aspect_ * q(0);
    const Vector6d pose = Eigen::Map<const Vector6d>(params[1]);
    Eigen::Matrix<double, 2, 5> dq;
    Eigen::Matrix<double, 2, 6> dpose;
    const bool want = jacobians != nullptr;
    const auto px = reproject(q, w_, h_, pose, p_, want ? &dq : nullptr, want ? &dpose : nullptr);
    if (!px) return false;
    { Eigen::Map<Eigen::Vector2d> m1_(residuals); m1_ = (*px - obs_) * inv_sigma_; }
    if (jacobians) {
      if (aspect_ > 0.0) {
        dq.col(0) += aspect_ * dq.col(1);
        dq.col(1).setZero();
      }
      dq *= inv_sigma_;
      dpose *= inv_sigma_;
      if (jacobians[0]) { Eigen::Map<Eigen::Matrix<double, 2, 5, Eigen::RowMajor>> m2_(jacobians[0]); m2_ = dq; }
      if (jacobians[1]) { Eigen::Map<Eigen::Matrix<double, 2, 6, Eigen::RowMajor>> m3_(jacobians[1]); m3_ = dpose; }
    }
    return true;
  }

 private:
  int w_, h_;
  Eigen::Vector3d p_;
  Eigen::Vector2d obs_;
  double aspect_;  ///< > 0: fy tied to aspect * fx
  double inv_sigma_;
};

/// A point whose plate coordinates are a planar motion g = (theta, sx, sy)
/// (eq 7) of a gripper point: P = Rz(theta) (Gx, Gy) + s, z = Gz. The gripper
/// point is fixed, or the rectangle corner (sign_x a, sign_y b, 0) with the
/// half sides ab = (a, b) a parameter block (the inferred-gripper mode).
class PlanarPointCost final : public ceres::SizedCostFunction<2, 5, 6, 3, 2> {
 public:
  /// Isotropic noise: sigma per coordinate.
  PlanarPointCost(int w, int h, Eigen::Vector3d g, Eigen::Vector2d signs, Eigen::Vector2d obs, double aspect,
                  double sigma)
      : PlanarPointCost(w, h, std::move(g), std::move(signs), std::move(obs), aspect,
                        Eigen::Matrix2d(Eigen::Matrix2d::Identity() / sigma)) {}
  /// General noise: residual = sqrt_info (projected - observed), sqrt_info^T sqrt_info = covariance^-1.
  PlanarPointCost(int w, int h, Eigen::Vector3d g, Eigen::Vector2d signs, Eigen::Vector2d obs, double aspect,
                  const Eigen::Matrix2d& sqrt_info)
      : w_(w), h_(h), g_(std::move(g)), signs_(std::move(signs)), obs_(std::move(obs)), aspect_(aspect),
        inv_sigma_(sqrt_info) {}

  bool Evaluate(double const* const* params, double* residuals, double** jacobians) const override {
    Eigen::Matrix<double, 5, 1> q = Eigen::Map<const Eigen::Matrix<double, 5, 1>>(params[0]);
    if (aspect_ > 0.0) q(1) = aspect_ * q(0);
    const Vector6d pose = Eigen::Map<const Vector6d>(params[1]);
    const double th = params[2][0], c = std::cos(th), s = std::sin(th);
    const bool rect = signs_.squaredNorm() > 0.0;
    const Eigen::Vector2d gxy = rect ? Eigen::Vector2d(signs_.x() * params[3][0], signs_.y() * params[3][1])
                                     : Eigen::Vector2d(g_.head<2>());
    const Eigen::Vector3d P(c * gxy.x() - s * gxy.y() + params[2][1], s * gxy.x() + c * gxy.y() + params[2][2], g_.z());
    Eigen::Matrix<double, 2, 5> dq;
    Eigen::Matrix<double, 2, 6> dpose;
    Matrix23d dP;
    const bool want = jacobians != nullptr;
    const auto px = reproject(q, w_, h_, pose, P, want ? &dq : nullptr, want ? &dpose : nullptr, want ? &dP : nullptr);
    if (!px) return false;
    { Eigen::Map<Eigen::Vector2d> m4_(residuals); m4_ = inv_sigma_ * (*px - obs_); }
    if (!jacobians) return true;
    if (aspect_ > 0.0) {
      dq.col(0) += aspect_ * dq.col(1);
      dq.col(1).setZero();
    }
    Eigen::Matrix<double, 3, 3> dP_dg;
    dP_dg << -s * gxy.x() - c * gxy.y(), 1, 0,  //
        c * gxy.x() - s * gxy.y(), 0, 1,       //
        0, 0, 0;
    Eigen::Matrix<double, 3, 2> dP_dab = Eigen::Matrix<double, 3, 2>::Zero();
    if (rect) {
      dP_dab.col(0) << c * signs_.x(), s * signs_.x(), 0;
      dP_dab.col(1) << -s * signs_.y(), c * signs_.y(), 0;
    }
    if (jacobians[0]) { Eigen::Map<Eigen::Matrix<double, 2, 5, Eigen::RowMajor>> m5_(jacobians[0]); m5_ = inv_sigma_ * dq; }
    if (jacobians[1]) { Eigen::Map<Eigen::Matrix<double, 2, 6, Eigen::RowMajor>> m6_(jacobians[1]); m6_ = inv_sigma_ * dpose; }
    if (jacobians[2]) {
      Eigen::Map<Eigen::Matrix<double, 2, 3, Eigen::RowMajor>> J2(jacobians[2]);
      J2 = inv_sigma_ * dP * dP_dg;
    }
    if (jacobians[3]) {
      Eigen::Map<Eigen::Matrix<double, 2, 2, Eigen::RowMajor>> J3(jacobians[3]);
      J3 = inv_sigma_ * dP * dP_dab;
    }
    return true;
  }

 private:
  int w_, h_;
  Eigen::Vector3d g_;
  Eigen::Vector2d signs_;  ///< (0, 0): fixed gripper point
  Eigen::Vector2d obs_;
  double aspect_;
  Eigen::Matrix2d inv_sigma_;  ///< square-root information
};

/// Solver options of the calibrations' refinements: tolerances tight enough
/// that the covariance is taken at the optimum, one thread (deterministic).
inline ceres::Solver::Options tight_solver_options(ceres::LinearSolverType linear_solver, int max_iterations) {
  ceres::Solver::Options so;
  so.linear_solver_type = linear_solver;
  so.max_num_iterations = max_iterations;
  so.function_tolerance = 1e-14;
  so.parameter_tolerance = 1e-14;
  so.gradient_tolerance = 1e-16;
  so.num_threads = 1;
  return so;
}

}  // namespace selfview::calib

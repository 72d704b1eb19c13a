#include "selfview/online/jaw.h"

#include <cmath>
#include <limits>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>

namespace selfview::online {

std::vector<Eigen::Vector3d> opening_directions(const std::vector<GripperPoint>& points) {
  std::vector<Eigen::Vector3d> a;
  a.reserve(points.size());
  for (const auto& p : points) a.emplace_back(p.in_gripper.x() > 0.0 ? 0.5 : -0.5, 0.0, 0.0);
  return a;
}

std::vector<Eigen::Vector3d> points_for_opening(const std::vector<GripperPoint>& points, double nominal_opening_m,
                                                double opening_m) {
  const auto a = opening_directions(points);
  std::vector<Eigen::Vector3d> out;
  out.reserve(points.size());
  for (size_t i = 0; i < points.size(); ++i) out.push_back(points[i].in_gripper + (opening_m - nominal_opening_m) * a[i]);
  return out;
}

std::optional<Eigen::MatrixXd> motion_opening_jacobian(const CameraModel& cam, const Eigen::Isometry3d& M,
                                                       const Eigen::Isometry3d& base,
                                                       const std::vector<Eigen::Vector3d>& g,
                                                       const std::vector<Eigen::Vector3d>& a,
                                                       Eigen::VectorXd* projected) {
  const size_t n = g.size();
  Eigen::MatrixXd J(2 * n, 7);
  if (projected) projected->resize(2 * n);
  const Eigen::Matrix3d R = M.linear() * base.linear();
  Matrix23d dp;
  for (size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d q = M * (base * g[i]);
    const auto px = project(cam, q, &dp);
    if (!px) return std::nullopt;
    J.block<2, 3>(2 * i, 0) = -dp * hat(q);
    J.block<2, 3>(2 * i, 3) = dp;
    J.block<2, 1>(2 * i, 6) = dp * (R * a[i]);
    if (projected) projected->segment<2>(2 * i) = *px;
  }
  return J;
}

MotionOpeningEstimate refine_motion_and_opening(const CameraModel& cam, const Eigen::Isometry3d& base,
                                                const std::vector<GripperPoint>& points, double o0,
                                                const std::vector<Eigen::Vector2d>& obs,
                                                const Eigen::Isometry3d& initial_motion, double initial_opening,
                                                const IterationOptions& options) {
  detail::check_sizes(points.size(), obs.size(), "motion and opening");
  detail::check_point_weights(options.point_weights, points.size(), "motion and opening");
  MotionOpeningEstimate out;
  MotionEstimate& est = out.motion;
  const size_t n = points.size();
  if (n < 4) {
    est.status = MotionStatus::kTooFewPoints;
    return out;
  }
  const auto a = opening_directions(points);
  std::vector<Eigen::Vector3d> in_cam;
  for (const auto& p : points) in_cam.push_back(base * p.in_gripper);
  if (detail::collinear(in_cam, options.linear.min_collinearity)) {
    est.status = MotionStatus::kCollinear;
    return out;
  }
  using Matrix7d = Eigen::Matrix<double, 7, 7>;
  using Vector7d = Eigen::Matrix<double, 7, 1>;
  Eigen::Isometry3d M = initial_motion;
  double o = initial_opening;
  Matrix7d N, Ninv;
  Vector7d g7;
  double ss = 0.0, ssw = 0.0;
  const auto linearise = [&]() {
    const auto J = motion_opening_jacobian(cam, M, base, points_for_opening(points, o0, o), a, nullptr);
    if (!J) return false;
    Eigen::VectorXd r(2 * n);
    const auto pts = points_for_opening(points, o0, o);
    for (size_t i = 0; i < n; ++i) r.segment<2>(2 * i) = obs[i] - *project(cam, M * (base * pts[i]));
    ss = r.squaredNorm();
    if (options.point_weights.empty()) {
      N = J->transpose() * *J;
      g7 = J->transpose() * r;
      ssw = ss;
    } else {
      Eigen::MatrixXd WJ(2 * n, 7);
      Eigen::VectorXd Wr(2 * n);
      for (size_t i = 0; i < n; ++i) {
        WJ.middleRows<2>(2 * i) = options.point_weights[i] * J->middleRows<2>(2 * i);
        Wr.segment<2>(2 * i) = options.point_weights[i] * r.segment<2>(2 * i);
      }
      N = J->transpose() * WJ;
      g7 = J->transpose() * Wr;
      ssw = r.dot(Wr);
    }
    return true;
  };
  const auto solve = [&](Vector7d* x) {
    const Vector7d dinv = N.diagonal().cwiseMax(std::numeric_limits<double>::min()).cwiseSqrt().cwiseInverse();
    const Matrix7d Ns = dinv.asDiagonal() * N * dinv.asDiagonal();
    Eigen::LLT<Matrix7d> llt(Ns);
    if (llt.info() != Eigen::Success) return 0.0;
    *x = dinv.asDiagonal() * llt.solve(dinv.asDiagonal() * g7);
    Ninv = dinv.asDiagonal() * llt.solve(Matrix7d::Identity()) * dinv.asDiagonal();
    // Reciprocal condition number of the equilibrated matrix (eigenvalues:
    // exact for a symmetric matrix, and no estimator warning at 7x7).
    const Vector7d ev = Eigen::SelfAdjointEigenSolver<Matrix7d>(Ns, Eigen::EigenvaluesOnly).eigenvalues();
    return ev(6) > 0.0 ? std::max(0.0, ev(0)) / ev(6) : 0.0;
  };
  double last_step = std::numeric_limits<double>::infinity();
  for (int it = 0; it < options.max_iterations; ++it) {
    if (!linearise()) {
      est.status = MotionStatus::kProjectionFailed;
      return out;
    }
    Vector7d step;
    est.rcond = solve(&step);
    if (!(est.rcond >= options.linear.min_rcond) || !step.allFinite()) {
      est.status = MotionStatus::kIllConditioned;
      return out;
    }
    M = motion_exp(step.head<6>()) * M;
    o += step(6);
    est.iterations = it + 1;
    last_step = step.cwiseAbs().maxCoeff();
    if (last_step < options.step_tolerance) break;
  }
  if (!linearise()) {
    est.status = MotionStatus::kProjectionFailed;
    return out;
  }
  Vector7d unused;
  est.rcond = solve(&unused);
  est.residual_rms_px = std::sqrt(ss / double(n));
  double sigma2 = options.sigma_px * options.sigma_px;
  if (!(options.sigma_px > 0.0) && 2 * n > 7) sigma2 = ssw / double(2 * n - 7);
  out.opening_sigma_m = std::numeric_limits<double>::quiet_NaN();
  if (sigma2 > 0.0) {
    est.covariance = sigma2 * Ninv.topLeftCorner<6, 6>();
    out.opening_sigma_m = std::sqrt(sigma2 * Ninv(6, 6));
  }
  est.cam_new_from_cam = M;
  est.xi = motion_log(M);
  out.opening_m = o;
  if (!(last_step < std::max(options.step_tolerance, 1e-9))) est.status = MotionStatus::kNotConverged;
  return out;
}

}  // namespace selfview::online

// On-line update of cam_from_gripper by a differential camera motion,
// paper section 4, eqs 11-17, and what goes beyond it: an exact SE(3) update,
// Gauss-Newton iteration on the reprojection error, the motion covariance and
// the Cramer-Rao bound on the TCP.
//
// The camera moves from C to C'. With the points C_p_i = cam_from_gripper *
// G_p_i precalculated (eq 15), C'_p_i = Delta* C_p_i (eq 16) for the motion
// vector xi = [delta_x delta_y delta_z d_x d_y d_z] (eq 12). All functions
// here take the observations as distorted pixels and undistort them with the
// camera model (eq 4) where the paper's equations want ideal coordinates.
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <Eigen/Eigenvalues>

#include "selfview/camera.h"
#include "selfview/lie.h"

namespace selfview {

using Matrix26d = Eigen::Matrix<double, 2, 6>;

enum class MotionStatus {
  kOk,
  kTooFewPoints,     ///< fewer than 3 correspondences: 6 unknowns need 2n >= 6 equations
  kCollinear,        ///< the points are (nearly) collinear: rotation about their line unobservable
  kIllConditioned,   ///< the equilibrated normal matrix is numerically singular
  kProjectionFailed, ///< a point left the front of the camera during iteration
  kNotConverged,     ///< Gauss-Newton hit its iteration limit without meeting the tolerance
};

inline const char* to_string(MotionStatus s) {
  switch (s) {
    case MotionStatus::kOk: return "ok";
    case MotionStatus::kTooFewPoints: return "too few points";
    case MotionStatus::kCollinear: return "collinear points";
    case MotionStatus::kIllConditioned: return "ill-conditioned";
    case MotionStatus::kProjectionFailed: return "projection failed";
    case MotionStatus::kNotConverged: return "not converged";
  }
  return "unknown";
}

/// Eq 14: angular change delta (radians) and positional change d (metres).
inline double angular_change(const Vector6d& xi) { return xi.head<3>().norm(); }
inline double positional_change(const Vector6d& xi) { return xi.tail<3>().norm(); }

/// Eq 17, the two rows of one point: for the precalculated camera point
/// p = (x, y, z) (eq 15) and the undistorted image coordinates (X, Y) of the
/// moved point relative to the principal point (pixels), returns A (2x6) and
/// writes b so that A xi = b. With fx == fy == f this is the paper's matrix
/// entry by entry; fx, fy enter the X and Y rows respectively.
inline Matrix26d eq17_rows(double fx, double fy, const Eigen::Vector2d& XY, const Eigen::Vector3d& p,
                           Eigen::Vector2d* b) {
  const double X = XY.x(), Y = XY.y(), x = p.x(), y = p.y(), z = p.z();
  Matrix26d A;
  A << -X * y, fx * z + X * x, -fx * y, fx, 0.0, -X,  //
      -fy * z - Y * y, Y * x, fy * x, 0.0, fy, -Y;
  if (b) *b << -fx * x + X * z, -fy * y + Y * z;
  return A;
}

struct DifferentialOptions {
  /// Divide each point's rows by its depth z, so that the residual is in
  /// (approximately) pixels and near and far points count alike. The paper
  /// solves the unweighted system (false).
  bool depth_weighted = false;
  /// Smallest accepted reciprocal condition number of the column-equilibrated
  /// normal matrix A^T A (i.e. cond(A) <= 1/sqrt(min_rcond)).
  double min_rcond = 1e-12;
  /// Points whose second principal spread is below this fraction of the
  /// first are treated as collinear.
  double min_collinearity = 1e-6;
};

struct MotionEstimate {
  MotionStatus status = MotionStatus::kOk;
  /// [delta_x delta_y delta_z d_x d_y d_z]: the motion C -> C' (eq 12), or for
  /// the iterated solver motion_log of the exact motion.
  Vector6d xi = Vector6d::Zero();
  /// cam_new_from_cam as an exact rigid motion (motion_exp(xi)).
  Eigen::Isometry3d cam_new_from_cam = Eigen::Isometry3d::Identity();
  double rcond = 0.0;           ///< of the equilibrated normal matrix
  double residual_rms_px = 0.0; ///< linear: eq-17 residual / f; iterated: reprojection rms
  int iterations = 0;           ///< Gauss-Newton iterations (0 for the linear solve)
  /// Covariance of xi (rad, m) when a noise level was given or estimable;
  /// left-perturbation coordinates about cam_new_from_cam.
  Matrix6d covariance = Matrix6d::Constant(std::numeric_limits<double>::quiet_NaN());
  bool ok() const { return status == MotionStatus::kOk; }
  double delta() const { return angular_change(xi); }  ///< eq 14, radians
  double d() const { return positional_change(xi); }   ///< eq 14, metres
};

namespace detail {
inline void check_sizes(size_t points, size_t pixels, const char* who) {
  if (points != pixels)
    throw std::invalid_argument(std::string(who) + ": " + std::to_string(points) +
                                " points but " + std::to_string(pixels) + " pixels");
}

/// True when the points are (nearly) collinear or coincident: the largest
/// distance of a point from the line through the centroid and the point
/// farthest from it, relative to that farthest distance, is below min_ratio.
/// O(n), no trigonometry.
inline bool collinear(const std::vector<Eigen::Vector3d>& pts, double min_ratio) {
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (const auto& p : pts) c += p;
  c /= double(pts.size());
  Eigen::Vector3d far = Eigen::Vector3d::Zero();
  for (const auto& p : pts)
    if ((p - c).squaredNorm() > far.squaredNorm()) far = p - c;
  const double len2 = far.squaredNorm();
  if (!(len2 > 0.0)) return true;
  double off2 = 0.0;
  for (const auto& p : pts) off2 = std::max(off2, far.cross(p - c).squaredNorm() / len2);
  return off2 < min_ratio * min_ratio * len2;
}

/// Solves the symmetric positive definite system N x = g after Jacobi
/// equilibration; returns the reciprocal
/// condition estimate of the equilibrated matrix, 0 if it is not positive
/// definite.
inline double solve_equilibrated(const Matrix6d& N, const Vector6d& g, Vector6d* x,
                                 Matrix6d* inverse = nullptr) {
  const Vector6d dinv = N.diagonal().cwiseMax(std::numeric_limits<double>::min()).cwiseSqrt().cwiseInverse();
  const Matrix6d Ns = dinv.asDiagonal() * N * dinv.asDiagonal();
  Eigen::LLT<Matrix6d, Eigen::Lower> llt(Ns);
  if (llt.info() != Eigen::Success) return 0.0;
  const double rc = llt.rcond();
  *x = dinv.asDiagonal() * llt.solve(dinv.asDiagonal() * g);
  if (inverse) *inverse = dinv.asDiagonal() * llt.solve(Matrix6d::Identity()) * dinv.asDiagonal();
  return rc;
}
}  // namespace detail

/// Eq 17 by least squares for n >= 3 points (the paper's linear differential
/// motion). `points_in_cam` are the precalculated C_p_i (eq 15),
/// `observed_px` the distorted pixels of the same points in the new image.
/// Returns a status (never a silent garbage motion) for fewer than 3 points,
/// collinear points or an ill-conditioned system. Throws on size mismatch.
inline MotionEstimate solve_differential_motion(const CameraModel& cam,
                                                const std::vector<Eigen::Vector3d>& points_in_cam,
                                                const std::vector<Eigen::Vector2d>& observed_px,
                                                const DifferentialOptions& options = {}) {
  detail::check_sizes(points_in_cam.size(), observed_px.size(), "differential motion");
  MotionEstimate est;
  const size_t n = points_in_cam.size();
  if (n < 3) {
    est.status = MotionStatus::kTooFewPoints;
    return est;
  }
  if (detail::collinear(points_in_cam, options.min_collinearity)) {
    est.status = MotionStatus::kCollinear;
    return est;
  }
  // Normal equations of eq 17.
  Matrix6d N = Matrix6d::Zero();
  Vector6d g = Vector6d::Zero();
  Eigen::Vector2d b;
  for (size_t i = 0; i < n; ++i) {
    const Eigen::Vector2d XY = undistorted_image_coords(cam, observed_px[i]);
    const Matrix26d A = eq17_rows(cam.fx, cam.fy, XY, points_in_cam[i], &b);
    const double w = options.depth_weighted ? 1.0 / (points_in_cam[i].z() * points_in_cam[i].z()) : 1.0;
    N.noalias() += w * (A.transpose() * A);  // fixed-size, unrolled: faster than rankUpdate here
    g.noalias() += w * (A.transpose() * b);
  }
  est.rcond = detail::solve_equilibrated(N, g, &est.xi);
  if (!(est.rcond >= options.min_rcond) || !est.xi.allFinite()) {
    est.status = MotionStatus::kIllConditioned;
    est.xi.setZero();
    return est;
  }
  // Residual of eq 17, scaled back to (undistorted) pixels by 1/z.
  double ss = 0.0;
  for (size_t i = 0; i < n; ++i) {
    const Eigen::Vector2d XY = undistorted_image_coords(cam, observed_px[i]);
    const Matrix26d A = eq17_rows(cam.fx, cam.fy, XY, points_in_cam[i], &b);
    ss += (A * est.xi - b).squaredNorm() / (points_in_cam[i].z() * points_in_cam[i].z());
  }
  est.residual_rms_px = std::sqrt(ss / double(n));
  est.cam_new_from_cam = motion_exp(est.xi);
  return est;
}

/// Eq 13, the paper's first-order update: C'H_G = Delta* C H_G. The rotation
/// block of the result is not orthonormal (error O(delta)); see
/// orthonormality_error.
inline Eigen::Matrix4d update_first_order(const Vector6d& xi, const Eigen::Matrix4d& cam_from_gripper) {
  return delta_star(xi) * cam_from_gripper;
}

/// The rigid motion whose rotation is Exp(delta) and which moves `anchor`
/// exactly as Delta* does: p -> Exp(delta) (p - a) + a + delta x a + d.
/// Its first-order expansion is Delta* (eq 12) for any anchor; anchoring at
/// the observed points keeps the eq-17 fit where the data determined it,
/// whereas Exp(delta) about the camera origin (anchor 0, motion_exp) adds a
/// second-order error of |delta|^2 |p| / 2 at points |p| away.
inline Eigen::Isometry3d anchored_motion(const Vector6d& xi, const Eigen::Vector3d& anchor) {
  Eigen::Isometry3d m = Eigen::Isometry3d::Identity();
  m.linear() = so3_exp(xi.head<3>());
  m.translation() = anchor + xi.head<3>().cross(anchor) + xi.tail<3>() - m.linear() * anchor;
  return m;
}

/// The exact counterpart of eq 13: C'H_G = M C H_G with M the rigid motion
/// of anchored_motion, anchored at the TCP (the gripper origin, which the
/// inner fingertip rectangle surrounds). The rotation stays orthonormal to
/// machine precision and the TCP moves exactly as under eq 13.
inline Eigen::Isometry3d update_exact(const Vector6d& xi, const Eigen::Isometry3d& cam_from_gripper) {
  return anchored_motion(xi, cam_from_gripper.translation()) * cam_from_gripper;
}

struct IterationOptions {
  int max_iterations = 20;
  /// Stop when the step's largest component (rad or m) is below this.
  double step_tolerance = 1e-11;
  /// Pixel noise standard deviation for the covariance. <= 0: estimate it
  /// from the residual when 2n > 6, else leave the covariance NaN.
  double sigma_px = 0.0;
  /// Each point's 2x2 weight, in the points' order: sigma_px² times the inverse of its own pixel
  /// covariance, so that I is a point of noise sigma_px in both axes. Empty: every point weighs I.
  /// Invariant: empty, or one symmetric positive definite matrix per point.
  std::vector<Eigen::Matrix2d> point_weights;
  DifferentialOptions linear;  ///< for the conditioning checks and the start
};

/// Stacked reprojection Jacobian (2n x 6) of the distorted pixels of
/// cam_new_from_cam * p_i with respect to a left perturbation
/// p -> Exp(delta) p + d of the motion. nullopt if a point is not imageable.
inline std::optional<Eigen::MatrixXd> motion_jacobian(const CameraModel& cam,
                                                      const Eigen::Isometry3d& cam_new_from_cam,
                                                      const std::vector<Eigen::Vector3d>& points_in_cam,
                                                      Eigen::VectorXd* projected = nullptr) {
  const size_t n = points_in_cam.size();
  Eigen::MatrixXd J(2 * n, 6);
  if (projected) projected->resize(2 * n);
  Matrix23d dp;
  for (size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d q = cam_new_from_cam * points_in_cam[i];
    const auto px = project(cam, q, &dp);
    if (!px) return std::nullopt;
    J.block<2, 3>(2 * i, 0) = -dp * hat(q);
    J.block<2, 3>(2 * i, 3) = dp;
    if (projected) projected->segment<2>(2 * i) = *px;
  }
  return J;
}

namespace detail {
/// Throws std::invalid_argument unless `weights` is empty or has one finite
/// symmetric positive definite matrix per point.
inline void check_point_weights(const std::vector<Eigen::Matrix2d>& weights, size_t n, const char* what) {
  if (weights.empty()) return;
  if (weights.size() != n)
    throw std::invalid_argument(std::string(what) + ": " + std::to_string(weights.size()) + " point weights for " +
                                std::to_string(n) + " points");
  for (size_t i = 0; i < n; ++i) {
    const Eigen::Matrix2d& W = weights[i];
    if (!W.allFinite() || std::abs(W(0, 1) - W(1, 0)) > 1e-9 * W.cwiseAbs().maxCoeff() || !(W(0, 0) > 0.0) ||
        !(W.determinant() > 0.0))
      throw std::invalid_argument(std::string(what) + ": point weight " + std::to_string(i) +
                                  " is not a finite symmetric positive definite matrix");
  }
}

/// Adds the reprojection residuals of points moved by `at` (left
/// perturbation), weighted by w and each by its weights[i] (none when empty),
/// to the normal equations N, g; their unweighted squared sum to ss and, when
/// given, their weighted one (rᵀ weights[i] r) to ssw. False when a point does
/// not project.
inline bool accumulate_points(const CameraModel& cam, const Eigen::Isometry3d& at,
                              const std::vector<Eigen::Vector3d>& points_in_cam,
                              const std::vector<Eigen::Vector2d>& observed_px, double w,
                              const std::vector<Eigen::Matrix2d>& weights, Matrix6d* N, Vector6d* g, double* ss,
                              double* ssw = nullptr) {
  Matrix23d dp;
  Matrix26d Ji;
  for (size_t i = 0; i < points_in_cam.size(); ++i) {
    const Eigen::Vector3d q = at * points_in_cam[i];
    const auto px = project(cam, q, &dp);
    if (!px) return false;
    Ji.leftCols<3>() = -dp * hat(q);
    Ji.rightCols<3>() = dp;
    const Eigen::Vector2d r = observed_px[i] - *px;
    if (weights.empty()) {
      N->noalias() += w * (Ji.transpose() * Ji);
      g->noalias() += w * (Ji.transpose() * r);
      if (ssw) *ssw += r.squaredNorm();
    } else {
      const Matrix26d WJ = weights[i] * Ji;
      N->noalias() += w * (Ji.transpose() * WJ);
      g->noalias() += w * (WJ.transpose() * r);
      if (ssw) *ssw += r.dot(weights[i] * r);
    }
    *ss += r.squaredNorm();
  }
  return true;
}

/// The Gauss-Newton iteration on SE(3) that the motion refiners share: from
/// *M, left-multiplied steps Exp(N^-1 g) of the normal equations that
/// `linearise(M)` fills into N and g (held by the caller), until the largest
/// step component is below io.step_tolerance or after io.max_iterations;
/// then linearised once more at the solution, with N^-1 in *Ninv and the
/// largest last step in *last_step. False, with est->status set, when a
/// projection fails or N is ill-conditioned.
template <typename Linearise>
bool gauss_newton_se3(Linearise&& linearise, const Matrix6d& N, const Vector6d& g, const IterationOptions& io,
                      Eigen::Isometry3d* M, Matrix6d* Ninv, double* last_step, MotionEstimate* est) {
  *last_step = std::numeric_limits<double>::infinity();
  for (int it = 0; it < io.max_iterations; ++it) {
    if (!linearise(*M)) {
      est->status = MotionStatus::kProjectionFailed;
      return false;
    }
    Vector6d step;
    est->rcond = solve_equilibrated(N, g, &step, Ninv);
    if (!(est->rcond >= io.linear.min_rcond) || !step.allFinite()) {
      est->status = MotionStatus::kIllConditioned;
      return false;
    }
    *M = motion_exp(step) * *M;
    est->iterations = it + 1;
    *last_step = step.cwiseAbs().maxCoeff();
    if (*last_step < io.step_tolerance) break;
  }
  // Final residual and information at the solution.
  if (!linearise(*M)) {
    est->status = MotionStatus::kProjectionFailed;
    return false;
  }
  Vector6d unused;
  est->rcond = solve_equilibrated(N, Vector6d::Zero(), &unused, Ninv);
  return true;
}
}  // namespace detail

/// Gauss-Newton on SE(3) ("an iterative procedure which could improve
/// accuracy", section 4): minimises the reprojection error in distorted
/// pixels over the exact motion cam_new_from_cam, starting from `initial`
/// (default: the exact motion of the eq-17 solution), each point's error
/// weighted by options.point_weights. This is the maximum likelihood estimate
/// for Gaussian pixel noise of those covariances (or of equal ones, without
/// weights) and attains the Cramer-Rao bound. Returns the same statuses as the
/// linear solve, plus kProjectionFailed / kNotConverged.
inline MotionEstimate refine_motion(const CameraModel& cam,
                                    const std::vector<Eigen::Vector3d>& points_in_cam,
                                    const std::vector<Eigen::Vector2d>& observed_px,
                                    const IterationOptions& options = {},
                                    const std::optional<Eigen::Isometry3d>& initial = std::nullopt) {
  detail::check_sizes(points_in_cam.size(), observed_px.size(), "refine motion");
  detail::check_point_weights(options.point_weights, points_in_cam.size(), "refine motion");
  MotionEstimate est;
  Eigen::Isometry3d M;
  if (initial) {
    M = *initial;
    if (points_in_cam.size() < 3) est.status = MotionStatus::kTooFewPoints;
    else if (detail::collinear(points_in_cam, options.linear.min_collinearity))
      est.status = MotionStatus::kCollinear;
    if (!est.ok()) return est;
  } else {
    const MotionEstimate lin = solve_differential_motion(cam, points_in_cam, observed_px, options.linear);
    if (!lin.ok()) return lin;
    M = lin.cam_new_from_cam;
  }
  const size_t n = points_in_cam.size();
  // Normal equations J^T J, J^T r and |r|^2 at M, accumulated point by point
  // (no heap allocation on the per-frame path).
  Matrix6d N;
  Vector6d g;
  double ss = 0.0, ssw = 0.0;
  const auto linearise = [&](const Eigen::Isometry3d& at) {
    N.setZero();
    g.setZero();
    ss = ssw = 0.0;
    return detail::accumulate_points(cam, at, points_in_cam, observed_px, 1.0, options.point_weights, &N, &g, &ss,
                                     &ssw);
  };

  Matrix6d Ninv = Matrix6d::Zero();
  double last_step = 0.0;
  if (!detail::gauss_newton_se3(linearise, N, g, options, &M, &Ninv, &last_step, &est)) return est;
  est.residual_rms_px = std::sqrt(ss / double(n));
  double sigma2 = options.sigma_px * options.sigma_px;
  if (!(options.sigma_px > 0.0) && 2 * n > 6) sigma2 = ssw / double(2 * n - 6);
  if (sigma2 > 0.0) est.covariance = sigma2 * Ninv;
  est.cam_new_from_cam = M;
  est.xi = motion_log(M);
  // Rounding noise can keep the last step just above a tight tolerance; a
  // step below 1e-9 (rad or m, i.e. nanometres at the gripper) is settled.
  if (!(last_step < std::max(options.step_tolerance, 1e-9))) est.status = MotionStatus::kNotConverged;
  return est;
}

// --- Lines: non-coplanar evidence beyond the paper -------------------------
//
// The fingertip corners are coplanar and span little of the view, so the
// camera's turn about them (a rotation about camera x / y with a compensating
// translation) is weakly observed by points alone. A box edge leaving the
// contact plane towards the camera (detect::SideLine) is a 3D line whose
// image line pins that turn: a point 40 mm up it moves ~0.1 px for 0.01 deg.
// refine_motion_with_lines extends the Gauss-Newton of refine_motion (whose
// start is eq 17's solution) by the signed distances of two 3D points on each
// such line from its measured image line.

/// A measured image line in ideal (undistorted) pixels: its offset error
/// along the normal n = (-dir.y, dir.x) at s along it from `point` is e0 + s e1
/// with independent e0, e1 of variances offset_var_px2, slope_var;
/// [s_min_px, s_max_px] is where it was seen.
struct ImageLine {
  Eigen::Vector2d point = Eigen::Vector2d::Zero();
  Eigen::Vector2d dir = Eigen::Vector2d::UnitY();
  double offset_var_px2 = 0.0;
  double slope_var = 0.0;
  double s_min_px = 0.0, s_max_px = 0.0;
};

/// A 3D line (a point and a unit direction in the same frame as the
/// points_in_cam of the motion solve, i.e. the base camera) and its image.
struct LineCorrespondence {
  Eigen::Vector3d point_in_cam = Eigen::Vector3d::Zero();
  Eigen::Vector3d dir_in_cam = Eigen::Vector3d::UnitZ();
  ImageLine image;
};

/// Ideal pixel of a camera point (pinhole, no distortion) and d/dp (2x3);
/// nullopt behind the camera.
inline std::optional<Eigen::Vector2d> project_ideal(const CameraModel& cam, const Eigen::Vector3d& p,
                                                    Matrix23d* d_point = nullptr) {
  if (!(p.z() > 0.0)) return std::nullopt;
  const double iz = 1.0 / p.z();
  if (d_point) *d_point << cam.fx * iz, 0.0, -cam.fx * p.x() * iz * iz, 0.0, cam.fy * iz, -cam.fy * p.y() * iz * iz;
  return Eigen::Vector2d(cam.cx + cam.fx * p.x() * iz, cam.cy + cam.fy * p.y() * iz);
}

/// The two 3D points of a line used in the solve: where the rays through the
/// image line's ends (point + s_min dir, point + s_max dir) pass closest to the
/// 3D line moved by `cam_new_from_cam` (the start of the solve), as points of
/// the unmoved line. False when a ray is parallel to the line or a point is
/// behind the camera.
inline bool line_anchor_points(const CameraModel& cam, const Eigen::Isometry3d& cam_new_from_cam,
                               const LineCorrespondence& l, Eigen::Vector3d anchors[2]) {
  const Eigen::Vector3d a = cam_new_from_cam * l.point_in_cam, d = cam_new_from_cam.linear() * l.dir_in_cam;
  const double s[2] = {l.image.s_min_px, l.image.s_max_px};
  for (int k = 0; k < 2; ++k) {
    const Eigen::Vector2d q = l.image.point + s[k] * l.image.dir;
    const Eigen::Vector3d r((q.x() - cam.cx) / cam.fx, (q.y() - cam.cy) / cam.fy, 1.0);
    // Closest points of a + t d and u r: [d.d  -d.r; d.r  -r.r] [t; u] = [-d.a; -r.a].
    Eigen::Matrix2d A;
    A << d.dot(d), -d.dot(r), d.dot(r), -r.dot(r);
    if (!(std::abs(A.determinant()) > 1e-12 * d.squaredNorm() * r.squaredNorm())) return false;
    const Eigen::Vector2d tu = A.inverse() * Eigen::Vector2d(-d.dot(a), -r.dot(a));
    anchors[k] = l.point_in_cam + tu(0) * l.dir_in_cam;
    if (!((cam_new_from_cam * anchors[k]).z() > 0.0)) return false;
  }
  return true;
}

/// The line's two residuals (ideal px): the signed distances of the
/// projections of cam_new_from_cam * anchors[k] from the image line, and their
/// Jacobian (2x6) with respect to a left perturbation p -> Exp(delta) p + d of
/// the motion (the order of xi, as motion_jacobian). False behind the camera.
inline bool line_residuals(const CameraModel& cam, const Eigen::Isometry3d& cam_new_from_cam, const ImageLine& l,
                           const Eigen::Vector3d anchors[2], Eigen::Vector2d* r, Matrix26d* J = nullptr) {
  const Eigen::Vector2d n(-l.dir.y(), l.dir.x());
  Matrix23d dp;
  for (int k = 0; k < 2; ++k) {
    const Eigen::Vector3d q = cam_new_from_cam * anchors[k];
    const auto px = project_ideal(cam, q, &dp);
    if (!px) return false;
    (*r)(k) = n.dot(*px - l.point);
    if (J) {
      const Eigen::RowVector3d ndp = n.transpose() * dp;
      J->block<1, 3>(k, 0) = -ndp * hat(q);
      J->block<1, 3>(k, 3) = ndp;
    }
  }
  return true;
}

/// Covariance (px^2) of the two residuals of a line: offsets at s_min, s_max,
/// plus floor_px^2 on each (the fit's scatter omits biases).
inline Eigen::Matrix2d line_residual_covariance(const ImageLine& l, double floor_px) {
  const double s0 = l.s_min_px, s1 = l.s_max_px, f2 = floor_px * floor_px;
  Eigen::Matrix2d C;
  C << l.offset_var_px2 + s0 * s0 * l.slope_var + f2, l.offset_var_px2 + s0 * s1 * l.slope_var,
      l.offset_var_px2 + s0 * s1 * l.slope_var, l.offset_var_px2 + s1 * s1 * l.slope_var + f2;
  return C;
}

struct LineMotionOptions {
  /// Gauss-Newton settings; sigma_px (> 0) weighs the points, which are
  /// distorted pixels with i.i.d. noise of that std.
  IterationOptions iteration;
  /// Added in quadrature to each line residual's std (px).
  double line_floor_px = 0.01;
};

/// refine_motion (Gauss-Newton on SE(3), eq 17's start unless `initial`)
/// over the points' reprojection errors and the lines' residuals, each
/// weighted by its inverse covariance. With no lines it is refine_motion with
/// a known sigma. residual_rms_px is the points' reprojection rms (as
/// refine_motion's); the covariance is the inverse of the weighted normal
/// matrix. Throws std::invalid_argument for sigma_px <= 0 or a size mismatch.
inline MotionEstimate refine_motion_with_lines(const CameraModel& cam,
                                               const std::vector<Eigen::Vector3d>& points_in_cam,
                                               const std::vector<Eigen::Vector2d>& observed_px,
                                               const std::vector<LineCorrespondence>& lines,
                                               const LineMotionOptions& options = {},
                                               const std::optional<Eigen::Isometry3d>& initial = std::nullopt) {
  detail::check_sizes(points_in_cam.size(), observed_px.size(), "refine motion with lines");
  const IterationOptions& io = options.iteration;
  detail::check_point_weights(io.point_weights, points_in_cam.size(), "refine motion with lines");
  if (!(io.sigma_px > 0.0)) throw std::invalid_argument("refine motion with lines: sigma_px must be > 0");
  MotionEstimate est;
  Eigen::Isometry3d M;
  if (initial) {
    M = *initial;
    if (points_in_cam.size() < 3) est.status = MotionStatus::kTooFewPoints;
    else if (detail::collinear(points_in_cam, io.linear.min_collinearity)) est.status = MotionStatus::kCollinear;
    if (!est.ok()) return est;
  } else {
    const MotionEstimate lin = solve_differential_motion(cam, points_in_cam, observed_px, io.linear);
    if (!lin.ok()) return lin;
    M = lin.cam_new_from_cam;
  }
  // Each line: its anchors at the start and the whitening of its residuals.
  struct Prepared {
    ImageLine image;
    Eigen::Vector3d anchors[2];
    Eigen::Matrix2d W;  // C^-1/2 (lower Cholesky factor of C, inverted)
  };
  std::vector<Prepared> prep;
  prep.reserve(lines.size());
  for (const LineCorrespondence& l : lines) {
    Prepared p;
    p.image = l.image;
    if (!line_anchor_points(cam, M, l, p.anchors)) continue;  // a degenerate line adds nothing
    Eigen::LLT<Eigen::Matrix2d> llt(line_residual_covariance(l.image, options.line_floor_px));
    if (llt.info() != Eigen::Success) continue;
    p.W = llt.matrixL().solve(Eigen::Matrix2d::Identity());
    prep.push_back(p);
  }
  const double w_pt = 1.0 / (io.sigma_px * io.sigma_px);
  const size_t n = points_in_cam.size();
  Matrix6d N;
  Vector6d g;
  double ss = 0.0;
  const auto linearise = [&](const Eigen::Isometry3d& at) {
    N.setZero();
    g.setZero();
    ss = 0.0;
    if (!detail::accumulate_points(cam, at, points_in_cam, observed_px, w_pt, io.point_weights, &N, &g, &ss))
      return false;
    Matrix26d Ji;
    for (size_t k = 0; k < prep.size(); ++k) {
      Eigen::Vector2d r;
      if (!line_residuals(cam, at, prep[k].image, prep[k].anchors, &r, &Ji)) return false;
      const Matrix26d Jw = prep[k].W * Ji;
      const Eigen::Vector2d rw = prep[k].W * (-r);  // observed (0) minus predicted distance
      N.noalias() += Jw.transpose() * Jw;
      g.noalias() += Jw.transpose() * rw;
    }
    return true;
  };

  Matrix6d Ninv = Matrix6d::Zero();
  double last_step = 0.0;
  if (!detail::gauss_newton_se3(linearise, N, g, io, &M, &Ninv, &last_step, &est)) return est;
  est.residual_rms_px = std::sqrt(ss / double(n));
  est.covariance = Ninv;
  est.cam_new_from_cam = M;
  est.xi = motion_log(M);
  if (!(last_step < std::max(io.step_tolerance, 1e-9))) est.status = MotionStatus::kNotConverged;
  return est;
}

/// Covariance of a point q' = Exp(delta) q + d moved by a motion whose
/// left-perturbation covariance is cov_xi: G cov G^T with G = [-hat(q') | I].
inline Eigen::Matrix3d point_covariance(const Matrix6d& cov_xi, const Eigen::Vector3d& q_new) {
  Eigen::Matrix<double, 3, 6> G;
  G.leftCols<3>() = -hat(q_new);
  G.rightCols<3>().setIdentity();
  return G * cov_xi * G.transpose();
}

namespace detail {
/// The stacked reprojection Jacobian (2n x 6) of the gripper points at
/// cam_from_gripper, for the TCP bounds below. nullopt for fewer than 3
/// points, collinear ones, or one that is not imageable.
inline std::optional<Eigen::MatrixXd> tcp_bound_jacobian(const CameraModel& cam,
                                                         const Eigen::Isometry3d& cam_from_gripper,
                                                         const std::vector<Eigen::Vector3d>& gripper_points) {
  if (gripper_points.size() < 3) return std::nullopt;
  std::vector<Eigen::Vector3d> pc;
  pc.reserve(gripper_points.size());
  for (const auto& g : gripper_points) pc.push_back(cam_from_gripper * g);
  if (collinear(pc, 1e-9)) return std::nullopt;
  return motion_jacobian(cam, Eigen::Isometry3d::Identity(), pc);
}
}  // namespace detail

/// Cramer-Rao lower bound on the covariance of the TCP position (the gripper
/// origin) in the camera frame, for i.i.d. Gaussian pixel noise sigma_px on
/// the distorted image of the gripper points, at the true cam_from_gripper.
/// nullopt when the Fisher information is singular (< 3 points, collinear)
/// or a point is not imageable.
inline std::optional<Eigen::Matrix3d> crlb_tcp_covariance(const CameraModel& cam,
                                                          const Eigen::Isometry3d& cam_from_gripper,
                                                          const std::vector<Eigen::Vector3d>& gripper_points,
                                                          double sigma_px) {
  const auto J = detail::tcp_bound_jacobian(cam, cam_from_gripper, gripper_points);
  if (!J) return std::nullopt;
  Matrix6d Ninv;
  Vector6d unused;
  const double rc = detail::solve_equilibrated(J->transpose() * (*J), Vector6d::Zero(), &unused, &Ninv);
  if (!(rc > 1e-14)) return std::nullopt;
  return point_covariance(sigma_px * sigma_px * Ninv, cam_from_gripper.translation());
}

/// The same for independent Gaussian noise of a 2x2 covariance per point
/// (pixel^2, distorted image): the Fisher information sum_i J_i^T C_i^-1 J_i.
/// With C_i = sigma^2 I for every point it is the isotropic bound above.
/// nullopt also when the sizes differ or a covariance is not positive definite.
inline std::optional<Eigen::Matrix3d> crlb_tcp_covariance(const CameraModel& cam,
                                                          const Eigen::Isometry3d& cam_from_gripper,
                                                          const std::vector<Eigen::Vector3d>& gripper_points,
                                                          const std::vector<Eigen::Matrix2d>& covariances_px2) {
  if (covariances_px2.size() != gripper_points.size()) return std::nullopt;
  const auto J = detail::tcp_bound_jacobian(cam, cam_from_gripper, gripper_points);
  if (!J) return std::nullopt;
  Matrix6d F = Matrix6d::Zero();
  for (size_t i = 0; i < gripper_points.size(); ++i) {
    const Eigen::Matrix2d& C = covariances_px2[i];
    if (!(C(0, 0) > 0.0 && C.determinant() > 0.0) || !C.allFinite()) return std::nullopt;
    const Eigen::Matrix<double, 2, 6> Ji = J->middleRows<2>(Eigen::Index(2 * i));
    F += Ji.transpose() * C.inverse() * Ji;
  }
  Matrix6d Finv;
  Vector6d unused;
  if (!(detail::solve_equilibrated(F, Vector6d::Zero(), &unused, &Finv) > 1e-14)) return std::nullopt;
  return point_covariance(Finv, cam_from_gripper.translation());
}

}  // namespace selfview

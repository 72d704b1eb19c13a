// The camera model of the paper's section 3 (eqs 3 and 4), generalised to
// fx != fy and a free principal point.
//
// Pixels: (0,0) is the centre of the top-left pixel; u right, v down.
// Camera frame: ROS optical frame (x right, y down, z forward).
//
// Distortion follows the paper's direction, undistorted = distorted * (1 + k r^2)
// (eq 4), written in normalised coordinates exactly as ViSP's `kdu`:
//   x_d = (u - cx) / fx,  y_d = (v - cy) / fy,  r_d^2 = x_d^2 + y_d^2,
//   x_u = x_d (1 + kdu r_d^2),  y_u = y_d (1 + kdu r_d^2).
// With fx == fy == f this is the paper's eq 4 with kappa_px2 = kdu / f^2.
// The undistortion is closed form; the inverse (ideal -> distorted) solves a
// cubic and is guarded: for kdu < 0 the map folds over at a finite radius and
// points beyond it have no distorted image (std::nullopt).
#pragma once

#include <cmath>
#include <optional>
#include <stdexcept>
#include <string>

#include <Eigen/Core>
#include <Eigen/LU>

namespace selfview {

/// Intrinsic parameter vector order used by the parameter Jacobian.
enum CameraParam { kFx = 0, kFy = 1, kCx = 2, kCy = 3, kKdu = 4, kNumCameraParams = 5 };

using Matrix25d = Eigen::Matrix<double, 2, 5>;
using Matrix23d = Eigen::Matrix<double, 2, 3>;

struct CameraModel {
  int width = 0;   ///< image width in pixels
  int height = 0;  ///< image height in pixels
  double fx = 0.0, fy = 0.0;  ///< focal lengths in pixels
  double cx = 0.0, cy = 0.0;  ///< principal point in pixels
  double kdu = 0.0;           ///< radial coefficient in normalised coordinates (ViSP kdu)

  /// The paper's model: one focal length, principal point at the image centre
  /// ((w-1)/2, (h-1)/2 with pixel centres at integers), kappa in pixel^-2.
  static CameraModel paper(int width, int height, double f_px, double kappa_px2) {
    CameraModel c;
    c.width = width;
    c.height = height;
    c.fx = c.fy = f_px;
    c.cx = 0.5 * (width - 1);
    c.cy = 0.5 * (height - 1);
    c.kdu = kappa_px2 * f_px * f_px;
    c.validate();
    return c;
  }

  /// kappa in pixel^-2 as the paper gives it (exact when fx == fy).
  double kappa_px2() const { return kdu / (fx * fx); }

  /// Throws std::invalid_argument naming the offending value.
  void validate() const {
    auto bad = [](const std::string& what) { throw std::invalid_argument("camera: " + what); };
    if (width <= 0 || height <= 0) bad("image size must be positive");
    if (!(std::isfinite(fx) && fx > 0.0)) bad("fx must be positive and finite, got " + std::to_string(fx));
    if (!(std::isfinite(fy) && fy > 0.0)) bad("fy must be positive and finite, got " + std::to_string(fy));
    if (!std::isfinite(cx) || !std::isfinite(cy)) bad("principal point must be finite");
    if (!std::isfinite(kdu)) bad("kdu must be finite");
  }

  bool in_image(const Eigen::Vector2d& px, double margin = 0.0) const {
    return px.x() >= -0.5 + margin && px.y() >= -0.5 + margin && px.x() <= width - 0.5 - margin &&
           px.y() <= height - 0.5 - margin;
  }
};

/// Distorted pixel -> distorted normalised coordinates.
inline Eigen::Vector2d pixel_to_normalised(const CameraModel& cam, const Eigen::Vector2d& px) {
  return {(px.x() - cam.cx) / cam.fx, (px.y() - cam.cy) / cam.fy};
}

/// Normalised coordinates -> pixel.
inline Eigen::Vector2d normalised_to_pixel(const CameraModel& cam, const Eigen::Vector2d& xn) {
  return {cam.fx * xn.x() + cam.cx, cam.fy * xn.y() + cam.cy};
}

/// Eq 4 in normalised coordinates: x_u = x_d (1 + kdu r_d^2). Closed form.
inline Eigen::Vector2d undistort_normalised(double kdu, const Eigen::Vector2d& xd) {
  return xd * (1.0 + kdu * xd.squaredNorm());
}

/// Radius r_d solving r_u = r_d (1 + k r_d^2) on the branch through the origin,
/// or nullopt when there is none (k < 0 and r_u beyond the fold radius).
/// Closed form (trigonometric / hyperbolic Cardano), then one Newton step to
/// polish the last bits lost to cancellation.
inline std::optional<double> distorted_radius(double k, double ru) {
  if (!(ru >= 0.0) || !std::isfinite(ru)) return std::nullopt;
  if (ru == 0.0 || k == 0.0) return ru;
  double rd;
  if (k > 0.0) {
    // One real root: r = 2/sqrt(3k) sinh( asinh( (3 ru / 2) sqrt(3k) ) / 3 ).
    const double s = std::sqrt(3.0 * k);
    rd = 2.0 / s * std::sinh(std::asinh(1.5 * ru * s) / 3.0);
  } else {
    const double s = std::sqrt(-3.0 * k);
    const double c = 1.5 * ru * s;  // the fold is at c == 1
    if (c > 1.0) return std::nullopt;
    // Root of the branch through the origin: r = 2/s cos( acos(-c)/3 - 2 pi/3 ).
    rd = 2.0 / s * std::cos(std::acos(-c) / 3.0 - 2.0 * M_PI / 3.0);
  }
  for (int i = 0; i < 2; ++i) {
    const double f = rd * (1.0 + k * rd * rd) - ru;
    const double df = 1.0 + 3.0 * k * rd * rd;
    if (df <= 0.0) return std::nullopt;
    rd -= f / df;
  }
  return rd;
}

/// Inverse of eq 4 in normalised coordinates (ideal -> distorted), guarded.
inline std::optional<Eigen::Vector2d> distort_normalised(double kdu, const Eigen::Vector2d& xu) {
  const double ru = xu.norm();
  const auto rd = distorted_radius(kdu, ru);
  if (!rd) return std::nullopt;
  if (ru == 0.0) return xu;
  return Eigen::Vector2d(xu * (*rd / ru));
}

/// Undistorted pixel coordinates relative to the principal point: the paper's
/// [X Y] of eqs 3, 8 and 17 (X = fx * x_u, Y = fy * y_u).
inline Eigen::Vector2d undistorted_image_coords(const CameraModel& cam, const Eigen::Vector2d& px) {
  const Eigen::Vector2d xu = undistort_normalised(cam.kdu, pixel_to_normalised(cam, px));
  return {cam.fx * xu.x(), cam.fy * xu.y()};
}

/// Back-projection: the ray through a distorted pixel, as the direction
/// (x_u, y_u, 1) in the camera frame (not normalised).
inline Eigen::Vector3d back_project_ray(const CameraModel& cam, const Eigen::Vector2d& px) {
  const Eigen::Vector2d xu = undistort_normalised(cam.kdu, pixel_to_normalised(cam, px));
  return {xu.x(), xu.y(), 1.0};
}

/// Projection (eqs 3 and inverse 4) of a point in the camera frame to a
/// distorted pixel, with optional Jacobians d px / d p (2x3) and
/// d px / d (fx, fy, cx, cy, kdu) (2x5). nullopt when the point is not in
/// front of the camera or lies beyond the distortion's fold.
inline std::optional<Eigen::Vector2d> project(const CameraModel& cam, const Eigen::Vector3d& p,
                                              Matrix23d* d_point = nullptr,
                                              Matrix25d* d_params = nullptr) {
  if (!(p.z() > 0.0)) return std::nullopt;
  const double iz = 1.0 / p.z();
  const Eigen::Vector2d xu(p.x() * iz, p.y() * iz);
  const auto xd = distort_normalised(cam.kdu, xu);
  if (!xd) return std::nullopt;
  const Eigen::Vector2d px = normalised_to_pixel(cam, *xd);
  if (d_point || d_params) {
    // x_u = g(x_d) = x_d (1 + k r^2);  dg/dx_d = (1 + k r^2) I + 2 k x_d x_d^T.
    const double r2 = xd->squaredNorm();
    const Eigen::Matrix2d dg = (1.0 + cam.kdu * r2) * Eigen::Matrix2d::Identity() +
                               2.0 * cam.kdu * (*xd) * xd->transpose();
    const Eigen::Matrix2d dxd_dxu = dg.inverse();
    const Eigen::Matrix2d F = Eigen::Vector2d(cam.fx, cam.fy).asDiagonal();
    if (d_point) {
      Matrix23d dxu_dp;
      dxu_dp << iz, 0.0, -p.x() * iz * iz,  //
          0.0, iz, -p.y() * iz * iz;
      *d_point = F * dxd_dxu * dxu_dp;
    }
    if (d_params) {
      d_params->setZero();
      (*d_params)(0, kFx) = xd->x();
      (*d_params)(1, kFy) = xd->y();
      (*d_params)(0, kCx) = 1.0;
      (*d_params)(1, kCy) = 1.0;
      // dg/dk = x_d r^2 at fixed x_u:  dx_d/dk = -dg^-1 x_d r^2.
      d_params->col(kKdu) = -F * dxd_dxu * ((*xd) * r2);
    }
  }
  return px;
}

}  // namespace selfview

// Off-line hand-eye calibration by the Plane Coincidence Constraint (PCC),
// paper section 3, eqs 5-10.
//
// Frames. The plate frame W has its x-y plane on the plate and its z axis
// pointing away from the camera (into the plate): the frame OpenCV and ViSP
// give a target whose x runs right and y down in the image. The gripper frame
// G has its x-y plane in the fingertips' contact plane and z along the
// approach direction, so with the fingertips pressed on the plate G-z == W-z
// and plate_from_gripper is the planar motion of eq 7.
#pragma once

#include <cmath>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <Eigen/LU>
#include <Eigen/Eigenvalues>
#include <Eigen/QR>
#include <Eigen/StdVector>

#include "selfview/camera.h"

namespace selfview {

/// Eq 8: back-project a distorted pixel onto the plane z = plane_z of a frame
/// whose pose in the camera is cam_from_plane. Returns the point in the plane
/// frame (its z equals plane_z) and, through depth, its camera depth C_z.
/// nullopt when the ray is (nearly) parallel to the plane or meets it behind
/// the camera.
inline std::optional<Eigen::Vector3d> back_project_to_plane(const CameraModel& cam,
                                                            const Eigen::Isometry3d& cam_from_plane,
                                                            const Eigen::Vector2d& px,
                                                            double plane_z = 0.0,
                                                            double* depth = nullptr) {
  const Eigen::Vector3d ray = back_project_ray(cam, px);  // (X/f, Y/f, 1)
  const Eigen::Matrix3d& R = cam_from_plane.linear();
  const Eigen::Vector3d& t = cam_from_plane.translation();
  // [r1 r2 -X/f; r4 r5 -Y/f; r7 r8 -1] [Wx Wy Cz]^T = -r3 Wz - t   (eq 8)
  Eigen::Matrix3d A;
  A.col(0) = R.col(0);
  A.col(1) = R.col(1);
  A.col(2) = -ray;
  const Eigen::Vector3d b = -R.col(2) * plane_z - t;
  // The determinant is -(n . ray) with n the plane normal: ray parallel to plane.
  const double det = A.determinant();
  if (!(std::abs(det) > 1e-9 * ray.norm())) return std::nullopt;
  const Eigen::Vector3d sol = A.partialPivLu().solve(b);
  if (!(sol.z() > 0.0)) return std::nullopt;
  if (depth) *depth = sol.z();
  return Eigen::Vector3d(sol.x(), sol.y(), plane_z);
}

/// The plate frame turned so that its z axis points away from the camera
/// (a 180 degree turn about its x axis when it faces the camera). A mirrored
/// lattice indexing gives such a frame; the PCC needs the other one.
inline Eigen::Isometry3d plate_facing_away(const Eigen::Isometry3d& cam_from_plate) {
  const Eigen::Vector3d cam_in_plate = cam_from_plate.inverse().translation();
  if (cam_in_plate.z() < 0.0) return cam_from_plate;
  Eigen::Isometry3d flip = Eigen::Isometry3d::Identity();
  flip.linear() = Eigen::Vector3d(1.0, -1.0, -1.0).asDiagonal();
  return cam_from_plate * flip;
}

enum class PccMethod {
  kPaperLinear,  ///< eq 10 by least squares, then (q1,q2) scaled to unit norm (the paper)
  kProcrustes,   ///< exact constrained least squares over SO(2) x R^2 (2D Procrustes)
};

enum class PccStatus {
  kOk,
  kRayMissesPlane,        ///< a pixel's ray is parallel to the plate or meets it behind the camera
  kDegenerateGripperPoints,  ///< gripper points coincide (no rotation observable)
};

inline const char* to_string(PccStatus s) {
  switch (s) {
    case PccStatus::kOk: return "ok";
    case PccStatus::kRayMissesPlane: return "ray misses plate plane";
    case PccStatus::kDegenerateGripperPoints: return "degenerate gripper points";
  }
  return "unknown";
}

struct PccOptions {
  PccMethod method = PccMethod::kProcrustes;
  /// Gripper points closer together than this (metres, rms about their
  /// centroid) make the rotation unobservable.
  double min_spread_m = 1e-6;
};

struct PccResult {
  PccStatus status = PccStatus::kOk;
  /// Eq 7: rotation about z by atan2(q2, q1) and translation (sx, sy, 0).
  Eigen::Isometry3d plate_from_gripper = Eigen::Isometry3d::Identity();
  /// Eq 6: cam_from_plate * plate_from_gripper.
  Eigen::Isometry3d cam_from_gripper = Eigen::Isometry3d::Identity();
  double q1 = 1.0, q2 = 0.0, sx = 0.0, sy = 0.0;
  /// |(q1,q2)| of the unconstrained eq-10 solution before the paper's scaling (1 for Procrustes).
  double q_norm_before_scaling = 1.0;
  /// Back-projected gripper points in the plate frame (eq 8).
  std::vector<Eigen::Vector3d> points_in_plate;
  /// rms of |plate_from_gripper * G_p_i - W_p_i| in the plate plane, metres.
  double residual_rms_m = 0.0;
  bool ok() const { return status == PccStatus::kOk; }
};

/// Eq 7 from its parameters.
inline Eigen::Isometry3d planar_motion(double q1, double q2, double sx, double sy) {
  Eigen::Isometry3d m = Eigen::Isometry3d::Identity();
  m.linear() << q1, -q2, 0.0, q2, q1, 0.0, 0.0, 0.0, 1.0;
  m.translation() << sx, sy, 0.0;
  return m;
}

/// Eqs 9-10 on points already in the plate plane: plate_from_gripper from
/// n >= 2 gripper points (gripper frame) and their plate coordinates.
/// Throws std::invalid_argument on size mismatch or n < 2.
inline PccResult solve_planar_alignment(const std::vector<Eigen::Vector3d>& gripper_points,
                                        const std::vector<Eigen::Vector3d>& plate_points,
                                        const PccOptions& options = {}) {
  const size_t n = gripper_points.size();
  if (plate_points.size() != n)
    throw std::invalid_argument("PCC: " + std::to_string(n) + " gripper points but " +
                                std::to_string(plate_points.size()) + " plate points");
  if (n < 2) throw std::invalid_argument("PCC: needs at least 2 points, got " + std::to_string(n));
  PccResult res;
  res.points_in_plate = plate_points;

  Eigen::Vector2d gc = Eigen::Vector2d::Zero(), wc = Eigen::Vector2d::Zero();
  for (size_t i = 0; i < n; ++i) {
    gc += gripper_points[i].head<2>();
    wc += plate_points[i].head<2>();
  }
  gc /= double(n);
  wc /= double(n);
  double spread2 = 0.0;
  for (const auto& g : gripper_points) spread2 += (g.head<2>() - gc).squaredNorm();
  if (std::sqrt(spread2 / double(n)) < options.min_spread_m) {
    res.status = PccStatus::kDegenerateGripperPoints;
    return res;
  }

  if (options.method == PccMethod::kPaperLinear) {
    // Eq 10 stacked: [Gx -Gy 1 0; Gy Gx 0 1] [q1 q2 sx sy]^T = [Wx; Wy].
    Eigen::MatrixXd A(2 * n, 4);
    Eigen::VectorXd b(2 * n);
    for (size_t i = 0; i < n; ++i) {
      const auto& g = gripper_points[i];
      A.row(2 * i) << g.x(), -g.y(), 1.0, 0.0;
      A.row(2 * i + 1) << g.y(), g.x(), 0.0, 1.0;
      b(2 * i) = plate_points[i].x();
      b(2 * i + 1) = plate_points[i].y();
    }
    const Eigen::Vector4d x = A.colPivHouseholderQr().solve(b);
    const double qn = std::hypot(x(0), x(1));
    res.q_norm_before_scaling = qn;
    res.q1 = x(0) / qn;  // the paper's (q1^2 + q2^2)^(-1/2) scaling; s kept as solved
    res.q2 = x(1) / qn;
    res.sx = x(2);
    res.sy = x(3);
  } else {
    // min sum |R(phi) g_i + s - w_i|^2: phi from the centred cross terms.
    double sdot = 0.0, scross = 0.0;
    for (size_t i = 0; i < n; ++i) {
      const Eigen::Vector2d g = gripper_points[i].head<2>() - gc;
      const Eigen::Vector2d w = plate_points[i].head<2>() - wc;
      sdot += g.dot(w);
      scross += g.x() * w.y() - g.y() * w.x();
    }
    const double phi = std::atan2(scross, sdot);
    res.q1 = std::cos(phi);
    res.q2 = std::sin(phi);
    const Eigen::Vector2d s = wc - Eigen::Vector2d(res.q1 * gc.x() - res.q2 * gc.y(),
                                                   res.q2 * gc.x() + res.q1 * gc.y());
    res.sx = s.x();
    res.sy = s.y();
  }
  res.plate_from_gripper = planar_motion(res.q1, res.q2, res.sx, res.sy);
  double ss = 0.0;
  for (size_t i = 0; i < n; ++i)
    ss += ((res.plate_from_gripper * gripper_points[i]).head<2>() - plate_points[i].head<2>())
              .squaredNorm();
  res.residual_rms_m = std::sqrt(ss / double(n));
  return res;
}

/// The whole PCC solve (eqs 6, 8, 9, 10): from the plate pose fixed by camera
/// calibration, n >= 2 gripper points (gripper frame; their z is known from
/// the gripper model) and their distorted pixels in the same image, find
/// plate_from_gripper and cam_from_gripper = cam_from_plate * plate_from_gripper.
/// Precondition (throws std::invalid_argument): the plate's z axis points away
/// from the camera (see plate_facing_away), sizes match, n >= 2.
inline PccResult solve_pcc(const CameraModel& cam, const Eigen::Isometry3d& cam_from_plate,
                           const std::vector<Eigen::Vector3d>& gripper_points,
                           const std::vector<Eigen::Vector2d>& pixels,
                           const PccOptions& options = {}) {
  if (pixels.size() != gripper_points.size())
    throw std::invalid_argument("PCC: " + std::to_string(gripper_points.size()) +
                                " gripper points but " + std::to_string(pixels.size()) + " pixels");
  if (cam_from_plate.inverse().translation().z() >= 0.0)
    throw std::invalid_argument(
        "PCC: the plate frame's z axis faces the camera; pass plate_facing_away(cam_from_plate)");
  std::vector<Eigen::Vector3d> plate_points;
  plate_points.reserve(pixels.size());
  for (size_t i = 0; i < pixels.size(); ++i) {
    // W_z_i = G_z_i: the rotation is about z and the translation has no z part (eq 7).
    const auto w = back_project_to_plane(cam, cam_from_plate, pixels[i], gripper_points[i].z());
    if (!w) {
      PccResult res;
      res.status = PccStatus::kRayMissesPlane;
      return res;
    }
    plate_points.push_back(*w);
  }
  PccResult res = solve_planar_alignment(gripper_points, plate_points, options);
  if (res.ok()) res.cam_from_gripper = cam_from_plate * res.plate_from_gripper;
  return res;
}

// --------------------------------------------------------------------------
// Gripper points from the fingertip rectangle (section 3, last paragraphs):
// the innermost four fingertip corners form a rectangle centred on the TCP
// with edges along gripper x and y. From their plate coordinates we recover
// the rectangle's centre, axes and half sides, hence the gripper frame and
// every corner's gripper coordinates.

struct RectangleFit {
  Eigen::Vector2d centre = Eigen::Vector2d::Zero();  ///< in the plate frame (metres)
  double angle = 0.0;        ///< angle of gripper x in the plate frame (radians)
  double half_x = 0.0;       ///< half side along gripper x (metres)
  double half_y = 0.0;       ///< half side along gripper y (metres)
  double residual_rms_m = 0.0;  ///< rms distance of the corners from the fitted rectangle
  /// plate_from_gripper of the frame the rectangle defines (a planar motion, eq 7).
  Eigen::Isometry3d plate_from_gripper() const {
    return planar_motion(std::cos(angle), std::sin(angle), centre.x(), centre.y());
  }
};

enum class RectangleStatus {
  kOk,
  kDegenerate,  ///< the corners do not span a rectangle (collapsed side)
  kMirrored,    ///< the corner labels describe a left-handed frame
};

/// Least-squares rectangle through four corners with known sign pattern:
/// corner i is nominally at (sx_i * half_x, sy_i * half_y) in the gripper
/// frame, sx_i, sy_i in {-1, +1}, each combination once. Minimises
/// sum |c + R(angle) (sx_i a, sy_i b) - w_i|^2 in closed form (a 2x2 eigen
/// problem). Throws std::invalid_argument if the signs are not the four
/// distinct combinations.
inline std::optional<RectangleFit> fit_fingertip_rectangle(
    const std::vector<Eigen::Vector2d>& plate_xy, const std::vector<Eigen::Vector2i>& signs,
    RectangleStatus* status = nullptr) {
  auto fail = [&](RectangleStatus s) {
    if (status) *status = s;
    return std::optional<RectangleFit>();
  };
  if (plate_xy.size() != 4 || signs.size() != 4)
    throw std::invalid_argument("rectangle fit: needs exactly 4 corners and 4 sign pairs");
  int seen = 0;
  for (const auto& s : signs) {
    if (std::abs(s.x()) != 1 || std::abs(s.y()) != 1)
      throw std::invalid_argument("rectangle fit: signs must be +-1");
    seen |= 1 << ((s.x() > 0) * 2 + (s.y() > 0));
  }
  if (seen != 0xF)
    throw std::invalid_argument("rectangle fit: the four corners must have distinct sign pairs");

  RectangleFit fit;
  for (const auto& w : plate_xy) fit.centre += w;
  fit.centre /= 4.0;
  Eigen::Vector2d A = Eigen::Vector2d::Zero(), B = Eigen::Vector2d::Zero();
  for (int i = 0; i < 4; ++i) {
    A += signs[i].x() * (plate_xy[i] - fit.centre);
    B += signs[i].y() * (plate_xy[i] - fit.centre);
  }
  // With u = R e1 and R e2 = rot90(u): a = u.A/4, b = rot90(u).B/4 = u.C/4 where
  // C = rot(-90) B. Maximise (u.A)^2 + (u.C)^2: top eigenvector of A A^T + C C^T.
  const Eigen::Vector2d C(B.y(), -B.x());
  const Eigen::Matrix2d M = A * A.transpose() + C * C.transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(M);
  Eigen::Vector2d u = es.eigenvectors().col(1);
  if (u.dot(A) < 0.0) u = -u;
  fit.half_x = u.dot(A) / 4.0;
  fit.half_y = u.dot(C) / 4.0;
  const double scale = std::sqrt(M.trace());
  if (!(fit.half_x > 1e-9 * (1.0 + scale)) || !(std::abs(fit.half_y) > 1e-9 * (1.0 + scale)))
    return fail(RectangleStatus::kDegenerate);
  if (fit.half_y < 0.0) return fail(RectangleStatus::kMirrored);
  fit.angle = std::atan2(u.y(), u.x());
  const Eigen::Isometry3d pg = fit.plate_from_gripper();
  double ss = 0.0;
  for (int i = 0; i < 4; ++i) {
    const Eigen::Vector3d g(signs[i].x() * fit.half_x, signs[i].y() * fit.half_y, 0.0);
    ss += ((pg * g).head<2>() - plate_xy[i]).squaredNorm();
  }
  fit.residual_rms_m = std::sqrt(ss / 4.0);
  if (status) *status = RectangleStatus::kOk;
  return fit;
}

/// Gripper coordinates of any plate-plane points in the frame a rectangle fit
/// defines: G_p = (plate_from_gripper)^-1 W_p (z = 0 on the contact plane).
inline std::vector<Eigen::Vector3d> gripper_points_from_rectangle(
    const RectangleFit& fit, const std::vector<Eigen::Vector3d>& plate_points) {
  const Eigen::Isometry3d gp = fit.plate_from_gripper().inverse();
  std::vector<Eigen::Vector3d> out;
  out.reserve(plate_points.size());
  for (const auto& w : plate_points) out.push_back(gp * w);
  return out;
}

}  // namespace selfview

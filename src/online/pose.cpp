#include "selfview/online/pose.h"

#include <cmath>
#include <limits>
#include <stdexcept>

#include <Eigen/Eigenvalues>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>
#include <visp3/core/vpHomogeneousMatrix.h>
#include <visp3/core/vpPoint.h>
#include <visp3/vision/vpPose.h>

#include "selfview/differential.h"

namespace selfview::online {

const char* to_string(RecalibrationMethod m) {
  switch (m) {
    case RecalibrationMethod::kVisp: return "visp";
    case RecalibrationMethod::kIppe: return "ippe";
    case RecalibrationMethod::kSqpnp: return "sqpnp";
    case RecalibrationMethod::kIterated: return "iterated";
  }
  return "unknown";
}

RecalibrationMethod parse_recalibration_method(const std::string& s) {
  if (s == "visp") return RecalibrationMethod::kVisp;
  if (s == "ippe") return RecalibrationMethod::kIppe;
  if (s == "sqpnp") return RecalibrationMethod::kSqpnp;
  if (s == "iterated") return RecalibrationMethod::kIterated;
  throw std::invalid_argument("pose method: expected visp, ippe, sqpnp or iterated, got '" + s + "'");
}

void reprojection_error(const CameraModel& cam, const Eigen::Isometry3d& T, const std::vector<Eigen::Vector3d>& pts,
                        const std::vector<Eigen::Vector2d>& px, double* rms_px, double* max_px) {
  double ss = 0.0, mx = 0.0;
  for (size_t i = 0; i < pts.size(); ++i) {
    const auto p = project(cam, T * pts[i]);
    if (!p) {
      *rms_px = *max_px = std::numeric_limits<double>::infinity();
      return;
    }
    const double e = (*p - px[i]).norm();
    ss += e * e;
    mx = std::max(mx, e);
  }
  *rms_px = pts.empty() ? 0.0 : std::sqrt(ss / double(pts.size()));
  *max_px = mx;
}

namespace {

/// Spread across the best-fit plane relative to the extent; 0 for coplanar,
/// and through `line_ratio` the second spread (0 for collinear).
double off_plane_ratio(const std::vector<Eigen::Vector3d>& pts, double* line_ratio) {
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (const auto& p : pts) c += p;
  c /= double(pts.size());
  Eigen::Matrix3d S = Eigen::Matrix3d::Zero();
  for (const auto& p : pts) S += (p - c) * (p - c).transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(S);
  const Eigen::Vector3d ev = es.eigenvalues().cwiseMax(0.0).cwiseSqrt();  // ascending
  if (!(ev(2) > 0.0)) {
    *line_ratio = 0.0;
    return 0.0;
  }
  *line_ratio = ev(1) / ev(2);
  return ev(0) / ev(2);
}

std::optional<Eigen::Isometry3d> visp_pose(const CameraModel& cam, const std::vector<Eigen::Vector3d>& pts,
                                           const std::vector<Eigen::Vector2d>& px, std::string* why) {
  try {
    vpPose pose;
    for (size_t i = 0; i < pts.size(); ++i) {
      vpPoint P(pts[i].x(), pts[i].y(), pts[i].z());
      const Eigen::Vector2d xu = undistort_normalised(cam.kdu, pixel_to_normalised(cam, px[i]));
      P.set_x(xu.x());
      P.set_y(xu.y());
      pose.addPoint(P);
    }
    // ViSP 3.5 has no DEMENTHON_LAGRANGE_VIRTUAL_VS: run both linear starts
    // through the virtual visual servoing and keep the lower residual.
    std::optional<Eigen::Isometry3d> best;
    double best_res = std::numeric_limits<double>::infinity();
    for (const auto method : {vpPose::DEMENTHON_VIRTUAL_VS, vpPose::LAGRANGE_VIRTUAL_VS}) {
      vpHomogeneousMatrix cMo;
      try {
        if (!pose.computePose(method, cMo)) continue;
      } catch (const vpException& e) {
        *why = std::string("ViSP: ") + e.what();
        continue;
      }
      const double res = pose.computeResidual(cMo);
      Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
      for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) T.linear()(r, c) = cMo[unsigned(r)][unsigned(c)];
        T.translation()(r) = cMo[unsigned(r)][3];
      }
      if (!T.matrix().allFinite()) continue;
      if (res < best_res) best_res = res, best = T;
    }
    if (!best && why->empty()) *why = "ViSP: no pose";
    return best;
  } catch (const vpException& e) {
    *why = std::string("ViSP: ") + e.what();
    return std::nullopt;
  }
}

std::optional<Eigen::Isometry3d> opencv_pose(const CameraModel& cam, const std::vector<Eigen::Vector3d>& pts,
                                             const std::vector<Eigen::Vector2d>& px, int flags, std::string* why) {
  // Undistorted (ideal) pixels with the pinhole matrix: the paper's lens
  // model is not OpenCV's, so undistort with ours and give OpenCV none.
  std::vector<cv::Point3d> obj;
  std::vector<cv::Point2d> img;
  for (size_t i = 0; i < pts.size(); ++i) {
    obj.emplace_back(pts[i].x(), pts[i].y(), pts[i].z());
    const Eigen::Vector2d xu = undistort_normalised(cam.kdu, pixel_to_normalised(cam, px[i]));
    const Eigen::Vector2d q = normalised_to_pixel(cam, xu);
    img.emplace_back(q.x(), q.y());
  }
  const cv::Matx33d K(cam.fx, 0, cam.cx, 0, cam.fy, cam.cy, 0, 0, 1);
  cv::Mat rvec, tvec;
  try {
    if (!cv::solvePnP(obj, img, K, cv::noArray(), rvec, tvec, false, flags)) {
      *why = "OpenCV solvePnP found no pose";
      return std::nullopt;
    }
  } catch (const cv::Exception& e) {
    *why = std::string("OpenCV: ") + e.what();
    return std::nullopt;
  }
  cv::Mat R;
  cv::Rodrigues(rvec, R);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) T.linear()(r, c) = R.at<double>(r, c);
    T.translation()(r) = tvec.at<double>(r);
  }
  if (!T.matrix().allFinite()) {
    *why = "OpenCV solvePnP returned a non-finite pose";
    return std::nullopt;
  }
  return T;
}

}  // namespace

PoseResult solve_pose(const CameraModel& cam, const std::vector<Eigen::Vector3d>& pts,
                      const std::vector<Eigen::Vector2d>& px, RecalibrationMethod method,
                      const PoseOptions& options) {
  if (pts.size() != px.size())
    throw std::invalid_argument("pose: " + std::to_string(pts.size()) + " model points but " +
                                std::to_string(px.size()) + " pixels");
  PoseResult res;
  if (pts.size() < 4) {
    res.reason = "exterior orientation needs at least 4 points, got " + std::to_string(pts.size());
    return res;
  }
  for (size_t i = 0; i < pts.size(); ++i)
    if (!pts[i].allFinite() || !px[i].allFinite()) {
      res.reason = "point " + std::to_string(i) + " is not finite";
      return res;
    }
  double line_ratio = 0.0;
  const double plane_ratio = off_plane_ratio(pts, &line_ratio);
  if (line_ratio < 1e-3) {
    res.reason = "the model points are (nearly) collinear";
    return res;
  }
  const bool coplanar = plane_ratio < options.coplanar_ratio;

  std::optional<Eigen::Isometry3d> T;
  std::string why;
  switch (method) {
    case RecalibrationMethod::kVisp: T = visp_pose(cam, pts, px, &why); break;
    case RecalibrationMethod::kIppe:
      if (!coplanar) {
        res.reason = "IPPE needs coplanar model points";
        return res;
      }
      T = opencv_pose(cam, pts, px, cv::SOLVEPNP_IPPE, &why);
      break;
    case RecalibrationMethod::kSqpnp: T = opencv_pose(cam, pts, px, cv::SOLVEPNP_SQPNP, &why); break;
    case RecalibrationMethod::kIterated: {
      T = opencv_pose(cam, pts, px, coplanar ? cv::SOLVEPNP_IPPE : cv::SOLVEPNP_SQPNP, &why);
      if (!T) break;
      std::vector<Eigen::Vector3d> in_cam;
      for (const auto& p : pts) in_cam.push_back(*T * p);
      IterationOptions io;
      io.sigma_px = options.sigma_px;
      const MotionEstimate e = refine_motion(cam, in_cam, px, io, Eigen::Isometry3d::Identity());
      if (e.status != MotionStatus::kOk && e.status != MotionStatus::kNotConverged) {
        res.reason = std::string("Gauss-Newton: ") + selfview::to_string(e.status);
        return res;
      }
      T = e.cam_new_from_cam * *T;
      break;
    }
  }
  if (!T) {
    res.reason = why.empty() ? "no pose" : why;
    return res;
  }
  for (const auto& p : pts)
    if (!((*T * p).z() > 0.0)) {
      res.reason = "the pose puts a point behind the camera";
      return res;
    }
  res.cam_from_model = *T;
  reprojection_error(cam, *T, pts, px, &res.rms_px, &res.max_px);
  if (!std::isfinite(res.rms_px)) {
    res.reason = "a point of the pose is not imageable";
    return res;
  }
  // Covariance of the pose from the reprojection Jacobian at the solution.
  std::vector<Eigen::Vector3d> in_cam;
  for (const auto& p : pts) in_cam.push_back(*T * p);
  const auto J = motion_jacobian(cam, Eigen::Isometry3d::Identity(), in_cam);
  double sigma2 = options.sigma_px * options.sigma_px;
  if (!(options.sigma_px > 0.0) && 2 * pts.size() > 6)
    sigma2 = res.rms_px * res.rms_px * double(pts.size()) / double(2 * pts.size() - 6);
  if (J && sigma2 > 0.0) {
    Matrix6d Ninv;
    Vector6d unused;
    if (detail::solve_equilibrated(J->transpose() * *J, Vector6d::Zero(), &unused, &Ninv) > 1e-14)
      res.covariance = sigma2 * Ninv;
  }
  res.ok = true;
  return res;
}

}  // namespace selfview::online

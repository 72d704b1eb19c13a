#include "selfview/calib/camera_calib.h"

#include <cmath>
#include <memory>
#include <stdexcept>

#include <ceres/ceres.h>
#include <opencv2/calib3d.hpp>

#include "costs.h"

namespace selfview::calib {

PlateView plate_view(const detect::PlateDetection& d, const detect::PlatePattern& pattern, std::string name) {
  PlateView v;
  v.name = std::move(name);
  for (const auto& p : d.points) {
    v.plate_points.emplace_back(p.index.x() * pattern.pitch_m, p.index.y() * pattern.pitch_m, 0.0);
    v.pixels.push_back(p.px);
  }
  return v;
}

Eigen::Matrix<double, 5, 1> camera_params(const CameraModel& c) {
  Eigen::Matrix<double, 5, 1> q;
  q << c.fx, c.fy, c.cx, c.cy, c.kdu;
  return q;
}

CameraModel camera_from_params(const Eigen::Matrix<double, 5, 1>& q, int width, int height) {
  CameraModel c;
  c.width = width;
  c.height = height;
  c.fx = q(0);
  c.fy = q(1);
  c.cx = q(2);
  c.cy = q(3);
  c.kdu = q(4);
  return c;
}

Eigen::Matrix3d so3_right_jacobian(const Eigen::Vector3d& w) {
  const double t = w.norm();
  const Eigen::Matrix3d W = hat(w);
  if (t < 1e-6) return Eigen::Matrix3d::Identity() - 0.5 * W + W * W / 6.0;
  return Eigen::Matrix3d::Identity() - (1.0 - std::cos(t)) / (t * t) * W + (t - std::sin(t)) / (t * t * t) * W * W;
}

std::optional<Eigen::Vector2d> reproject(const Eigen::Matrix<double, 5, 1>& q, int width, int height,
                                         const Vector6d& pose, const Eigen::Vector3d& p,
                                         Eigen::Matrix<double, 2, 5>* d_q, Eigen::Matrix<double, 2, 6>* d_pose,
                                         Matrix23d* d_p) {
  const CameraModel cam = camera_from_params(q, width, height);
  if (!(cam.fx > 0.0) || !(cam.fy > 0.0)) return std::nullopt;
  const Eigen::Matrix3d R = so3_exp(pose.head<3>());
  const Eigen::Vector3d pc = R * p + pose.tail<3>();
  Matrix23d dp;
  Matrix25d dq;
  const auto px = project(cam, pc, (d_q || d_pose || d_p) ? &dp : nullptr, d_q ? &dq : nullptr);
  if (!px) return std::nullopt;
  if (d_q) *d_q = dq;
  if (d_pose) {
    d_pose->leftCols<3>() = dp * (-R * hat(p) * so3_right_jacobian(pose.head<3>()));
    d_pose->rightCols<3>() = dp;
  }
  if (d_p) *d_p = dp * R;
  return px;
}

namespace {

Eigen::Isometry3d pose_to_iso(const Vector6d& x) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = so3_exp(x.head<3>());
  T.translation() = x.tail<3>();
  return T;
}

}  // namespace

std::optional<double> focal_from_homographies(const std::vector<PlateView>& views, double cx, double cy,
                                              double aspect) {
  // H ~ K [r1 r2 t]; with K0 = [1 0 cx; 0 aspect cy; 0 0 1], H' = K0^-1 H ~ diag(f, f, 1) [r1 r2 t].
  // Orthogonality: (h11 h12 + h21 h22) u + h31 h32 = 0; equal norms:
  // (h11^2 + h21^2 - h12^2 - h22^2) u + h31^2 - h32^2 = 0, with u = 1/f^2.
  double ata = 0.0, atb = 0.0;
  for (const PlateView& v : views) {
    std::vector<cv::Point2d> src, dst;
    for (size_t i = 0; i < v.pixels.size(); ++i) {
      src.emplace_back(v.plate_points[i].x(), v.plate_points[i].y());
      dst.emplace_back(v.pixels[i].x(), v.pixels[i].y());
    }
    const cv::Mat Hcv = cv::findHomography(src, dst, 0);
    if (Hcv.empty()) continue;
    Eigen::Matrix3d H;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) H(r, c) = Hcv.at<double>(r, c);
    Eigen::Matrix3d K0;
    K0 << 1, 0, cx, 0, aspect, cy, 0, 0, 1;
    Eigen::Matrix3d Hp = K0.inverse() * H;
    Hp /= Hp.col(0).head<2>().norm() + Hp.col(1).head<2>().norm();
    const Eigen::Vector3d h1 = Hp.col(0), h2 = Hp.col(1);
    const double a1 = h1.x() * h2.x() + h1.y() * h2.y(), b1 = -h1.z() * h2.z();
    const double a2 = h1.head<2>().squaredNorm() - h2.head<2>().squaredNorm(), b2 = h2.z() * h2.z() - h1.z() * h1.z();
    ata += a1 * a1 + a2 * a2;
    atb += a1 * b1 + a2 * b2;
  }
  if (!(ata > 0.0)) return std::nullopt;
  const double u = atb / ata;
  if (!(u > 0.0) || !std::isfinite(u)) return std::nullopt;
  return 1.0 / std::sqrt(u);
}

CameraCalibResult calibrate_camera(const std::vector<PlateView>& views, int width, int height,
                                   const CameraCalibOptions& options) {
  if (width <= 0 || height <= 0) throw std::invalid_argument("camera calibration: image size must be positive");
  if (views.empty()) throw std::invalid_argument("camera calibration: no views");
  for (const PlateView& v : views) {
    if (v.pixels.size() != v.plate_points.size())
      throw std::invalid_argument("camera calibration: view '" + v.name + "' has " +
                                  std::to_string(v.plate_points.size()) + " plate points but " +
                                  std::to_string(v.pixels.size()) + " pixels");
    if (v.pixels.size() < 4)
      throw std::invalid_argument("camera calibration: view '" + v.name + "' has " +
                                  std::to_string(v.pixels.size()) + " points, needs at least 4");
  }
  CameraCalibOptions opt = options;
  if (views.size() == 1) {  // the paper's single coplanar view: Tsai's model
    opt.fix_principal_point = true;
    opt.fix_aspect = true;
  }
  const CameraModel& s = opt.start;
  const bool have_start = s.fx > 0.0;
  const double cx0 = have_start ? s.cx : 0.5 * (width - 1), cy0 = have_start ? s.cy : 0.5 * (height - 1);
  const double aspect = have_start ? s.fy / s.fx : 1.0;
  double f0 = have_start ? s.fx : 0.0;
  if (!have_start) {
    const auto f = focal_from_homographies(views, cx0, cy0, aspect);
    // Fronto-parallel views carry no focal information in closed form: a
    // normal lens guess, which the refinement corrects when it can.
    f0 = f ? *f : 1.2 * std::max(width, height);
  }

  Eigen::Matrix<double, 5, 1> q;
  q << f0, aspect * f0, cx0, cy0, have_start ? s.kdu : 0.0;
  std::vector<Vector6d> poses(views.size());
  {
    const cv::Matx33d K(f0, 0, cx0, 0, aspect * f0, cy0, 0, 0, 1);
    for (size_t i = 0; i < views.size(); ++i) {
      std::vector<cv::Point3d> obj;
      std::vector<cv::Point2d> img;
      for (size_t k = 0; k < views[i].pixels.size(); ++k) {
        // Undistort with the start kdu (0 without a start).
        const Eigen::Vector2d u = undistorted_image_coords(camera_from_params(q, width, height), views[i].pixels[k]);
        obj.emplace_back(views[i].plate_points[k].x(), views[i].plate_points[k].y(), views[i].plate_points[k].z());
        img.emplace_back(u.x() + cx0, u.y() + cy0);
      }
      cv::Mat rvec, tvec;
      bool planar = true;
      for (const auto& p : views[i].plate_points) planar = planar && std::abs(p.z()) < 1e-12;
      const bool ok = cv::solvePnP(obj, img, K, cv::noArray(), rvec, tvec, false,
                                   planar && obj.size() >= 4 ? cv::SOLVEPNP_IPPE : cv::SOLVEPNP_ITERATIVE);
      if (!ok) throw std::runtime_error("camera calibration: no start pose for view '" + views[i].name + "'");
      poses[i] << rvec.at<double>(0), rvec.at<double>(1), rvec.at<double>(2), tvec.at<double>(0), tvec.at<double>(1),
          tvec.at<double>(2);
    }
  }

  ceres::Problem problem;
  const double tie = opt.fix_aspect ? aspect : 0.0;
  int nobs = 0;
  for (size_t i = 0; i < views.size(); ++i) {
    for (size_t k = 0; k < views[i].pixels.size(); ++k) {
      ceres::LossFunction* loss = opt.huber_px > 0.0 ? new ceres::HuberLoss(opt.huber_px) : nullptr;
      problem.AddResidualBlock(new ReprojectionCost(width, height, views[i].plate_points[k], views[i].pixels[k], tie),
                               loss, q.data(), poses[i].data());
      ++nobs;
    }
  }
  std::vector<int> constant;
  CameraCalibResult res;
  if (opt.fix_focal) {
    constant.push_back(kFx);
    res.fixed.push_back("f");
  }
  if (opt.fix_aspect || opt.fix_focal) {
    constant.push_back(kFy);
    if (opt.fix_aspect) res.fixed.push_back("aspect");
  }
  if (opt.fix_principal_point) {
    constant.push_back(kCx);
    constant.push_back(kCy);
    res.fixed.push_back("cx");
    res.fixed.push_back("cy");
  }
  if (opt.fix_kdu) {
    constant.push_back(kKdu);
    res.fixed.push_back("kdu");
  }
  if (constant.size() == 5) problem.SetParameterBlockConstant(q.data());
  else if (!constant.empty()) problem.SetManifold(q.data(), new ceres::SubsetManifold(5, constant));
  const int free_q = 5 - int(constant.size());

  const ceres::Solver::Options so = tight_solver_options(ceres::DENSE_SCHUR, opt.max_iterations);
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  if (!summary.IsSolutionUsable())
    throw std::runtime_error("camera calibration: the solver failed: " + summary.message);
  res.iterations = int(summary.iterations.size());

  if (opt.fix_aspect) q(1) = aspect * q(0);
  res.camera.width = width;
  res.camera.height = height;
  res.camera.fx = q(0);
  res.camera.fy = q(1);
  res.camera.cx = q(2);
  res.camera.cy = q(3);
  res.camera.kdu = q(4);
  res.camera.validate();

  double ss_all = 0.0;
  res.observations = nobs;
  for (size_t i = 0; i < views.size(); ++i) {
    res.cam_from_plate.push_back(pose_to_iso(poses[i]));
    double ss = 0.0;
    std::vector<Eigen::Vector2d> r;
    for (size_t k = 0; k < views[i].pixels.size(); ++k) {
      const auto px = reproject(q, width, height, poses[i], views[i].plate_points[k]);
      if (!px) throw std::runtime_error("camera calibration: a point of view '" + views[i].name + "' does not project");
      r.push_back(views[i].pixels[k] - *px);
      ss += r.back().squaredNorm();
    }
    ss_all += ss;
    res.per_view_rms_px.push_back(std::sqrt(ss / double(views[i].pixels.size())));
    res.residuals_px.push_back(std::move(r));
  }
  res.rms_px = std::sqrt(ss_all / double(nobs));
  res.free_parameters = free_q + 6 * int(views.size());
  const int dof = 2 * nobs - res.free_parameters;
  if (dof <= 0)
    throw std::runtime_error("camera calibration: " + std::to_string(nobs) + " points do not determine " +
                             std::to_string(res.free_parameters) + " parameters");
  const double s2 = ss_all / double(dof);
  res.sigma_px = std::sqrt(s2);

  // Covariance: ceres's (J^T J)^-1 in the ambient space (zero for fixed
  // parameters), scaled by the residual variance. Dense SVD: small problems,
  // and a clear failure when something is not observable.
  ceres::Covariance::Options co;
  co.algorithm_type = ceres::DENSE_SVD;
  co.null_space_rank = -1;
  co.min_reciprocal_condition_number = 1e-14;
  co.num_threads = 1;
  ceres::Covariance cov(co);
  std::vector<std::pair<const double*, const double*>> blocks;
  if (free_q > 0) blocks.emplace_back(q.data(), q.data());
  for (auto& p : poses) blocks.emplace_back(p.data(), p.data());
  if (free_q > 0) blocks.emplace_back(q.data(), poses[0].data());
  if (!cov.Compute(blocks, &problem))
    throw std::runtime_error("camera calibration: the covariance is singular (a parameter is not observable; "
                             "fix the principal point or the aspect ratio, or add views)");
  if (free_q > 0) {
    Eigen::Matrix<double, 5, 5, Eigen::RowMajor> C;
    cov.GetCovarianceBlock(q.data(), q.data(), C.data());
    if (opt.fix_aspect) {  // fy = aspect fx
      C.row(1) = aspect * C.row(0);
      C.col(1) = aspect * C.col(0);
    }
    res.intrinsics_covariance = s2 * C;
  }
  for (size_t i = 0; i < poses.size(); ++i) {
    Eigen::Matrix<double, 6, 6, Eigen::RowMajor> C;
    cov.GetCovarianceBlock(poses[i].data(), poses[i].data(), C.data());
    // Rotation-vector covariance -> left tangent in the camera frame:
    // Exp(w + d) = Exp(J_l(w) d) Exp(w), J_l = R J_r.
    const Eigen::Matrix3d Jl = so3_exp(poses[i].head<3>()) * so3_right_jacobian(poses[i].head<3>());
    Matrix6d A = Matrix6d::Identity();
    A.topLeftCorner<3, 3>() = Jl;
    // Left perturbation of the whole pose: t moves by delta x t as well.
    Matrix6d B = Matrix6d::Identity();
    B.bottomLeftCorner<3, 3>() = hat(poses[i].tail<3>());
    // t' = Exp(delta) t + d = t + dt, so d = dt - delta x t = dt + hat(t) delta.
    res.pose_covariance.push_back(s2 * (B * A) * Matrix6d(C) * (B * A).transpose());
    if (i == 0) {
      res.first_view_covariance.bottomRightCorner<6, 6>() = res.pose_covariance[0];
      res.first_view_covariance.topLeftCorner<5, 5>() = res.intrinsics_covariance;
      if (free_q > 0) {
        Eigen::Matrix<double, 5, 6, Eigen::RowMajor> X;
        cov.GetCovarianceBlock(q.data(), poses[0].data(), X.data());
        if (opt.fix_aspect) X.row(1) = aspect * X.row(0);
        const Eigen::Matrix<double, 5, 6> Xl = s2 * Eigen::Matrix<double, 5, 6>(X) * (B * A).transpose();
        res.first_view_covariance.topRightCorner<5, 6>() = Xl;
        res.first_view_covariance.bottomLeftCorner<6, 5>() = Xl.transpose();
      }
    }
  }
  if (views.size() == 1 && free_q > 0 && !opt.fix_focal && opt.focal_excess_variance > 0.0 &&
      res.first_view_covariance(0, 0) > 0.0) {
    Eigen::Matrix<double, 11, 11>& F = res.first_view_covariance;
    const Eigen::Matrix<double, 11, 1> c = F.col(0);
    F += opt.focal_excess_variance / c(0) * c * c.transpose();
    res.intrinsics_covariance = F.topLeftCorner<5, 5>();
    res.pose_covariance[0] = F.bottomRightCorner<6, 6>();
  }
  const auto& C = res.intrinsics_covariance;
  const char* names[5] = {"fx", "fy", "cx", "cy", "kdu"};
  for (int k = 0; k < 5; ++k)
    if (C(k, k) > 0.0) res.std[names[k]] = std::sqrt(C(k, k));
  if (C(kKdu, kKdu) > 0.0) {
    // kappa_px2 = kdu / fx^2.
    Eigen::Matrix<double, 1, 5> g = Eigen::Matrix<double, 1, 5>::Zero();
    g(kFx) = -2.0 * q(4) / (q(0) * q(0) * q(0));
    g(kKdu) = 1.0 / (q(0) * q(0));
    res.std["kappa_px2"] = std::sqrt(std::max(0.0, double(g * C * g.transpose())));
  }
  return res;
}

}  // namespace selfview::calib

#include "selfview/calib/hand_eye.h"

#include <cmath>
#include <functional>
#include <optional>

#include <Eigen/Cholesky>
#include <Eigen/LU>

#include <ceres/ceres.h>

#include "costs.h"
#include "selfview/calib/camera_calib.h"

namespace selfview::calib {

Eigen::Matrix3d tcp_covariance(const Eigen::Isometry3d& cam_from_gripper, const Matrix6d& covariance) {
  Eigen::Matrix<double, 3, 6> J;
  J.leftCols<3>() = -hat(cam_from_gripper.translation());
  J.rightCols<3>() = Eigen::Matrix3d::Identity();
  return J * covariance * J.transpose();
}

Eigen::Matrix2d corner_covariance(const detect::CornerQuality& q, const HandEyeOptions& o) {
  if (o.corner_sigma_px > 0.0) return o.corner_sigma_px * o.corner_sigma_px * Eigen::Matrix2d::Identity();
  return o.corner_cov_scale * o.corner_cov_scale * q.covariance_px2 +
         o.corner_bias_px * o.corner_bias_px * Eigen::Matrix2d::Identity();
}

HandEyeFile to_hand_eye_file(const HandEyeEstimate& e, const std::string& image, const std::string& method,
                             bool include_camera) {
  HandEyeFile f;
  f.cam_from_gripper = e.cam_from_gripper;
  f.covariance = e.covariance;
  f.tcp_covariance_m2 = e.tcp_covariance_m2;
  f.gripper_points = e.gripper_points;
  f.rms_px = e.rms_px;
  f.image = image;
  f.method = method;
  if (include_camera) f.camera = e.camera;
  f.cam_from_plate = e.cam_from_plate;
  f.source = "selfview calibrate-hand-eye";
  return f;
}

namespace {

using Vector5d = Eigen::Matrix<double, 5, 1>;

Eigen::Isometry3d iso(const Vector6d& x) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = so3_exp(x.head<3>());
  T.translation() = x.tail<3>();
  return T;
}

Vector6d vec(const Eigen::Isometry3d& T) {
  Vector6d x;
  x << so3_log(T.linear()), T.translation();
  return x;
}

/// Numeric Jacobian (central differences) of the left tangent of f at x.
Eigen::MatrixXd tangent_jacobian(const std::function<Eigen::Isometry3d(const Eigen::VectorXd&)>& f,
                                 const Eigen::VectorXd& x, const Eigen::VectorXd& step) {
  const Eigen::Isometry3d T0 = f(x);
  Eigen::MatrixXd J(6, x.size());
  for (int k = 0; k < x.size(); ++k) {
    Eigen::VectorXd xp = x, xm = x;
    xp(k) += step(k);
    xm(k) -= step(k);
    J.col(k) = (motion_log(f(xp) * T0.inverse()) - motion_log(f(xm) * T0.inverse())) / (2.0 * step(k));
  }
  return J;
}

/// A nominal pose when the gripper file gives none: gripper z along the
/// plate's z, gripper x along image x, origin where the optical axis meets
/// the plate. Only the edge directions matter to the corner search.
Eigen::Isometry3d nominal_from_plate(const Eigen::Isometry3d& cam_from_plate) {
  const Eigen::Vector3d n = cam_from_plate.linear().col(2);
  Eigen::Vector3d x = Eigen::Vector3d::UnitX() - n * n.x();
  x.normalize();
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear().col(0) = x;
  T.linear().col(1) = n.cross(x);
  T.linear().col(2) = n;
  const Eigen::Vector3d p0 = cam_from_plate.translation();
  const double depth = n.dot(p0) / n.z();  // the optical axis meets the plate at (0, 0, depth)
  T.translation() = Eigen::Vector3d(0, 0, depth);
  return T;
}

struct SequentialSolve {
  Eigen::Isometry3d plate_from_gripper = Eigen::Isometry3d::Identity();
  std::vector<Eigen::Vector3d> gripper_points;
};

/// Eqs 8-10: back-projection to the plate plane, then the rectangle (inferred
/// points) or the exact constrained eq 10 (known points).
std::optional<SequentialSolve> solve_sequential(const CameraModel& cam, const Eigen::Isometry3d& cam_from_plate,
                                                const std::vector<Eigen::Vector3d>& gripper,
                                                const std::vector<Eigen::Vector2d>& px, bool infer,
                                                const std::vector<int>& inner) {
  std::vector<Eigen::Vector3d> plate;
  for (size_t i = 0; i < px.size(); ++i) {
    const auto w = back_project_to_plane(cam, cam_from_plate, px[i], gripper[i].z());
    if (!w) return std::nullopt;
    plate.push_back(*w);
  }
  SequentialSolve s;
  if (infer) {
    std::vector<Eigen::Vector2d> xy;
    std::vector<Eigen::Vector2i> signs;
    for (int i : inner) {
      xy.push_back(plate[size_t(i)].head<2>());
      signs.emplace_back(gripper[size_t(i)].x() > 0 ? 1 : -1, gripper[size_t(i)].y() > 0 ? 1 : -1);
    }
    const auto fit = fit_fingertip_rectangle(xy, signs);
    if (!fit) return std::nullopt;
    s.plate_from_gripper = fit->plate_from_gripper();
    s.gripper_points = gripper_points_from_rectangle(*fit, plate);
  } else {
    PccOptions o;
    o.method = PccMethod::kProcrustes;
    const PccResult r = solve_planar_alignment(gripper, plate, o);
    if (!r.ok()) return std::nullopt;
    s.plate_from_gripper = r.plate_from_gripper;
    s.gripper_points = gripper;
  }
  return s;
}

double rms(const std::vector<Eigen::Vector2d>& r) {
  double ss = 0.0;
  for (const auto& v : r) ss += v.squaredNorm();
  return r.empty() ? 0.0 : std::sqrt(ss / double(r.size()));
}

}  // namespace

HandEyeOptions hand_eye_options(const Scenario& s) {
  HandEyeOptions o;
  if (s.pcc_corner_cov_scale) o.corner_cov_scale = *s.pcc_corner_cov_scale;
  if (s.disc_focal_excess_variance) o.focal_excess_variance = *s.disc_focal_excess_variance;
  o.corners.gamma = s.imaging.gamma;
  return o;
}

HandEyeResult calibrate_hand_eye(const cv::Mat& gray, const CameraModel& camera_in,
                                 const detect::PlatePattern& pattern, const GripperFile& gripper,
                                 const HandEyeOptions& options) {
  if (gray.empty() || gray.type() != CV_8UC1) throw std::invalid_argument("hand-eye: expected an 8-bit grey image");
  if (gray.cols != camera_in.width || gray.rows != camera_in.height)
    throw std::invalid_argument("hand-eye: the image is " + std::to_string(gray.cols) + "x" +
                                std::to_string(gray.rows) + " but the camera is " + std::to_string(camera_in.width) +
                                "x" + std::to_string(camera_in.height));
  if (!(options.corner_sigma_px >= 0.0) || !(options.corner_cov_scale >= 0.0) || !(options.corner_bias_px >= 0.0) ||
      !(options.corner_sigma_px > 0.0 || options.corner_cov_scale > 0.0 || options.corner_bias_px > 0.0))
    throw std::invalid_argument("hand-eye: the corner noise model must be non-negative and not zero");
  const int W = camera_in.width, H = camera_in.height;
  HandEyeResult res;

  // 1. The plate and its pose (and f, kappa in the single-image mode).
  // In the single-image mode the lens is not known yet: the detector's
  // coarser lattice tolerance first, the camera-based gate after the fit.
  res.plate = detect::detect_plate(gray, pattern, options.plate, options.single_image ? nullptr : &camera_in);
  if (!res.plate.ok()) throw HandEyeError("the calibration plate was not found: " + *res.plate.rejected);
  PlateView view = plate_view(res.plate, pattern, "pcc");
  CameraCalibOptions co;
  co.start = camera_in;
  co.fix_principal_point = true;
  co.fix_aspect = true;
  if (!options.single_image) {
    co.fix_focal = true;
    co.fix_kdu = true;
  }
  const double focal_excess =
      options.single_image && pattern.kind == detect::PlatePattern::Kind::kCircles ? options.focal_excess_variance : 0.0;
  co.focal_excess_variance = focal_excess;
  CameraCalibResult pc = calibrate_camera({view}, W, H, co);
  if (options.single_image) {  // with the refined camera, the perspective-bias correction is closer
    res.plate = detect::detect_plate(gray, pattern, options.plate, &pc.camera);
    if (!res.plate.ok()) throw HandEyeError("the calibration plate was not found: " + *res.plate.rejected);
    view = plate_view(res.plate, pattern, "pcc");
    co.start = pc.camera;
    pc = calibrate_camera({view}, W, H, co);
  }
  const CameraModel cam = pc.camera;
  const Eigen::Isometry3d cam_from_plate = pc.cam_from_plate[0];
  if (cam_from_plate.inverse().translation().z() >= 0.0)
    throw HandEyeError("the plate's lattice frame faces the camera (the detector should give z away from it)");
  res.disc_sigma_px = pc.sigma_px;

  // 2. The fingertip corners.
  const std::vector<GripperPoint> nominal = nominal_gripper_points(gripper);
  res.inferred_points = gripper.points.empty();
  const Scenario fe = front_end_scenario(cam, nominal, gripper.fingers);
  const Eigen::Isometry3d guess =
      gripper.nominal_cam_from_gripper ? *gripper.nominal_cam_from_gripper : nominal_from_plate(cam_from_plate);
  const auto models = detect::corner_models(fe, guess);
  auto usable = [&](const std::vector<detect::CornerObservation>& obs) {
    int inner = 0, all = 0;
    for (size_t i = 0; i < obs.size(); ++i) {
      all += obs[i].visible;
      inner += obs[i].visible && fe.gripper_points[i].inner;
    }
    return res.inferred_points ? inner == 4 : all >= options.min_corners;
  };
  // The fingertips stand on the plate: a fingertip edge that runs over a disc as dark as the finger
  // may reach its corner over it (detect::ContactPlate). Its size must be known.
  std::optional<detect::ContactPlate> contact;
  if (pattern.kind == detect::PlatePattern::Kind::kCircles && pattern.disc_diameter_m > 0.0)
    contact = detect::ContactPlate{cam_from_plate, pattern.cols, pattern.rows, pattern.pitch_m,
                                   0.5 * pattern.disc_diameter_m};
  const detect::ContactPlate* on_plate = contact ? &*contact : nullptr;
  res.corners = detect::extract_corners(gray, cam, models, guess, options.corners, on_plate);
  if (!usable(res.corners)) {
    auto acquired = detect::acquire_corners(gray, cam, models, guess, options.corners, on_plate);
    if (usable(acquired)) res.corners = std::move(acquired);
  }
  std::vector<int> used;  // indices into fe.gripper_points
  std::vector<int> inner_used;
  for (size_t i = 0; i < res.corners.size(); ++i) {
    if (!res.corners[i].visible) continue;
    if (fe.gripper_points[i].inner) inner_used.push_back(int(used.size()));
    used.push_back(int(i));
  }
  if (res.inferred_points && inner_used.size() != 4)
    throw HandEyeError("inferring the gripper points needs all four inner fingertip corners, found " +
                       std::to_string(inner_used.size()) + " (is the gripper in the image, pressed on the plate?)");
  if (int(used.size()) < options.min_corners)
    throw HandEyeError("found " + std::to_string(used.size()) + " fingertip corner(s), the PCC needs at least " +
                       std::to_string(options.min_corners) + " (is the gripper in the image, pressed on the plate?)");
  std::vector<Eigen::Vector3d> gpts;
  std::vector<Eigen::Vector2d> px;
  for (int i : used) {
    gpts.push_back(fe.gripper_points[size_t(i)].in_gripper);
    px.push_back(res.corners[size_t(i)].px);
    res.corner_names.push_back(fe.gripper_points[size_t(i)].name);
    const Eigen::Matrix2d C = corner_covariance(res.corners[size_t(i)].quality, options);
    if (!(C.determinant() > 0.0) || !C.allFinite())
      throw HandEyeError("corner " + fe.gripper_points[size_t(i)].name + " has no usable covariance");
    res.corner_covariances_px2.push_back(C);
  }

  // 3. Sequential: eqs 8-10 after the plate calibration, and its covariance
  // propagated from the plate fit (and f, kappa in the single-image mode)
  // and the corner noise.
  const auto seq = solve_sequential(cam, cam_from_plate, gpts, px, res.inferred_points, inner_used);
  if (!seq) throw HandEyeError("the PCC solve failed: a corner's ray misses the plate, or the corners are degenerate");
  {
    HandEyeEstimate& e = res.sequential;
    e.camera = cam;
    e.cam_from_plate = cam_from_plate;
    e.plate_from_gripper = seq->plate_from_gripper;
    e.cam_from_gripper = cam_from_plate * seq->plate_from_gripper;
    const int nq = options.single_image ? 5 : 0, n = int(px.size());
    Eigen::VectorXd x0(nq + 6 + 2 * n), step(nq + 6 + 2 * n);
    if (nq) x0.head(5) = camera_params(cam);
    x0.segment(nq, 6).setZero();
    for (int i = 0; i < n; ++i) x0.segment(nq + 6 + 2 * i, 2) = px[size_t(i)];
    const Vector5d qstep = (Vector5d() << 1e-3, 1e-3, 1e-3, 1e-3, 1e-6).finished();
    if (nq) step.head(5) = qstep;
    step.segment(nq, 6).setConstant(1e-7);
    step.tail(2 * n).setConstant(1e-4);
    auto f = [&](const Eigen::VectorXd& x) {
      Vector5d q = camera_params(cam);
      if (nq) {
        q = x.head(5);
        q(1) = q(0) * cam.fy / cam.fx;  // aspect held
      }
      const CameraModel c = camera_from_params(q, W, H);
      const Eigen::Isometry3d cp = motion_exp(x.segment(nq, 6)) * cam_from_plate;
      std::vector<Eigen::Vector2d> p;
      p.resize(size_t(n));
      for (int i = 0; i < n; ++i) p[size_t(i)] = x.segment(nq + 6 + 2 * i, 2);
      const auto s = solve_sequential(c, cp, gpts, p, res.inferred_points, inner_used);
      if (!s) throw HandEyeError("the PCC solve is unstable near its solution");
      return Eigen::Isometry3d(cp * s->plate_from_gripper);
    };
    const Eigen::MatrixXd J = tangent_jacobian(f, x0, step);
    Eigen::MatrixXd S = Eigen::MatrixXd::Zero(x0.size(), x0.size());
    if (nq) S.topLeftCorner(11, 11) = pc.first_view_covariance;
    else S.topLeftCorner(6, 6) = pc.pose_covariance[0];
    for (int i = 0; i < n; ++i)
      S.block(nq + 6 + 2 * i, nq + 6 + 2 * i, 2, 2) = res.corner_covariances_px2[size_t(i)];
    e.covariance = J * S * J.transpose();
    e.tcp_covariance_m2 = tcp_covariance(e.cam_from_gripper, e.covariance);
    for (size_t i = 0; i < used.size(); ++i) {
      GripperPoint g = fe.gripper_points[size_t(used[i])];
      g.in_gripper = seq->gripper_points[i];
      e.gripper_points.push_back(g);
    }
    std::vector<Eigen::Vector2d> rd, rc;
    for (size_t k = 0; k < view.pixels.size(); ++k)
      rd.push_back(view.pixels[k] - *project(cam, cam_from_plate * view.plate_points[k]));
    for (size_t i = 0; i < px.size(); ++i) {
      const auto p = project(cam, e.cam_from_gripper * seq->gripper_points[i]);
      rc.push_back(p ? Eigen::Vector2d(px[i] - *p) : Eigen::Vector2d(NAN, NAN));
    }
    e.disc_rms_px = rms(rd);
    e.corner_rms_px = rms(rc);
    std::vector<Eigen::Vector2d> all = rd;
    all.insert(all.end(), rc.begin(), rc.end());
    e.rms_px = rms(all);
    if (nq) {
      e.f_std_px = pc.std.count("fx") ? pc.std.at("fx") : 0.0;
      e.kappa_std_px2 = pc.std.count("kappa_px2") ? pc.std.at("kappa_px2") : 0.0;
    }
  }

  // 4. Joint refinement over discs and corners, PCC in the parameterisation.
  // With full == false only the estimate (for the intrinsics' sensitivity).
  auto run_joint = [&](const Vector5d& q_in, bool full) -> Eigen::Isometry3d {
    Vector5d q = q_in;
    Vector6d pose = vec(cam_from_plate);
    const Eigen::Matrix3d Rpg = seq->plate_from_gripper.linear();
    Eigen::Vector3d g(std::atan2(Rpg(1, 0), Rpg(0, 0)), seq->plate_from_gripper.translation().x(),
                      seq->plate_from_gripper.translation().y());
    Eigen::Vector2d ab(0.0, 0.0);
    if (res.inferred_points) {
      ab << std::abs(seq->gripper_points[size_t(inner_used[0])].x()),
          std::abs(seq->gripper_points[size_t(inner_used[0])].y());
      double sa = 0, sb = 0;
      for (int i : inner_used) {
        sa += std::abs(seq->gripper_points[size_t(i)].x());
        sb += std::abs(seq->gripper_points[size_t(i)].y());
      }
      ab << sa / 4.0, sb / 4.0;
    }
    const double aspect = cam.fy / cam.fx;
    ceres::Problem problem;
    auto loss = [&]() -> ceres::LossFunction* {
      return options.huber > 0.0 ? new ceres::HuberLoss(options.huber) : nullptr;
    };
    const double sd = std::max(res.disc_sigma_px, 1e-3);
    for (size_t k = 0; k < view.pixels.size(); ++k)
      problem.AddResidualBlock(new ReprojectionCost(W, H, view.plate_points[k], view.pixels[k], aspect, sd), loss(),
                               q.data(), pose.data());
    std::vector<int> joint_used;  // positions in `used`
    for (size_t i = 0; i < used.size(); ++i) {
      const bool inner = fe.gripper_points[size_t(used[i])].inner;
      if (res.inferred_points && !inner) continue;  // free coordinates: no information on the pose
      const Eigen::Vector2d signs = res.inferred_points ? Eigen::Vector2d(gpts[i].x() > 0 ? 1 : -1, gpts[i].y() > 0 ? 1 : -1)
                                                        : Eigen::Vector2d::Zero();
      const Eigen::Matrix2d L = res.corner_covariances_px2[i].llt().matrixL();
      problem.AddResidualBlock(new PlanarPointCost(W, H, gpts[i], signs, px[i], aspect, Eigen::Matrix2d(L.inverse())),
                               loss(), q.data(), pose.data(), g.data(), ab.data());
      joint_used.push_back(int(i));
    }
    if (options.single_image) problem.SetManifold(q.data(), new ceres::SubsetManifold(5, {kFy, kCx, kCy}));
    else problem.SetParameterBlockConstant(q.data());
    if (!res.inferred_points) problem.SetParameterBlockConstant(ab.data());
    const ceres::Solver::Options so = tight_solver_options(ceres::DENSE_QR, 100);
    ceres::Solver::Summary summary;
    ceres::Solve(so, &problem, &summary);
    if (!summary.IsSolutionUsable()) throw HandEyeError("the joint refinement failed: " + summary.message);
    q(1) = aspect * q(0);
    if (!full) return Eigen::Isometry3d(iso(pose) * planar_motion(std::cos(g(0)), std::sin(g(0)), g(1), g(2)));

    ceres::Covariance::Options cov_opt;
    cov_opt.algorithm_type = ceres::DENSE_SVD;
    cov_opt.min_reciprocal_condition_number = 1e-14;
    cov_opt.null_space_rank = -1;
    cov_opt.num_threads = 1;
    ceres::Covariance cov(cov_opt);
    std::vector<const double*> blocks;
    if (options.single_image) blocks.push_back(q.data());
    blocks.push_back(pose.data());
    blocks.push_back(g.data());
    if (res.inferred_points) blocks.push_back(ab.data());
    const int nq = options.single_image ? 5 : 0;
    const int dim = nq + 6 + 3 + (res.inferred_points ? 2 : 0);
    if (!cov.Compute(blocks, &problem))
      throw HandEyeError("the joint refinement's covariance is singular (too few corners to fix the gripper's turn?)");
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> C(dim, dim);
    cov.GetCovarianceMatrix(blocks, C.data());
    if (nq && focal_excess > 0.0 && C(0, 0) > 0.0) {  // as calibrate_camera's, on the joint covariance
      const Eigen::VectorXd c = C.col(0);
      C += focal_excess / c(0) * c * c.transpose();
    }

    HandEyeEstimate& e = res.joint;
    e = HandEyeEstimate();
    e.camera = camera_from_params(q, W, H);
    e.cam_from_plate = iso(pose);
    e.plate_from_gripper = planar_motion(std::cos(g(0)), std::sin(g(0)), g(1), g(2));
    e.cam_from_gripper = e.cam_from_plate * e.plate_from_gripper;
    Eigen::VectorXd x0(9), step(9);
    x0 << pose, g;
    step << Eigen::VectorXd::Constant(3, 1e-7), Eigen::VectorXd::Constant(3, 1e-7), 1e-7, 1e-7, 1e-7;
    const Eigen::MatrixXd J = tangent_jacobian(
        [](const Eigen::VectorXd& x) {
          return Eigen::Isometry3d(iso(x.head<6>()) * planar_motion(std::cos(x(6)), std::sin(x(6)), x(7), x(8)));
        },
        x0, step);
    const Eigen::MatrixXd Cpg = C.block(nq, nq, 9, 9);
    e.covariance = J * Cpg * J.transpose();
    e.tcp_covariance_m2 = tcp_covariance(e.cam_from_gripper, e.covariance);
    if (nq) {
      e.f_std_px = std::sqrt(std::max(0.0, C(0, 0)));
      Eigen::Matrix<double, 1, 5> gk = Eigen::Matrix<double, 1, 5>::Zero();
      gk(kFx) = -2.0 * q(4) / (q(0) * q(0) * q(0));
      gk(kKdu) = 1.0 / (q(0) * q(0));
      e.kappa_std_px2 = std::sqrt(std::max(0.0, double(gk * C.topLeftCorner(5, 5) * gk.transpose())));
    }
    // Residuals and the gripper points used (inferred ones from the refined rectangle and pose).
    for (size_t k = 0; k < view.pixels.size(); ++k)
      res.disc_residuals_px.push_back(view.pixels[k] - *project(e.camera, e.cam_from_plate * view.plate_points[k]));
    const Eigen::Isometry3d gripper_from_plate = e.plate_from_gripper.inverse();
    for (size_t i = 0; i < used.size(); ++i) {
      GripperPoint gp = fe.gripper_points[size_t(used[i])];
      if (res.inferred_points) {
        if (gp.inner) {
          gp.in_gripper = Eigen::Vector3d(gpts[i].x() > 0 ? ab.x() : -ab.x(), gpts[i].y() > 0 ? ab.y() : -ab.y(), 0.0);
        } else {
          const auto w = back_project_to_plane(e.camera, e.cam_from_plate, px[i], 0.0);
          if (w) gp.in_gripper = gripper_from_plate * *w;
        }
      }
      e.gripper_points.push_back(gp);
      const auto p = project(e.camera, e.cam_from_gripper * gp.in_gripper);
      res.corner_residuals_px.push_back(p ? Eigen::Vector2d(px[i] - *p) : Eigen::Vector2d(NAN, NAN));
    }
    e.disc_rms_px = rms(res.disc_residuals_px);
    e.corner_rms_px = rms(res.corner_residuals_px);
    std::vector<Eigen::Vector2d> all = res.disc_residuals_px;
    all.insert(all.end(), res.corner_residuals_px.begin(), res.corner_residuals_px.end());
    e.rms_px = rms(all);
    return e.cam_from_gripper;
  };
  run_joint(camera_params(cam), true);

  // 5. With the camera from camera.yaml (not re-estimated here), its own
  // uncertainty: C += J_q C_q J_q^T, J_q by central differences of each
  // whole solve (plate fit included) in the intrinsics.
  if (!options.single_image && options.camera_covariance.diagonal().maxCoeff() > 0.0) {
    const Vector5d q0 = camera_params(camera_in);
    auto seq_of = [&](const Vector5d& q) {
      CameraCalibOptions c2 = co;
      c2.start = camera_from_params(q, W, H);
      const CameraCalibResult p2 = calibrate_camera({view}, W, H, c2);
      const auto s2 = solve_sequential(c2.start, p2.cam_from_plate[0], gpts, px, res.inferred_points, inner_used);
      if (!s2) throw HandEyeError("the PCC solve is unstable in the camera's intrinsics");
      return Eigen::Isometry3d(p2.cam_from_plate[0] * s2->plate_from_gripper);
    };
    const Eigen::Matrix<double, 5, 5>& Cq = options.camera_covariance;
    const Vector5d step = Cq.diagonal().cwiseSqrt().cwiseMax(1e-12);
    for (int which = 0; which < 2; ++which) {
      HandEyeEstimate& e = which == 0 ? res.sequential : res.joint;
      const Eigen::Isometry3d T0 = e.cam_from_gripper;
      Eigen::Matrix<double, 6, 5> J = Eigen::Matrix<double, 6, 5>::Zero();
      for (int k = 0; k < 5; ++k) {
        if (!(Cq(k, k) > 0.0)) continue;
        Vector5d qp = q0, qm = q0;
        qp(k) += 0.5 * step(k);
        qm(k) -= 0.5 * step(k);
        const Eigen::Isometry3d Tp = which == 0 ? seq_of(qp) : run_joint(qp, false);
        const Eigen::Isometry3d Tm = which == 0 ? seq_of(qm) : run_joint(qm, false);
        J.col(k) = (motion_log(Tp * T0.inverse()) - motion_log(Tm * T0.inverse())) / step(k);
      }
      e.covariance += J * Cq * J.transpose();
      e.f_std_px = std::sqrt(Cq(0, 0));
      Eigen::Matrix<double, 1, 5> gk = Eigen::Matrix<double, 1, 5>::Zero();
      gk(kFx) = -2.0 * q0(4) / (q0(0) * q0(0) * q0(0));
      gk(kKdu) = 1.0 / (q0(0) * q0(0));
      e.kappa_std_px2 = std::sqrt(std::max(0.0, double(gk * Cq * gk.transpose())));
      e.tcp_covariance_m2 = tcp_covariance(e.cam_from_gripper, e.covariance);
    }
  }
  return res;
}

}  // namespace selfview::calib

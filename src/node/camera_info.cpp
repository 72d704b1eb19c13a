#include "selfview/node/camera_info.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <optional>
#include <stdexcept>

#include "selfview/calib/camera_info.h"

namespace selfview::node {

namespace {

std::string num(const char* f, double v) {
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

// The message's ideal normalised -> distorted normalised, or nullopt for a model the node does not know
// (or a point the model folds over).
std::optional<Eigen::Vector2d> distort_by(const calib::CameraInfo& info, const Eigen::Vector2d& xu, bool& known) {
  const std::string& m = info.distortion_model;
  const auto d = [&](long i) { return i < info.D.size() ? info.D(i) : 0.0; };
  if (m == kKduDistortionModel) {
    known = true;
    return distort_normalised(d(0), xu);
  }
  if (m == "plumb_bob" || m == "rational_polynomial" || (m.empty() && info.D.size() == 0)) {
    known = true;
    // OpenCV's model, D = [k1 k2 p1 p2 k3 (k4 k5 k6: rational)], as the calibration files read it.
    calib::CameraInfo ci;
    ci.distortion_model = m == "rational_polynomial" ? m : "plumb_bob";
    ci.D = Eigen::VectorXd::Zero(m == "rational_polynomial" ? 8 : 5);
    for (long i = 0; i < ci.D.size(); ++i) ci.D(i) = d(i);
    return calib::distort_camera_info(ci, xu);
  }
  known = false;
  return xu;  // K alone
}

}  // namespace

calib::CameraInfo camera_info_of(const CameraModel& cam) {
  // plumb_bob, fitted over the whole image (calib/camera_info.h), so that image_proc and the other
  // plumb_bob consumers read it; selfview's own model under its own name when no fit is within 0.05 px.
  const calib::PlumbBobFitResult fit = calib::plumb_bob_from_kappa(cam);
  if (fit.ok) return fit.info;
  calib::CameraInfo c = fit.info;  // K, R = I, P = [K | 0], the size
  c.distortion_model = kKduDistortionModel;
  c.D = Eigen::VectorXd::Constant(1, cam.kdu);
  return c;
}

CameraInfoComparison compare_camera_info(const calib::CameraInfo& info, const CameraModel& cam) {
  CameraInfoComparison r;
  const double fx = info.K(0, 0), fy = info.K(1, 1), cx = info.K(0, 2), cy = info.K(1, 2);
  if (!(fx > 0.0 && fy > 0.0 && std::isfinite(cx) && std::isfinite(cy))) {
    r.message = "camera_info K has no focal length (K = 0: the camera is not calibrated)";
    return r;
  }
  bool known = false;
  int folded = 0;
  const int nu = 17, nv = 13;
  for (int i = 0; i < nu; ++i) {
    for (int j = 0; j < nv; ++j) {
      const Eigen::Vector2d px(-0.5 + cam.width * i / double(nu - 1), -0.5 + cam.height * j / double(nv - 1));
      const Eigen::Vector2d xu = undistort_normalised(cam.kdu, pixel_to_normalised(cam, px));
      const auto xd = distort_by(info, xu, known);
      if (!xd) {
        ++folded;
        continue;
      }
      const Eigen::Vector2d q(fx * xd->x() + info.K(0, 1) * xd->y() + cx, fy * xd->y() + cy);
      const double e = (q - px).norm();
      if (e > r.max_px) {
        r.max_px = e;
        r.at_u = px.x();
        r.at_v = px.y();
      }
    }
  }
  r.compared = known;
  r.message = "K fx " + num("%.3f", fx) + " fy " + num("%.3f", fy) + " cx " + num("%.3f", cx) + " cy " +
              num("%.3f", cy) + " (camera_file: " + num("%.3f", cam.fx) + " " + num("%.3f", cam.fy) + " " +
              num("%.3f", cam.cx) + " " + num("%.3f", cam.cy) + "), distortion_model '" + info.distortion_model +
              "'";
  if (!known) {
    r.message += " not compared (K only): up to " + num("%.3f", r.max_px) + " px";
  } else {
    r.message += ": the two models put a ray up to " + num("%.3f", r.max_px) + " px apart (at pixel " +
                 num("%.1f", r.at_u) + ", " + num("%.1f", r.at_v) + ")";
  }
  if (folded) r.message += "; " + std::to_string(folded) + " grid points beyond the camera_info model's fold";
  return r;
}

std::string camera_info_size_refusal(const calib::CameraInfo& info, const CameraModel& cam) {
  if (info.width == 0 && info.height == 0) return "";
  if (info.width == cam.width && info.height == cam.height) return "";
  return "camera_info says " + std::to_string(info.width) + "x" + std::to_string(info.height) +
         ", not the calibrated size " + std::to_string(cam.width) + "x" + std::to_string(cam.height) +
         " (camera_file)";
}

CameraFile camera_file_from_camera_info(const calib::CameraInfo& info, const std::string& where) {
  try {
    info.validate();
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(where + ": not a camera calibration: " + e.what());
  }
  const calib::KappaFitResult r = calib::fit_kappa_from_plumb_bob(info);
  if (!r.ok) throw std::invalid_argument(where + ": " + r.reason);
  CameraFile f;
  f.camera = r.camera;
  char b[160];
  std::snprintf(b, sizeof b, " (%s, kappa fitted over %d pixels: rms %.4f px, worst %.4f px)",
                info.distortion_model.c_str(), r.error.samples, r.error.rms_px, r.error.max_px);
  f.source = where + b;
  return f;
}

}  // namespace selfview::node

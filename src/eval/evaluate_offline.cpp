#include "selfview/eval/evaluate_offline.h"

#include <cmath>
#include <limits>
#include <cstdio>
#include <functional>
#include <map>
#include <random>
#include <sstream>

#include "selfview/calib/camera_calib.h"
#include "selfview/calib/files.h"
#include "selfview/calib/hand_eye.h"
#include "selfview/detect/plate.h"
#include "selfview/sim/self_viewing.h"

namespace selfview::calib {

namespace {

struct Acc {
  int n = 0, fail = 0;
  Eigen::Vector3d s1 = Eigen::Vector3d::Zero(), s2 = Eigen::Vector3d::Zero(), pv = Eigen::Vector3d::Zero();
  Eigen::Vector3d r2 = Eigen::Vector3d::Zero(), rpv = Eigen::Vector3d::Zero();
  std::vector<std::string> reasons;
  void failed(const std::string& why) {
    ++fail;
    if (reasons.size() < 5) reasons.push_back(why);
  }
  double rot2 = 0, rotpv = 0, maha = 0, f2 = 0, fpv = 0, k2 = 0, kpv = 0;
  void add(const HandEyeEstimate& e, const Eigen::Isometry3d& truth, const CameraModel& cam_truth) {
    const Eigen::Vector3d d = (e.cam_from_gripper.translation() - truth.translation()) * 1e3;
    s1 += d;
    s2 += d.cwiseProduct(d);
    pv += e.tcp_covariance_m2.diagonal() * 1e6;
    const Vector6d xi = motion_log(truth * e.cam_from_gripper.inverse());
    rot2 += xi.head<3>().squaredNorm();
    r2 += xi.head<3>().cwiseProduct(xi.head<3>());
    rpv += e.covariance.diagonal().head<3>();
    rotpv += e.covariance.topLeftCorner<3, 3>().trace();
    maha += xi.dot(e.covariance.ldlt().solve(xi)) / 6.0;
    f2 += std::pow(e.camera.fx - cam_truth.fx, 2);
    fpv += e.f_std_px * e.f_std_px;
    k2 += std::pow(e.camera.kappa_px2() - cam_truth.kappa_px2(), 2);
    kpv += e.kappa_std_px2 * e.kappa_std_px2;
    ++n;
  }
  OfflineModeStats stats(const std::string& mode, const std::string& method) const {
    OfflineModeStats s;
    s.mode = mode;
    s.method = method;
    s.trials = n;
    s.failures = fail;
    s.failure_reasons = reasons;
    if (n == 0) return s;
    s.rot_err_rms_axis_deg = (r2 / double(n)).cwiseSqrt() * 180.0 / M_PI;
    s.rot_pred_std_axis_deg = (rpv / double(n)).cwiseSqrt() * 180.0 / M_PI;
    const double N = n;
    s.tcp_err_mean_mm = s1 / N;
    s.tcp_err_rms_mm = (s2 / N).cwiseSqrt();
    s.tcp_pred_std_mm = (pv / N).cwiseSqrt();
    s.rot_err_rms_deg = std::sqrt(rot2 / N) * 180.0 / M_PI;
    s.rot_pred_deg = std::sqrt(rotpv / N) * 180.0 / M_PI;
    s.mahalanobis_mean = maha / N;
    s.f_err_rms_px = std::sqrt(f2 / N);
    s.f_pred_std_px = std::sqrt(fpv / N);
    s.kappa_err_rms_px2 = std::sqrt(k2 / N);
    s.kappa_pred_std_px2 = std::sqrt(kpv / N);
    return s;
  }
};

nlohmann::json mat_json(const Eigen::MatrixXd& m) {
  nlohmann::json a = nlohmann::json::array();
  for (int r = 0; r < m.rows(); ++r) {
    nlohmann::json row = nlohmann::json::array();
    for (int c = 0; c < m.cols(); ++c) row.push_back(m(r, c));
    a.push_back(row);
  }
  return a;
}

nlohmann::json estimate_record(const HandEyeEstimate& e, const sim::FrameTruth& truth, const CameraModel& cam_truth) {
  const Vector6d xi = motion_log(truth.shot.cam_from_gripper * e.cam_from_gripper.inverse());
  const Eigen::Vector3d d = e.cam_from_gripper.translation() - truth.shot.cam_from_gripper.translation();
  return {{"tcp_err_m", mat_json(d)},
          {"xi", mat_json(xi)},
          {"covariance", mat_json(e.covariance)},
          {"tcp_covariance_m2", mat_json(e.tcp_covariance_m2)},
          {"f_err_px", e.camera.fx - cam_truth.fx},
          {"f_std_px", e.f_std_px},
          {"kappa_err_px2", e.camera.kappa_px2() - cam_truth.kappa_px2()},
          {"kappa_std_px2", e.kappa_std_px2}};
}

/// One trial's record in one mode: both estimates, each corner and disc against the truth.
nlohmann::json trial_record(const HandEyeResult& r, const sim::FrameTruth& truth, const CameraModel& cam_truth,
                            bool single, double pitch_m) {
  nlohmann::json corners = nlohmann::json::array();
  for (const auto& c : r.corners) {
    if (!c.visible) continue;
    for (const auto& tc : truth.corners)
      if (tc.name == c.name && tc.visible)
        corners.push_back({{"name", c.name},
                           {"px", mat_json(c.px)},
                           {"err", mat_json(c.px - tc.px)},
                           {"cov", mat_json(c.quality.covariance_px2)},
                           {"std_px", c.quality.std_px}});
  }
  // The truth disc a detection belongs to: the nearest within 2 px, or none.
  auto matched_truth = [&](const Eigen::Vector2d& px) -> const sim::DiscTruth* {
    const sim::DiscTruth* best = nullptr;
    double bd = std::numeric_limits<double>::infinity();
    for (const auto& dt : truth.discs) {
      const double dd = (dt.px - px).norm();
      if (dd < bd) bd = dd, best = &dt;
    }
    return bd <= 2.0 ? best : nullptr;
  };
  nlohmann::json discs = nlohmann::json::array();
  for (const auto& p : r.plate.points) {
    const sim::DiscTruth* best = matched_truth(p.px);
    if (!best) continue;
    discs.push_back({{"px", mat_json(p.px)},
                     {"err", mat_json(p.px - best->px)},
                     {"visible", best->visible},
                     {"index", {p.index.x(), p.index.y()}}});
  }
  nlohmann::json probe;
  if (single) {
    // The single-view camera fit on the matched truth centres, and on them
    // plus white noise of the detections' rms: does the disc error behave
    // like white noise as far as f is concerned?
    PlateView vt, vw, vd;
    double ss = 0.0;
    int n = 0;
    for (const auto& p : r.plate.points) {
      const sim::DiscTruth* best = matched_truth(p.px);
      if (!best) continue;
      const Eigen::Vector3d P(p.index.x() * pitch_m, p.index.y() * pitch_m, 0.0);
      vt.plate_points.push_back(P);
      vt.pixels.push_back(best->px);
      vd.plate_points.push_back(P);
      vd.pixels.push_back(p.px);
      ss += (p.px - best->px).squaredNorm();
      n += 2;
    }
    const double sw = std::sqrt(ss / n);
    std::mt19937_64 wr(std::hash<double>()(r.joint.camera.fx));
    std::normal_distribution<double> g(0.0, sw);
    vw = vt;
    for (auto& px : vw.pixels) px += Eigen::Vector2d(g(wr), g(wr));
    CameraCalibOptions co;
    co.start = cam_truth;
    co.fix_principal_point = co.fix_aspect = true;
    const auto ct = calibrate_camera({vt}, cam_truth.width, cam_truth.height, co);
    const auto cw = calibrate_camera({vw}, cam_truth.width, cam_truth.height, co);
    const auto cd = calibrate_camera({vd}, cam_truth.width, cam_truth.height, co);
    probe = {{"f_err_truth_px", ct.camera.fx - cam_truth.fx},
             {"f_err_white", cw.camera.fx - cam_truth.fx},
             {"f_std_white", cw.std.at("fx")},
             {"f_err_detected", cd.camera.fx - cam_truth.fx},
             {"f_std_detected", cd.std.at("fx")},
             {"disc_rms_px", sw}};
  }
  return {{"mode", single ? "single-image" : "several-views"},
          {"probe", probe},
          {"disc_sigma_px", r.disc_sigma_px},
          {"sequential", estimate_record(r.sequential, truth, cam_truth)},
          {"joint", estimate_record(r.joint, truth, cam_truth)},
          {"corners", corners},
          {"corner_covariances_px2", [&] {
             nlohmann::json a = nlohmann::json::array();
             for (const auto& c : r.corner_covariances_px2) a.push_back(mat_json(c));
             return a;
           }()},
          {"discs", discs}};
}

}  // namespace

OfflineEvaluation evaluate_offline(const Scenario& s, const OfflineEvaluationOptions& options) {
  OfflineEvaluation ev;
  ev.options = options;
  ev.scenario = s.name;
  const sim::SelfViewSimulator simulator(s, sim::evaluation_render_options(options.supersamples));
  detect::PlatePattern pattern;
  pattern.kind = detect::PlatePattern::Kind::kCircles;
  pattern.cols = s.plate.cols;
  pattern.rows = s.plate.rows;
  pattern.pitch_m = s.plate.pitch_m;
  pattern.disc_diameter_m = s.plate.disc_diameter_m;
  const GripperFile gripper = gripper_file_from_scenario(s);
  std::mt19937_64 rng(options.seed);
  Acc acc[4];  // several/seq, several/joint, single/seq, single/joint
  double corner_ss = 0.0, cam_rms = 0.0, chi2 = 0.0, fv_err2 = 0.0, fv_pred2 = 0.0;
  int fv_n = 0;
  std::map<std::string, std::vector<std::pair<Eigen::Vector2d, Eigen::Matrix2d>>> by_name;
  int corner_n = 0, cam_n = 0;
  for (int t = 0; t < options.trials; ++t) {
    std::mt19937_64 trng(rng());
    nlohmann::json rec = {{"trial", t}, {"modes", nlohmann::json::array()}};
    // Several plate-only views: detect (twice, the second with the lens known), calibrate.
    std::vector<cv::Mat> imgs;
    for (int k = 0; k < options.plate_views; ++k) imgs.push_back(simulator.render(simulator.random_plate_shot(trng)).image);
    const sim::Shot pcc = simulator.random_pcc_shot(trng);
    const sim::Frame frame = simulator.render(pcc);
    std::optional<CameraModel> several;
    Eigen::Matrix<double, 5, 5> several_cov = Eigen::Matrix<double, 5, 5>::Zero();
    try {
      CameraCalibResult r;
      const CameraModel* lens = nullptr;
      for (int pass = 0; pass < 2; ++pass) {
        std::vector<PlateView> views;
        for (size_t k = 0; k < imgs.size(); ++k) {
          const auto d = detect::detect_plate(imgs[k], pattern, {}, lens);
          if (d.ok()) views.push_back(plate_view(d, pattern, std::to_string(k)));
        }
        CameraCalibOptions co;
        if (lens) {
          co.start = *lens;
          co.start.cx = 0.5 * (s.camera.width - 1);
          co.start.cy = 0.5 * (s.camera.height - 1);
          co.start.fy = co.start.fx;
        }
        r = calibrate_camera(views, s.camera.width, s.camera.height, co);
        lens = &r.camera;
        several = r.camera;
        several_cov = r.intrinsics_covariance;
      }
      cam_rms += r.rms_px;
      ++cam_n;
    } catch (const std::exception&) {
      several.reset();
    }
    for (int mode = 0; mode < 2; ++mode) {
      Acc& aseq = acc[2 * mode];
      Acc& ajoint = acc[2 * mode + 1];
      if (mode == 0 && !several) {
        aseq.failed("trial " + std::to_string(t) + ": camera calibration failed");
        ajoint.failed("trial " + std::to_string(t) + ": camera calibration failed");
        continue;
      }
      HandEyeOptions ho;
      ho.corners.gamma = s.imaging.gamma;
      ho.corner_sigma_px = options.corner_sigma_px;
      ho.corner_cov_scale = options.corner_cov_scale;
      ho.corner_bias_px = options.corner_bias_px;
      ho.focal_excess_variance = options.focal_excess_variance;
      ho.single_image = mode == 1;
      if (mode == 0) ho.camera_covariance = several_cov;
      // Single image: start from a nominal lens 3% off in f and without distortion.
      CameraModel start = s.camera;
      if (mode == 1) {
        start.fx = start.fy = 1.03 * s.camera.fx;
        start.kdu = 0.0;
      }
      try {
        const HandEyeResult r = calibrate_hand_eye(frame.image, mode == 0 ? *several : start, pattern, gripper, ho);
        aseq.add(r.sequential, pcc.cam_from_gripper, s.camera);
        ajoint.add(r.joint, pcc.cam_from_gripper, s.camera);
        if (mode == 1) {
          // The PCC image's discs alone, white noise only: how far f's
          // scatter exceeds that prediction (kDiscFocalExcessVariance).
          CameraCalibOptions co;
          co.start = r.joint.camera;
          co.fix_principal_point = co.fix_aspect = true;
          const auto c1 = calibrate_camera({plate_view(r.plate, pattern, "pcc")}, s.camera.width, s.camera.height, co);
          fv_err2 += std::pow(c1.camera.fx - s.camera.fx, 2);
          fv_pred2 += std::pow(c1.std.at("fx"), 2);
          ++fv_n;
        }
        if (options.per_trial) rec["modes"].push_back(trial_record(r, frame.truth, s.camera, mode == 1, pattern.pitch_m));
        if (mode == 0) {
          for (const auto& c : r.corners) {
            if (!c.visible) continue;
            for (const auto& tc : frame.truth.corners)
              if (tc.name == c.name && tc.visible) {
                const Eigen::Vector2d e = c.px - tc.px;
                corner_ss += e.squaredNorm();
                corner_n += 2;
                by_name[c.name].push_back({e, c.quality.covariance_px2});
                chi2 += e.dot(corner_covariance(c.quality, ho).ldlt().solve(e));
              }
          }
        }
      } catch (const std::exception& ex) {
        aseq.failed("trial " + std::to_string(t) + ": " + ex.what());
        ajoint.failed("trial " + std::to_string(t) + ": " + ex.what());
      }
    }
    if (options.per_trial) ev.per_trial.push_back(std::move(rec));
  }
  const char* modes[2] = {"several-views", "single-image"};
  for (int k = 0; k < 4; ++k) ev.rows.push_back(acc[k].stats(modes[k / 2], k % 2 ? "joint" : "sequential"));
  ev.corner_err_rms_px = corner_n ? std::sqrt(corner_ss / corner_n) : 0.0;
  ev.corner_chi2_per_coordinate = corner_n ? chi2 / corner_n : 0.0;
  ev.single_view_focal_trials = fv_n;
  ev.single_view_focal_variance_ratio = fv_pred2 > 0.0 ? fv_err2 / fv_pred2 : 0.0;
  {
    // The corner noise in the model's terms: about each corner's mean the
    // detector's covariance scaled by a; the means' spread b after removing
    // their own estimation noise a^2 tr(mean Q) / n.
    double q_num = 0.0, q_den = 0.0;
    std::vector<std::pair<double, double>> means;  // |m|^2, tr(mean Q) / n
    for (const auto& [name, v] : by_name) {
      if (v.size() < 3) continue;
      Eigen::Vector2d m = Eigen::Vector2d::Zero();
      Eigen::Matrix2d Q = Eigen::Matrix2d::Zero();
      for (const auto& [e, q] : v) m += e, Q += q;
      m /= double(v.size());
      Q /= double(v.size());
      for (const auto& [e, q] : v) q_num += (e - m).dot(q.ldlt().solve(e - m));
      q_den += 2.0 * double(v.size() - 1);
      means.emplace_back(m.squaredNorm(), Q.trace() / double(v.size()));
    }
    if (q_den > 0.0) {
      const double a2 = q_num / q_den;
      double b2 = 0.0;
      for (const auto& [m2, t] : means) b2 += m2 - a2 * t;
      ev.corner_cov_scale_measured = std::sqrt(a2);
      ev.corner_bias_px_measured = std::sqrt(std::max(0.0, b2 / (2.0 * double(means.size()))));
    }
  }
  ev.camera_rms_px = cam_n ? cam_rms / cam_n : 0.0;
  return ev;
}

nlohmann::json to_json(const OfflineEvaluation& e) {
  auto v3 = [](const Eigen::Vector3d& v) { return nlohmann::json::array({v.x(), v.y(), v.z()}); };
  nlohmann::json rows = nlohmann::json::array();
  for (const auto& r : e.rows) {
    Eigen::Vector3d ratio = r.tcp_err_rms_mm.cwiseQuotient(r.tcp_pred_std_mm);
    rows.push_back({{"mode", r.mode},
                    {"method", r.method},
                    {"trials", r.trials},
                    {"failures", r.failures},
                    {"tcp_err_mean_mm", v3(r.tcp_err_mean_mm)},
                    {"tcp_err_rms_mm", v3(r.tcp_err_rms_mm)},
                    {"tcp_pred_std_mm", v3(r.tcp_pred_std_mm)},
                    {"tcp_scatter_over_predicted", v3(ratio)},
                    {"rot_err_rms_deg", r.rot_err_rms_deg},
                    {"rot_err_rms_axis_deg", v3(r.rot_err_rms_axis_deg)},
                    {"rot_pred_std_axis_deg", v3(r.rot_pred_std_axis_deg)},
                    {"failure_reasons", r.failure_reasons},
                    {"rot_pred_deg", r.rot_pred_deg},
                    {"rot_scatter_over_predicted", r.rot_err_rms_deg / r.rot_pred_deg},
                    {"mahalanobis_mean", r.mahalanobis_mean},
                    {"f_err_rms_px", r.f_err_rms_px},
                    {"f_pred_std_px", r.f_pred_std_px},
                    {"kappa_err_rms_px2", r.kappa_err_rms_px2},
                    {"kappa_pred_std_px2", r.kappa_pred_std_px2}});
  }
  nlohmann::json out = {{"scenario", e.scenario},
          {"mode", "offline"},
          {"trials", e.options.trials},
          {"seed", e.options.seed},
          {"plate_views", e.options.plate_views},
          {"supersamples", e.options.supersamples},
          {"corner_noise_assumed",
           e.options.corner_sigma_px > 0.0
               ? nlohmann::json{{"sigma_px", e.options.corner_sigma_px}}
               : nlohmann::json{{"cov_scale", e.options.corner_cov_scale}, {"bias_px", e.options.corner_bias_px}}},
          {"single_view_focal",
           {{"trials", e.single_view_focal_trials},
            {"variance_ratio", e.single_view_focal_variance_ratio},
            {"excess_variance", e.single_view_focal_variance_ratio - 1.0},
            {"assumed_excess_variance", e.options.focal_excess_variance}}},
          {"corner_noise",
           {{"err_rms_px_per_coordinate", e.corner_err_rms_px},
            {"cov_scale", e.corner_cov_scale_measured},
            {"bias_px", e.corner_bias_px_measured},
            {"chi2_per_coordinate_assumed_model", e.corner_chi2_per_coordinate}}},
          {"camera_calibration_rms_px", e.camera_rms_px},
          {"rows", rows}};
  if (e.options.per_trial) out["per_trial"] = e.per_trial;
  return out;
}

std::string format_table(const OfflineEvaluation& e) {
  std::ostringstream o;
  char buf[512];
  std::snprintf(buf, sizeof buf,
                "off-line calibration, scenario %s: %d trials, seed %llu, %d plate views; camera calibration rms "
                "%.4f px\ncorners: %.3f px rms per coordinate; measured detector-covariance scale %.3f, bias %.4f px "
                "(assumed: %s); chi2 per coordinate with the assumed model %.3f\n",
                e.scenario.c_str(), e.options.trials, (unsigned long long)e.options.seed, e.options.plate_views,
                e.camera_rms_px, e.corner_err_rms_px, e.corner_cov_scale_measured, e.corner_bias_px_measured,
                (e.options.corner_sigma_px > 0.0
                     ? "sigma " + std::to_string(e.options.corner_sigma_px) + " px"
                     : "scale " + std::to_string(e.options.corner_cov_scale) + ", bias " +
                           std::to_string(e.options.corner_bias_px) + " px")
                    .c_str(),
                e.corner_chi2_per_coordinate);
  o << buf;
  std::snprintf(buf, sizeof buf,
                "single-view f from the PCC image's discs (white noise): scatter^2 / predicted^2 = %.3f over %d "
                "(the covariance adds %.2f)\n",
                e.single_view_focal_variance_ratio, e.single_view_focal_trials, e.options.focal_excess_variance);
  o << buf;
  o << "mode          method      n fail | TCP err rms mm (x y z)    | predicted std mm (x y z)  | rot rms deg / pred"
       " | chi2/6 | f err px / pred  | kappa err px^-2 / pred\n";
  for (const auto& r : e.rows) {
    std::snprintf(buf, sizeof buf,
                  "%-13s %-10s %3d %3d | %.4f %.4f %.4f | %.4f %.4f %.4f | %.4f / %.4f | %6.2f | %.3f / %.3f | %.2e / %.2e\n",
                  r.mode.c_str(), r.method.c_str(), r.trials, r.failures, r.tcp_err_rms_mm.x(), r.tcp_err_rms_mm.y(),
                  r.tcp_err_rms_mm.z(), r.tcp_pred_std_mm.x(), r.tcp_pred_std_mm.y(), r.tcp_pred_std_mm.z(),
                  r.rot_err_rms_deg, r.rot_pred_deg, r.mahalanobis_mean, r.f_err_rms_px, r.f_pred_std_px,
                  r.kappa_err_rms_px2, r.kappa_pred_std_px2);
    o << buf;
  }
  o << "rotation per camera axis, rms error / predicted std (deg):\n";
  for (const auto& r : e.rows) {
    std::snprintf(buf, sizeof buf, "  %-13s %-10s x %.4f / %.4f  y %.4f / %.4f  z %.4f / %.4f\n", r.mode.c_str(),
                  r.method.c_str(), r.rot_err_rms_axis_deg.x(), r.rot_pred_std_axis_deg.x(), r.rot_err_rms_axis_deg.y(),
                  r.rot_pred_std_axis_deg.y(), r.rot_err_rms_axis_deg.z(), r.rot_pred_std_axis_deg.z());
    o << buf;
    for (const auto& why : r.failure_reasons) o << "    failed: " << why << "\n";
  }
  return o.str();
}

}  // namespace selfview::calib

// On-line calibration commands (issue #6):
//   selfview pose --camera camera.yaml --points PTS.csv --method visp|ippe|sqpnp|iterated --json OUT
//   selfview track --camera camera.yaml --gripper gripper.yaml --hand-eye hand_eye.yaml IMAGES... --json OUT
//   selfview sweep SCENARIO --max-mm 10 --steps 11 --json OUT --png OUT [--config-out FILE]
// (`selfview evaluate SCENARIO --mode images` is in main.cpp's evaluate, see evaluate_images.h.)
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "commands.h"
#include "selfview/detect/evaluate_corners.h"
#include "selfview/calib/files.h"
#include "selfview/io.h"
#include "selfview/online/calibrator.h"
#include "selfview/online/evaluate_images.h"
#include "selfview/online/options_file.h"
#include "selfview/online/points_file.h"
#include "selfview/online/pose.h"
#include "selfview/scenario.h"
#include "selfview/sim/self_viewing.h"

namespace {

nlohmann::json matrix_json(const Eigen::Isometry3d& T) {
  nlohmann::json m = nlohmann::json::array();
  for (int r = 0; r < 4; ++r) {
    nlohmann::json row = nlohmann::json::array();
    for (int c = 0; c < 4; ++c) row.push_back(T.matrix()(r, c));
    m.push_back(row);
  }
  return m;
}


cv::Mat read_grey(const std::string& path) {
  const cv::Mat img = cv::imread(path, cv::IMREAD_UNCHANGED);
  if (img.empty()) throw selfview::FileError(path + ": cannot read the image (missing, empty or not an image)");
  if (img.depth() != CV_8U) throw selfview::FileError(path + ": expected an 8-bit image");
  if (img.type() == CV_8UC1) return img;
  cv::Mat grey;
  cv::cvtColor(img, grey, img.channels() == 4 ? cv::COLOR_BGRA2GRAY : cv::COLOR_BGR2GRAY);
  return grey;
}

}  // namespace

SELFVIEW_CLI_COMMAND(online_pose) {
  struct Args {
    std::string camera, points, method = "visp", json;
    double sigma_px = 0.0;
  };
  auto a = std::make_shared<Args>();
  CLI::App* c = app.add_subcommand(
      "pose", "Exterior orientation from 2D-3D correspondences (the on-line recalibration's code path)");
  c->add_option("--camera", a->camera, "camera.yaml")->required()->check(CLI::ExistingFile);
  c->add_option("--points", a->points, "CSV rows X,Y,Z,u,v (metres, distorted pixels)")
      ->required()
      ->check(CLI::ExistingFile);
  c->add_option("--method", a->method, "visp | ippe | sqpnp | iterated")
      ->check(CLI::IsMember({"visp", "ippe", "sqpnp", "iterated"}));
  c->add_option("--json", a->json, "write cam_from_model (4x4 row-major) and the rms error (atomically)");
  c->add_option("--sigma-px", a->sigma_px, "pixel noise for the covariance (default: from the residual)");
  c->callback([a] {
    const selfview::CameraFile cf = selfview::load_camera_file(a->camera);
    std::vector<Eigen::Vector3d> model;
    std::vector<Eigen::Vector2d> px;
    selfview::online::read_points_csv(a->points, &model, &px);
    selfview::online::PoseOptions po;
    po.sigma_px = a->sigma_px;
    const auto m = selfview::online::parse_recalibration_method(a->method);
    const auto r = selfview::online::solve_pose(cf.camera, model, px, m, po);
    if (!r.ok) throw std::runtime_error(a->points + ": no pose: " + r.reason);
    nlohmann::json j = {{"method", a->method},       {"points", model.size()},
                        {"cam_from_model", matrix_json(r.cam_from_model)},
                        {"rms_px", r.rms_px},        {"max_px", r.max_px}};
    if (r.covariance.allFinite()) {
      nlohmann::json cov = nlohmann::json::array();
      for (int i = 0; i < 6; ++i)
        for (int k = 0; k < 6; ++k) cov.push_back(r.covariance(i, k));
      j["covariance"] = cov;
      j["covariance_order"] = "left perturbation [w_x w_y w_z v_x v_y v_z] in the camera frame (rad, m), row-major";
    }
    if (!a->json.empty()) selfview::write_file_atomic(a->json, j.dump(2) + "\n");
    std::printf("%zu points, %s: rms %.4f px, t = [%.6f %.6f %.6f] m\n", model.size(), a->method.c_str(), r.rms_px,
                r.cam_from_model.translation().x(), r.cam_from_model.translation().y(),
                r.cam_from_model.translation().z());
  });
}

SELFVIEW_CLI_COMMAND(online_track) {
  struct Args {
    std::string camera, gripper, hand_eye, json, config, method;
    std::vector<std::string> images;
    double fps = 25.0;
    double jaw_opening_m = 0.0;
    bool filter = false;
  };
  auto a = std::make_shared<Args>();
  CLI::App* c = app.add_subcommand("track", "Run the on-line calibrator over an image sequence, one result per frame");
  c->add_option("--camera", a->camera, "camera.yaml")->required()->check(CLI::ExistingFile);
  c->add_option("--gripper", a->gripper, "gripper.yaml")->required()->check(CLI::ExistingFile);
  c->add_option("--hand-eye", a->hand_eye, "hand_eye.yaml: the reference cam_from_gripper")
      ->required()
      ->check(CLI::ExistingFile);
  c->add_option("images", a->images, "8-bit images, in time order")->required()->check(CLI::ExistingFile);
  c->add_option("--json", a->json, "write the per-frame results (atomically)");
  c->add_option("--config", a->config, "on-line options YAML (config/online.yaml)")->check(CLI::ExistingFile);
  c->add_option("--method", a->method, "update method: first_order | exact | iterated (overrides --config)")
      ->check(CLI::IsMember({"first_order", "exact", "iterated"}));
  c->add_flag("--filter", a->filter, "smooth over frames (overrides --config)");
  c->add_option("--fps", a->fps, "frame rate for the time stamps")->check(CLI::PositiveNumber);
  c->add_option("--jaw-opening", a->jaw_opening_m, "the jaw opening in metres (default: the gripper file's)")
      ->check(CLI::PositiveNumber);
  c->callback([a] {
    const selfview::CameraFile cf = selfview::load_camera_file(a->camera);
    const selfview::GripperFile gf = selfview::load_gripper_file(a->gripper);
    const selfview::HandEyeFile he = selfview::load_hand_eye_file(a->hand_eye);
    const selfview::CameraModel cam = he.camera.value_or(cf.camera);
    const std::vector<selfview::GripperPoint> points =
        he.gripper_points.empty() ? selfview::nominal_gripper_points(gf) : he.gripper_points;
    selfview::online::OnlineOptions opt;
    if (!a->config.empty()) opt = selfview::online::load_online_options(a->config);
    if (!a->method.empty()) opt.update_method = selfview::online::parse_update_method(a->method);
    if (a->filter) opt.filter = true;
    selfview::online::OnlineCalibrator cal(cam, points, gf.fingers, he.cam_from_gripper, opt);
    nlohmann::json frames = nlohmann::json::array();
    int measured = 0;
    for (size_t i = 0; i < a->images.size(); ++i) {
      const cv::Mat img = read_grey(a->images[i]);
      std::optional<double> jaw;
      if (a->jaw_opening_m > 0.0) jaw = a->jaw_opening_m;
      const auto r = cal.process(img, double(i) / a->fps, jaw);
      measured += r.measured;
      nlohmann::json cov = nlohmann::json::array();
      for (int k = 0; k < 3; ++k)
        for (int l = 0; l < 3; ++l) cov.push_back(r.tcp_covariance(k, l));
      frames.push_back({{"image", a->images[i]},
                        {"mode", selfview::online::to_string(r.mode)},
                        {"measured", r.measured},
                        {"stale", r.stale},
                        {"cam_from_gripper", matrix_json(r.cam_from_gripper)},
                        {"delta_deg", r.delta_deg},
                        {"d_mm", r.d_mm},
                        {"step_delta_deg", r.step_delta_deg},
                        {"step_d_mm", r.step_d_mm},
                        {"residual_px", r.residual_px},
                        {"corners_used", r.corners_used},
                        {"jaw_opening_m", r.jaw_opening_m},
                        {"tcp_covariance_m2", cov},
                        {"filtered", r.filtered},
                        {"time_ms", r.time_ms},
                        {"reason", r.reason},
                        {"corners", selfview::detect::to_json(r.corners)}});
      std::printf("%s: %s, %d corners, delta %.3f deg, d %.3f mm, %.3f px%s%s\n", a->images[i].c_str(),
                  selfview::online::to_string(r.mode), r.corners_used, r.delta_deg, r.d_mm, r.residual_px,
                  r.reason.empty() ? "" : ": ", r.reason.c_str());
    }
    if (!a->json.empty())
      selfview::write_file_atomic(a->json, nlohmann::json({{"frames", frames}, {"measured", measured}}).dump(2) + "\n");
  });
}

namespace {

/// A line plot of each method's TCP error against the disturbance, drawn
/// with OpenCV (log error axis).
cv::Mat plot_sweep(const std::vector<double>& x_mm, const std::map<std::string, std::vector<double>>& err_mm,
                   const std::vector<std::string>& order, double crossover_mm) {
  const int W = 960, H = 600, L = 90, R = 200, T = 40, B = 70;
  cv::Mat img(H, W, CV_8UC3, cv::Scalar(255, 255, 255));
  double lo = 1e9, hi = 0.0;
  for (const auto& [name, v] : err_mm)
    for (double e : v)
      if (std::isfinite(e) && e > 0.0) lo = std::min(lo, e), hi = std::max(hi, e);
  lo = std::pow(10.0, std::floor(std::log10(std::max(lo, 1e-4))));
  hi = std::pow(10.0, std::ceil(std::log10(std::max(hi, lo * 10))));
  const double xmax = x_mm.empty() ? 1.0 : std::max(1e-9, x_mm.back());
  auto px = [&](double x, double y) {
    const double fy = (std::log10(std::max(y, lo)) - std::log10(lo)) / (std::log10(hi) - std::log10(lo));
    return cv::Point(int(L + x / xmax * (W - L - R)), int(H - B - fy * (H - T - B)));
  };
  const cv::Scalar black(0, 0, 0), grey(200, 200, 200);
  for (double d = lo; d <= hi * 1.001; d *= 10.0) {
    cv::line(img, px(0, d), px(xmax, d), grey, 1);
    char s[32];
    std::snprintf(s, sizeof s, "%g", d);
    cv::putText(img, s, px(0, d) + cv::Point(-70, 5), cv::FONT_HERSHEY_SIMPLEX, 0.45, black, 1, cv::LINE_AA);
  }
  for (int k = 0; k <= 10; ++k) {
    const double x = xmax * k / 10.0;
    cv::line(img, px(x, lo), px(x, hi), grey, 1);
    char s[32];
    std::snprintf(s, sizeof s, "%g", x);
    cv::putText(img, s, px(x, lo) + cv::Point(-8, 20), cv::FONT_HERSHEY_SIMPLEX, 0.45, black, 1, cv::LINE_AA);
  }
  cv::rectangle(img, px(0, hi), px(xmax, lo), black, 1);
  cv::putText(img, "TCP displacement by the camera drift (mm)", cv::Point(L + 180, H - 20), cv::FONT_HERSHEY_SIMPLEX,
              0.6, black, 1, cv::LINE_AA);
  cv::putText(img, "TCP error, rms 3D (mm), rendered images", cv::Point(L, T - 12), cv::FONT_HERSHEY_SIMPLEX, 0.6,
              black, 1, cv::LINE_AA);
  const cv::Scalar colours[] = {{180, 30, 30}, {30, 30, 200}, {30, 150, 30}, {0, 140, 255}, {160, 0, 160},
                                {120, 120, 0}, {0, 0, 0},     {90, 90, 255}, {255, 120, 0}, {0, 200, 200}};
  int li = 0;
  for (const auto& name : order) {
    const auto it = err_mm.find(name);
    if (it == err_mm.end()) continue;
    const cv::Scalar c = colours[li % 10];
    for (size_t i = 0; i + 1 < x_mm.size(); ++i)
      if (std::isfinite(it->second[i]) && std::isfinite(it->second[i + 1]))
        cv::line(img, px(x_mm[i], it->second[i]), px(x_mm[i + 1], it->second[i + 1]), c, 2, cv::LINE_AA);
    for (size_t i = 0; i < x_mm.size(); ++i)
      if (std::isfinite(it->second[i])) cv::circle(img, px(x_mm[i], it->second[i]), 3, c, -1, cv::LINE_AA);
    const cv::Point lp(W - R + 20, T + 20 + 24 * li);
    cv::line(img, lp, lp + cv::Point(30, 0), c, 2, cv::LINE_AA);
    cv::putText(img, name, lp + cv::Point(38, 5), cv::FONT_HERSHEY_SIMPLEX, 0.5, black, 1, cv::LINE_AA);
    ++li;
  }
  if (crossover_mm > 0.0) {
    for (int y = T; y < H - B; y += 12)
      cv::line(img, cv::Point(px(crossover_mm, lo).x, y), cv::Point(px(crossover_mm, lo).x, y + 6), black, 1);
    cv::putText(img, "4P-U = 1.41 x 4P-R", cv::Point(px(crossover_mm, lo).x + 5, T + 15), cv::FONT_HERSHEY_SIMPLEX, 0.45,
                black, 1, cv::LINE_AA);
  }
  return img;
}

/// The switching point of an update `a` against a recalibration `b`: the
/// displacement from which on a's error stays above sqrt(2) times b's (its
/// own linearisation error then exceeds the measurement noise both share),
/// linearly interpolated; -1 if never within the sweep. NaN entries (no
/// estimate) are skipped.
double crossover(const std::vector<double>& x, const std::vector<double>& a, const std::vector<double>& b) {
  const double k = std::sqrt(2.0);
  std::vector<size_t> ok;
  for (size_t i = 0; i < x.size(); ++i)
    if (std::isfinite(a[i]) && std::isfinite(b[i])) ok.push_back(i);
  if (ok.empty()) return -1.0;
  // The last point at or below the threshold; beyond it a stays above.
  long last_below = -1;
  for (size_t j = 0; j < ok.size(); ++j)
    if (a[ok[j]] <= k * b[ok[j]]) last_below = long(j);
  if (last_below == long(ok.size()) - 1) return -1.0;
  if (last_below < 0) return x[ok[0]];
  const size_t i0 = ok[size_t(last_below)], i1 = ok[size_t(last_below) + 1];
  const double d0 = a[i0] - k * b[i0], d1 = a[i1] - k * b[i1];
  return x[i0] + (x[i1] - x[i0]) * (-d0) / (d1 - d0);
}

}  // namespace

SELFVIEW_CLI_COMMAND(online_sweep) {
  struct Args {
    std::string scenario, json, png, config_out;
    double max_mm = 10.0;
    int steps = 11, trials = 8, frames = 4;
    std::optional<std::uint64_t> seed;
  };
  auto a = std::make_shared<Args>();
  CLI::App* c = app.add_subcommand(
      "sweep", "The switching limit found experimentally: each on-line method's error against the drift (rendered images)");
  c->add_option("scenario", a->scenario, "scenario YAML file")->required()->check(CLI::ExistingFile);
  c->add_option("--max-mm", a->max_mm, "largest TCP displacement (mm)")->check(CLI::PositiveNumber);
  c->add_option("--steps", a->steps, "displacements from 0 to --max-mm")->check(CLI::Range(2, 100));
  c->add_option("--trials", a->trials, "trials per case and displacement")->check(CLI::PositiveNumber);
  c->add_option("--frames", a->frames, "frames for the filtered methods")->check(CLI::PositiveNumber);
  c->add_option("--seed", a->seed, "random seed (overrides the file)");
  c->add_option("--json", a->json, "write the curves and the derived limits (atomically)");
  c->add_option("--png", a->png, "write the plot (atomically)");
  c->add_option("--config-out", a->config_out, "write the derived on-line options (e.g. config/online.yaml)");
  c->callback([a] {
    const selfview::Scenario s = selfview::load_scenario(a->scenario);
    std::vector<double> x;
    std::map<std::string, std::vector<double>> err;
    std::map<std::string, std::vector<int>> failures;
    std::vector<std::string> order;
    // Per case, the motion (eq 14) a TCP displacement stands for.
    std::vector<double> delta_per_mm, d_per_mm;
    const Eigen::Isometry3d ref = s.mount.cam_from_gripper();
    for (const auto& dc : s.cases) {
      const double ang = selfview::angle_for_displacement(dc.axis_in_cam, dc.pivot_in_cam, ref.translation(), 1e-3);
      const Eigen::Isometry3d m = selfview::disturbance_cam_new_from_cam(dc.axis_in_cam, dc.pivot_in_cam, ang);
      delta_per_mm.push_back(std::abs(ang) * 180.0 / M_PI);
      d_per_mm.push_back(m.translation().norm() * 1e3);
    }
    for (int i = 0; i < a->steps; ++i) {
      const double mm = a->max_mm * i / (a->steps - 1);
      selfview::online::ImageEvaluationOptions o;
      o.trials = a->trials;
      o.seed = a->seed;
      o.filter_frames = a->frames;
      o.paper_reference = false;
      o.tcp_displacement_m = mm * 1e-3;
      const auto ev = selfview::online::evaluate_images(s, o);
      x.push_back(mm);
      if (order.empty()) order = ev.truth.method_order;
      for (const auto& name : ev.truth.method_order) {
        double ss = 0.0;
        int n = 0, failed = 0;
        for (const auto& cr : ev.truth.cases) {
          const auto& st = cr.methods.at(name);
          ss += st.rms.squaredNorm() * st.count;
          n += st.count;
          failed += st.failures;
        }
        err[name].push_back(n > 0 ? std::sqrt(ss / n) * 1e3 : std::nan(""));
        failures[name].push_back(failed);
      }
      std::printf("%5.2f mm:", mm);
      for (const char* n : {"4P-U", "4P-E", "4P-I", "4P-R"})
        if (err.count(n)) std::printf("  %s %.4f", n, err[n].back());
      std::printf("\n");
      std::fflush(stdout);
    }
    const double x_u = err.count("4P-U") && err.count("4P-R") ? crossover(x, err["4P-U"], err["4P-R"]) : -1.0;
    const double x_e = err.count("4P-E") && err.count("4P-R") ? crossover(x, err["4P-E"], err["4P-R"]) : -1.0;
    const double x_i = err.count("4P-I") && err.count("4P-R") ? crossover(x, err["4P-I"], err["4P-R"]) : -1.0;
    // Limits: update below 0.9x, recalibrate beyond 1.1x the paper's update's
    // crossover (the hysteresis band between), in the eq-14 terms of the case
    // that reaches them first (largest delta, d per mm).
    selfview::online::OnlineOptions opt;
    const double cross = x_u > 0.0 ? x_u : a->max_mm;
    const double dpm = *std::max_element(delta_per_mm.begin(), delta_per_mm.end());
    const double tpm = *std::max_element(d_per_mm.begin(), d_per_mm.end());
    opt.update_limit_deg = 0.9 * cross * dpm;
    opt.update_limit_mm = 0.9 * cross * tpm;
    opt.recalibrate_limit_deg = 1.1 * cross * dpm;
    opt.recalibrate_limit_mm = 1.1 * cross * tpm;
    nlohmann::json j = {{"scenario", s.name},
                        {"tcp_displacement_mm", x},
                        {"rms_tcp_error_mm", err},
                        {"failures", failures},
                        {"trials_per_point", a->trials * int(s.cases.size())},
                        {"crossover_mm", {{"4P-U", x_u}, {"4P-E", x_e}, {"4P-I", x_i}}},
                        {"derived", {{"update_limit_deg", opt.update_limit_deg},
                                     {"update_limit_mm", opt.update_limit_mm},
                                     {"recalibrate_limit_deg", opt.recalibrate_limit_deg},
                                     {"recalibrate_limit_mm", opt.recalibrate_limit_mm}}}};
    if (!a->json.empty()) selfview::write_file_atomic(a->json, j.dump(2) + "\n");
    if (!a->png.empty()) {
      std::vector<std::string> shown;
      for (const char* n : {"3P-U", "4P-U", "5P-U", "4P-E", "4P-I", "6P-I", "4P-R", "5P-R", "4P-F", "6P-F"})
        if (err.count(n)) shown.push_back(n);
      std::vector<unsigned char> buf;
      if (!cv::imencode(".png", plot_sweep(x, err, shown, x_u), buf)) throw std::runtime_error("PNG encoding failed");
      selfview::write_file_atomic(a->png, std::string(buf.begin(), buf.end()));
    }
    if (!a->config_out.empty()) {
      char note[1024];
      std::snprintf(note, sizeof note,
                    "On-line calibrator defaults (OnlineOptions, include/selfview/online/calibrator.h).\n"
                    "Limits derived by `selfview sweep %s --max-mm %g --steps %d --trials %d`:\n"
                    "the paper's 4P update's TCP error stays above sqrt(2) x the 4P ViSP recalibration's from\n"
                    "%.2f mm of TCP displacement on (exact update: %.2f, iterated: %.2f; -1 = never within\n"
                    "the sweep): its linearisation error then exceeds the corner noise's share;\n"
                    "update below 0.9x, recalibrate beyond 1.1x of it, expressed as eq 14's delta and d.",
                    a->scenario.c_str(), a->max_mm, a->steps, a->trials, x_u, x_e, x_i);
      selfview::write_file_atomic(a->config_out, selfview::online::online_options_yaml(opt, note));
    }
    std::printf("crossover 4P-U/4P-R %.2f mm, 4P-E/4P-R %.2f mm, 4P-I/4P-R %.2f mm\n", x_u, x_e, x_i);
  });
}

#include "selfview/eval/sweep.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include <opencv2/imgproc.hpp>

#include "selfview/eval/evaluate_images.h"

namespace selfview::online {

namespace {

cv::Mat plot_curves(const std::vector<double>& x_mm, const std::map<std::string, std::vector<double>>& err_mm,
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

}  // namespace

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


SweepResult sweep(const Scenario& s, const SweepOptions& options,
                  const std::function<void(const SweepResult&)>& on_step) {
  SweepResult r;
  r.scenario = s.name;
  r.trials_per_point = options.trials * int(s.cases.size());
  std::vector<double>& x = r.tcp_displacement_mm;
  std::map<std::string, std::vector<double>>& err = r.rms_tcp_error_mm;
  // Per case, the motion (eq 14) a TCP displacement stands for.
  std::vector<double> delta_per_mm, d_per_mm;
  const Eigen::Isometry3d ref = s.mount.cam_from_gripper();
  for (const auto& dc : s.cases) {
    const double ang = angle_for_displacement(dc.axis_in_cam, dc.pivot_in_cam, ref.translation(), 1e-3);
    const Eigen::Isometry3d m = disturbance_cam_new_from_cam(dc.axis_in_cam, dc.pivot_in_cam, ang);
    delta_per_mm.push_back(std::abs(ang) * 180.0 / M_PI);
    d_per_mm.push_back(m.translation().norm() * 1e3);
  }
  for (int i = 0; i < options.steps; ++i) {
    const double mm = options.max_mm * i / (options.steps - 1);
    ImageEvaluationOptions o;
    o.trials = options.trials;
    o.seed = options.seed;
    o.filter_frames = options.frames;
    o.supersamples = options.supersamples;
    o.paper_reference = false;
    o.tcp_displacement_m = mm * 1e-3;
    const auto ev = evaluate_images(s, o);
    x.push_back(mm);
    if (r.method_order.empty()) r.method_order = ev.truth.method_order;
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
      r.failures[name].push_back(failed);
    }
    if (on_step) on_step(r);
  }
  r.crossover_u_mm = err.count("4P-U") && err.count("4P-R") ? crossover(x, err["4P-U"], err["4P-R"]) : -1.0;
  r.crossover_e_mm = err.count("4P-E") && err.count("4P-R") ? crossover(x, err["4P-E"], err["4P-R"]) : -1.0;
  r.crossover_i_mm = err.count("4P-I") && err.count("4P-R") ? crossover(x, err["4P-I"], err["4P-R"]) : -1.0;
  const double cross = r.crossover_u_mm >= 0.0 ? r.crossover_u_mm : options.max_mm;
  const double dpm = *std::max_element(delta_per_mm.begin(), delta_per_mm.end());
  const double tpm = *std::max_element(d_per_mm.begin(), d_per_mm.end());
  r.derived.update_limit_deg = 0.9 * cross * dpm;
  r.derived.update_limit_mm = 0.9 * cross * tpm;
  r.derived.recalibrate_limit_deg = 1.1 * cross * dpm;
  r.derived.recalibrate_limit_mm = 1.1 * cross * tpm;
  return r;
}

nlohmann::json to_json(const SweepResult& r) {
  return {{"scenario", r.scenario},
          {"tcp_displacement_mm", r.tcp_displacement_mm},
          {"rms_tcp_error_mm", r.rms_tcp_error_mm},
          {"failures", r.failures},
          {"trials_per_point", r.trials_per_point},
          {"crossover_mm", {{"4P-U", r.crossover_u_mm}, {"4P-E", r.crossover_e_mm}, {"4P-I", r.crossover_i_mm}}},
          {"derived", {{"update_limit_deg", r.derived.update_limit_deg},
                       {"update_limit_mm", r.derived.update_limit_mm},
                       {"recalibrate_limit_deg", r.derived.recalibrate_limit_deg},
                       {"recalibrate_limit_mm", r.derived.recalibrate_limit_mm}}}};
}

cv::Mat plot_sweep(const SweepResult& r, const std::vector<std::string>& shown) {
  std::vector<std::string> order;
  for (const auto& n : shown)
    if (r.rms_tcp_error_mm.count(n)) order.push_back(n);
  return plot_curves(r.tcp_displacement_mm, r.rms_tcp_error_mm, order, r.crossover_u_mm);
}

}  // namespace selfview::online

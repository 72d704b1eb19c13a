#include "selfview/eval/evaluate_images.h"

#include <cmath>
#include <cstdio>
#include <iostream>
#include <random>
#include <sstream>

#include "selfview/detect/corners.h"
#include "selfview/differential.h"
#include "selfview/io.h"
#include "selfview/online/calibrator.h"
#include "selfview/online/offline.h"
#include "selfview/sim/self_viewing.h"

namespace selfview::online {

double expected_max_abs_normal(int n) {
  // E[max] = int_0^inf 1 - P(|Z| <= x)^n dx, P(|Z| <= x) = erf(x / sqrt 2).
  double sum = 0.0;
  const double h = 1e-3;
  for (double x = 0.5 * h; x < 10.0; x += h) sum += (1.0 - std::pow(std::erf(x / std::sqrt(2.0)), n)) * h;
  return sum;
}

namespace {

struct ImageMethod {
  std::string name, point_set;
  std::vector<int> points;
  UpdateMethod update = UpdateMethod::kIterated;
  bool recalibrate = false;
  bool filtered = false;
  bool weigh_by_covariance = true;  ///< OnlineOptions::weigh_corners_by_covariance
};

std::vector<ImageMethod> image_methods(const Scenario& s) {
  std::vector<ImageMethod> out;
  std::map<std::string, std::vector<int>> sets;
  for (const MethodSpec& m : default_methods(s)) {
    ImageMethod im;
    im.name = m.name;
    im.point_set = m.point_set;
    im.points = m.points;
    im.update = m.rule == MethodSpec::Rule::kPaper   ? UpdateMethod::kFirstOrder
                : m.rule == MethodSpec::Rule::kExact ? UpdateMethod::kExact
                                                     : UpdateMethod::kIterated;
    out.push_back(im);
    sets[m.point_set] = m.points;
  }
  // The paper's recalibration (exterior orientation, here ViSP) on 4 and 5 points.
  for (const char* set : {"4P", "5P"}) {
    if (!sets.count(set)) continue;
    ImageMethod im;
    im.name = std::string(set) + "-R";
    im.point_set = set;
    im.points = sets[set];
    im.recalibrate = true;
    im.weigh_by_covariance = false;  // the paper's: every corner alike
    out.push_back(im);
  }
  // Ours, iterated with every corner weighed alike: the peer of 4P-I in the same run.
  if (sets.count("4P")) {
    ImageMethod im;
    im.name = "4P-A";
    im.point_set = "4P";
    im.points = sets["4P"];
    im.weigh_by_covariance = false;
    out.push_back(im);
  }
  // Ours, iterated and filtered over K frames of the static drift.
  for (const auto& [set, idx] : sets) {
    if (set == "3P" || set == "5P") continue;
    ImageMethod im;
    im.name = set + "-F";
    im.point_set = set;
    im.points = idx;
    im.filtered = true;
    out.push_back(im);
  }
  return out;
}

OnlineOptions options_for(const ImageMethod& m, double sigma_px, double gamma) {
  OnlineOptions o;
  o.corners.gamma = gamma;
  o.update_method = m.update;
  o.sigma_px = sigma_px;
  o.filter = m.filtered;
  o.weigh_corners_by_covariance = m.weigh_by_covariance;
  o.filter_time_constant_s = 1e3;  // a static drift: keep every frame
  o.max_prediction_offset_px = 1e9;  // the extractor already searched; the sweep goes beyond 100 px
  if (m.recalibrate) {
    o.update_limit_deg = o.update_limit_mm = o.recalibrate_limit_deg = o.recalibrate_limit_mm = 0.0;
  } else {
    o.update_limit_deg = o.recalibrate_limit_deg = 180.0;
    o.update_limit_mm = o.recalibrate_limit_mm = 1e6;
  }
  // The method's point set is chosen by the caller; no gating beyond it.
  o.max_reprojection_px = 1e9;
  o.max_residual_px = 1e9;
  return o;
}

}  // namespace

ImageEvaluation evaluate_images(const Scenario& scenario, const ImageEvaluationOptions& opt) {
  Scenario s = scenario;
  if (opt.tcp_displacement_m)
    for (auto& c : s.cases) {
      c.angle_rad.reset();
      c.tcp_displacement_m = *opt.tcp_displacement_m;
      c.spread = 0.0;
    }
  const sim::SelfViewSimulator sim(s, sim::evaluation_render_options(opt.supersamples));
  ImageEvaluation ev;
  ev.filter_frames = std::max(1, opt.filter_frames);
  ev.supersamples = opt.supersamples;
  const std::uint64_t seed = opt.seed.value_or(s.seed);
  const std::vector<ImageMethod> methods = image_methods(s);

  std::vector<Eigen::Vector3d> gripper;
  for (const auto& g : s.gripper_points) gripper.push_back(g.in_gripper);
  const Eigen::Isometry3d nominal = s.mount.cam_from_gripper();
  const calib::HandEyeOptions hand_eye = calib::hand_eye_options(s);

  // 1. Off-line: one PCC image of the undisturbed camera.
  std::mt19937_64 off_rng(seed ^ 0x9e3779b97f4a7c15ULL);
  const sim::Frame pcc = sim.render(sim.random_pcc_shot(off_rng));
  const PccImageCalibration off =
      calibrate_hand_eye_image(s.camera, s.plate, s.gripper_points, s.fingers, pcc.image, nominal, hand_eye);
  if (!off.ok) throw std::runtime_error(s.file + ": the off-line PCC calibration failed: " + off.reason);
  const Eigen::Isometry3d reference = off.cam_from_gripper;
  ev.offline_tcp_error_m = reference.translation() - pcc.truth.shot.cam_from_gripper.translation();

  for (EvaluationReport* r : {&ev.truth, &ev.paper_reference}) {
    r->scenario = s.name;
    r->mode = "images";
    r->seed = seed;
    for (const auto& m : methods) r->method_order.push_back(m.name);
    for (const auto& m : methods) {
      bool seen = false;
      for (const auto& p : r->point_set_order) seen |= p == m.point_set;
      if (!seen) r->point_set_order.push_back(m.point_set);
    }
  }
  double sigma_all = 0.0;
  int sigma_n = 0;

  for (size_t ci = 0; ci < s.cases.size(); ++ci) {
    const DisturbanceCase& dc = s.cases[ci];
    std::seed_seq seq{std::uint64_t(seed), std::uint64_t(ci), std::uint64_t(7)};
    std::mt19937_64 rng(seq);
    CaseReport cr, crp;
    cr.name = crp.name = dc.name;
    cr.description = crp.description = dc.description;
    cr.paper = crp.paper = dc.paper;
    cr.trials = crp.trials = opt.trials.value_or(dc.trials);
    std::map<std::string, AxisAccumulator> acc, accp;

    struct Trial {
      Eigen::Isometry3d truth;
      std::vector<std::vector<detect::CornerObservation>> frames;
    };
    std::vector<Trial> trials;
    double sq = 0.0;
    Eigen::Vector2d sq_uv = Eigen::Vector2d::Zero();
    int found = 0, visible = 0;
    // Each corner's error second moment (its noise and its bias) and count.
    std::vector<Eigen::Matrix2d> corner_m2(s.gripper_points.size(), Eigen::Matrix2d::Zero());
    std::vector<int> corner_n(s.gripper_points.size(), 0);
    for (int t = 0; t < cr.trials; ++t) {
      const sim::Disturbance d = sim.draw_disturbance(ci, rng, opt.disturbance_scale);
      Trial tr;
      tr.truth = d.cam_new_from_cam * nominal;
      cr.mean_tcp_displacement_m += tr.truth.translation() - nominal.translation();
      cr.mean_angle_rad += std::abs(d.angle_rad);
      // 2-3. The on-line frames (K noise realisations of the same drift),
      // corners predicted from the off-line reference.
      const auto models = detect::corner_models(s.gripper_points, s.fingers, reference);
      for (int k = 0; k < ev.filter_frames; ++k) {
        const sim::Frame f = sim.render(sim.online_shot(rng(), d));
        OnlineOptions eo;
        eo.corners.gamma = s.imaging.gamma;
        auto obs = extract_or_acquire(f.image, s.camera, models, reference, eo);
        for (size_t i = 0; i < obs.size(); ++i) {
          visible += f.truth.corners[i].visible;
          if (obs[i].visible && f.truth.corners[i].visible) {
            const Eigen::Vector2d e = obs[i].px - f.truth.corners[i].px;
            sq += e.squaredNorm();
            sq_uv += e.cwiseAbs2();
            corner_m2[i] += e * e.transpose();
            ++corner_n[i];
            ++found;
          }
        }
        tr.frames.push_back(std::move(obs));
      }
      // 4. The paper's reference: the off-line PCC repeated on the disturbed camera.
      std::optional<Eigen::Isometry3d> paper_ref;
      if (opt.paper_reference) {
        const sim::Frame pf = sim.render(sim.random_pcc_shot(rng, d));
        const PccImageCalibration rc =
            calibrate_hand_eye_image(s.camera, s.plate, s.gripper_points, s.fingers, pf.image, tr.truth, hand_eye);
        if (rc.ok) paper_ref = rc.cam_from_gripper;
      }
      trials.push_back(tr);

      for (const ImageMethod& m : methods) {
        // Only the method's point set is offered to the calibrator.
        OnlineCalibrator cal(s.camera, s.gripper_points, s.fingers, reference, options_for(m, s.corner_sigma_px, s.imaging.gamma));
        OnlineResult res;
        const int frames = m.filtered ? ev.filter_frames : 1;
        for (int k = 0; k < frames; ++k) {
          std::vector<detect::CornerObservation> subset;
          for (int i : m.points) subset.push_back(tr.frames[size_t(k)][size_t(i)]);
          res = cal.process_observations(subset, k * opt.frame_interval_s);
        }
        if (!res.measured) {
          acc[m.name].add_failure();
          accp[m.name].add_failure();
          continue;
        }
        const Eigen::Vector3d tcp = res.cam_from_gripper.translation();
        acc[m.name].add(tcp - tr.truth.translation());
        if (paper_ref) accp[m.name].add(tcp - paper_ref->translation());
        else accp[m.name].add_failure();
      }
    }
    const double sigma = found ? std::sqrt(sq / (2.0 * found)) : s.corner_sigma_px;
    const Eigen::Vector2d sigma_uv =
        found ? Eigen::Vector2d((sq_uv / double(found)).cwiseSqrt()) : Eigen::Vector2d(sigma, sigma);
    ev.corner_sigma_px.push_back(sigma);
    ev.corner_sigma_uv_px.push_back(sigma_uv);
    ev.corners_found.push_back(found);
    ev.corners_visible.push_back(visible);
    sigma_all += sq;
    sigma_n += found;
    // CRLB per point set for the measured corner noise, trial-averaged: each corner with the
    // second moment of its own errors (a back corner can be twice as noisy as a front one; pooled
    // over all the corners, a set of the noisier ones would get too low a bound). A corner found
    // fewer than 8 times takes the pooled per-axis noise.
    std::vector<Eigen::Matrix2d> corner_cov(corner_m2.size());
    for (size_t i = 0; i < corner_m2.size(); ++i)
      corner_cov[i] = corner_n[i] >= 8 ? Eigen::Matrix2d(corner_m2[i] / double(corner_n[i]))
                                       : Eigen::Matrix2d(sigma_uv.cwiseAbs2().asDiagonal());
    for (const auto& set : ev.truth.point_set_order) {
      std::vector<int> idx;
      for (const auto& m : methods)
        if (m.point_set == set) idx = m.points;
      std::vector<Eigen::Vector3d> pts;
      std::vector<Eigen::Matrix2d> covs;
      for (int i : idx) pts.push_back(gripper[size_t(i)]), covs.push_back(corner_cov[size_t(i)]);
      Eigen::Vector3d var = Eigen::Vector3d::Zero();
      int n = 0;
      for (const auto& tr : trials) {
        const auto cov = crlb_tcp_covariance(s.camera, tr.truth, pts, covs);
        if (cov) var += cov->diagonal(), ++n;
      }
      if (n) cr.crlb_m[set] = crp.crlb_m[set] = (var / n).cwiseSqrt();
    }
    cr.mean_tcp_displacement_m /= double(cr.trials);
    cr.mean_angle_rad /= double(cr.trials);
    crp.mean_tcp_displacement_m = cr.mean_tcp_displacement_m;
    crp.mean_angle_rad = cr.mean_angle_rad;
    for (const auto& m : methods) {
      cr.methods[m.name] = acc[m.name].stats();
      crp.methods[m.name] = accp[m.name].stats();
    }

    // Targets: the paper's cells at two decimals, or 1.3x the CRLB where the
    // paper's cell is below what the measured noise allows.
    CaseTargets tg;
    const double emax = expected_max_abs_normal(cr.trials);
    for (const auto& [name, paper] : dc.paper) {
      const auto it = cr.methods.find(name);
      if (it == cr.methods.end()) continue;
      std::string set = name.substr(0, name.find('-'));
      const auto b = cr.crlb_m.find(set);
      nlohmann::json cells = nlohmann::json::array();
      for (int kind = 0; kind < 2; ++kind) {
        for (int a = 0; a < 3; ++a) {
          const double ours = (kind == 0 ? it->second.mean_abs(a) : it->second.max_abs(a)) * 1e3;
          const double theirs = kind == 0 ? paper.mean_mm(a) : paper.max_mm(a);
          const double bound =
              b == cr.crlb_m.end() ? 0.0 : b->second(a) * 1e3 * (kind == 0 ? std::sqrt(2.0 / M_PI) : emax);
          const bool by_bound = theirs + 0.005 < bound;
          const double limit = by_bound ? 1.3 * bound : theirs + 0.005;
          const bool met = it->second.failures == 0 && ours < limit;
          tg.all_met &= met;
          cells.push_back({{"stat", kind == 0 ? "mean" : "max"}, {"axis", std::string(1, char('x' + a))},
                           {"ours_mm", ours}, {"paper_mm", theirs}, {"crlb_mm", bound},
                           {"target", by_bound ? "1.3x CRLB" : "paper"}, {"limit_mm", limit}, {"met", met}});
        }
      }
      tg.cells[name] = cells;
    }
    if (cr.methods.count("4P-I") && cr.crlb_m.count("4P")) {
      const Eigen::Vector3d rms = cr.methods["4P-I"].rms, bound = cr.crlb_m["4P"];
      for (int a = 0; a < 3; ++a) tg.iterated_4p_within_crlb &= rms(a) <= 1.3 * bound(a);
    }
    ev.targets.push_back(tg);
    ev.truth.cases.push_back(std::move(cr));
    ev.paper_reference.cases.push_back(std::move(crp));
  }
  ev.truth.corner_sigma_px = ev.paper_reference.corner_sigma_px =
      sigma_n ? std::sqrt(sigma_all / (2.0 * sigma_n)) : s.corner_sigma_px;
  return ev;
}

nlohmann::json to_json(const ImageEvaluation& e) {
  nlohmann::json j = selfview::to_json(e.truth);
  const nlohmann::json ref = selfview::to_json(e.paper_reference);
  j["filter_frames"] = e.filter_frames;
  j["supersamples"] = e.supersamples;
  j["offline"] = {{"tcp_error_mm",
                   {e.offline_tcp_error_m.x() * 1e3, e.offline_tcp_error_m.y() * 1e3, e.offline_tcp_error_m.z() * 1e3}},
                  {"method", "calibrate_hand_eye (joint estimate) on one rendered PCC image, "
                             "camera model as calibrated"}};
  for (size_t i = 0; i < j["cases"].size(); ++i) {
    j["cases"][i]["against_paper_reference"] = ref["cases"][i]["methods"];
    j["cases"][i]["corner_noise"] = {{"sigma_px", e.corner_sigma_px[i]},
                                     {"sigma_uv_px", {e.corner_sigma_uv_px[i].x(), e.corner_sigma_uv_px[i].y()}},
                                     {"found", e.corners_found[i]},
                                     {"visible", e.corners_visible[i]}};
    j["cases"][i]["targets"] = {{"cells", e.targets[i].cells},
                                {"all_met", e.targets[i].all_met},
                                {"iterated_4p_within_1_3_crlb", e.targets[i].iterated_4p_within_crlb}};
  }
  return j;
}

std::string format_table(const ImageEvaluation& e) {
  std::ostringstream o;
  o << selfview::format_table(e.truth);
  char line[256];
  std::snprintf(line, sizeof line, "\noff-line PCC TCP error [%.4f %.4f %.4f] mm; filtered methods over %d frames\n",
                e.offline_tcp_error_m.x() * 1e3, e.offline_tcp_error_m.y() * 1e3, e.offline_tcp_error_m.z() * 1e3,
                e.filter_frames);
  o << line;
  for (size_t i = 0; i < e.truth.cases.size(); ++i) {
    const CaseReport& c = e.paper_reference.cases[i];
    std::snprintf(line, sizeof line, "\n%s against the paper's reference (PCC on the disturbed camera); corner noise (u, v) %.3f %.3f px\n",
                  c.name.c_str(), e.corner_sigma_uv_px[i].x(), e.corner_sigma_uv_px[i].y());
    o << line;
    for (const auto& name : e.paper_reference.method_order) {
      const AxisStats& s = c.methods.at(name);
      std::snprintf(line, sizeof line, "  %-10s %6.3f %6.3f %6.3f   %6.3f %6.3f %6.3f\n", name.c_str(),
                    s.mean_abs.x() * 1e3, s.mean_abs.y() * 1e3, s.mean_abs.z() * 1e3, s.max_abs.x() * 1e3,
                    s.max_abs.y() * 1e3, s.max_abs.z() * 1e3);
      o << line;
    }
    o << "  targets: " << (e.targets[i].all_met ? "all met" : "NOT all met") << "; 4P-I within 1.3x CRLB: "
      << (e.targets[i].iterated_4p_within_crlb ? "yes" : "no") << "\n";
    for (const auto& [name, cells] : e.targets[i].cells.items())
      for (const auto& c2 : cells)
        if (!c2["met"].get<bool>()) {
          std::snprintf(line, sizeof line, "    missed: %s %s %s ours %.4f limit %.4f (%s)\n", name.c_str(),
                        c2["stat"].get<std::string>().c_str(), c2["axis"].get<std::string>().c_str(),
                        c2["ours_mm"].get<double>(), c2["limit_mm"].get<double>(),
                        c2["target"].get<std::string>().c_str());
          o << line;
        }
  }
  return o.str();
}

int run_evaluate_images(const Scenario& s, const ImageEvaluationOptions& o, const std::string& json_out,
                        bool quiet) {
  const ImageEvaluation e = evaluate_images(s, o);
  if (!json_out.empty()) write_file_atomic(json_out, to_json(e).dump(2) + "\n");
  if (!quiet) std::cout << format_table(e);
  return 0;
}

}  // namespace selfview::online

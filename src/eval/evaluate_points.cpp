#include "selfview/eval/evaluate_points.h"

#include <cmath>
#include <cstdio>
#include <random>
#include <sstream>

#include "selfview/differential.h"
#include "selfview/lie.h"

namespace selfview {

std::vector<MethodSpec> default_methods(const Scenario& s) {
  const std::vector<int> inner = s.inner_indices();
  const std::vector<int> outer = s.outer_indices();
  std::vector<std::pair<std::string, std::vector<int>>> sets;
  if (inner.size() == 4) {
    sets.push_back({"3P", {inner[0], inner[1], inner[2]}});
    sets.push_back({"4P", inner});
    if (!outer.empty()) {
      std::vector<int> five = inner;
      five.push_back(outer[0]);
      sets.push_back({"5P", five});
    }
  }
  std::vector<int> all(s.gripper_points.size());
  for (size_t i = 0; i < all.size(); ++i) all[i] = int(i);
  const std::string all_name = std::to_string(all.size()) + "P";
  bool have_all = false;
  for (const auto& st : sets) have_all |= st.first == all_name;
  if (!have_all) sets.push_back({all_name, all});

  std::vector<MethodSpec> methods;
  for (const auto& [set, idx] : sets) {
    if (idx.size() > 5) continue;  // the paper's update methods use 3 to 5 points
    methods.push_back({set + "-U", set, idx, MethodSpec::Rule::kPaper});
  }
  for (const auto& [set, idx] : sets) {
    if (idx.size() > 5) continue;
    methods.push_back({set + "-E", set, idx, MethodSpec::Rule::kExact});
  }
  for (const auto& [set, idx] : sets) {
    if (set == "3P") continue;  // 3 points: the linear system is square, nothing to iterate over
    methods.push_back({set + "-I", set, idx, MethodSpec::Rule::kIterated});
  }
  return methods;
}

namespace {

template <typename T>
std::vector<T> pick(const std::vector<T>& v, const std::vector<int>& idx) {
  std::vector<T> out;
  out.reserve(idx.size());
  for (int i : idx) out.push_back(v[size_t(i)]);
  return out;
}

}  // namespace

EvaluationReport evaluate_points(const Scenario& s, const EvaluationOptions& options) {
  EvaluationReport report;
  report.scenario = s.name;
  report.corner_sigma_px = options.corner_sigma_px.value_or(s.corner_sigma_px);
  report.seed = options.seed.value_or(s.seed);
  const double sigma = report.corner_sigma_px;

  const std::vector<MethodSpec> methods = default_methods(s);
  for (const auto& m : methods) report.method_order.push_back(m.name);
  std::vector<std::pair<std::string, std::vector<int>>> sets;
  for (const auto& m : methods) {
    bool seen = false;
    for (const auto& st : sets) seen |= st.first == m.point_set;
    if (!seen) sets.push_back({m.point_set, m.points});
  }
  for (const auto& st : sets) report.point_set_order.push_back(st.first);

  std::vector<Eigen::Vector3d> gripper;
  for (const auto& g : s.gripper_points) gripper.push_back(g.in_gripper);
  const Eigen::Isometry3d cam_from_gripper = s.mount.cam_from_gripper();
  std::vector<Eigen::Vector3d> in_cam;  // eq 15, precalculated off-line
  for (const auto& g : gripper) in_cam.push_back(cam_from_gripper * g);
  const Eigen::Vector3d tcp = cam_from_gripper.translation();

  for (size_t ci = 0; ci < s.cases.size(); ++ci) {
    const DisturbanceCase& dc = s.cases[ci];
    CaseReport cr;
    cr.name = dc.name;
    cr.description = dc.description;
    cr.paper = dc.paper;
    cr.trials = options.trials.value_or(dc.trials);
    std::seed_seq seq{std::uint64_t(report.seed), std::uint64_t(ci)};
    std::mt19937_64 rng(seq);
    std::normal_distribution<double> n01(0.0, 1.0);

    std::map<std::string, AxisAccumulator> acc;
    std::map<std::string, Eigen::Vector3d> crlb_var;
    for (const auto& st : sets) crlb_var[st.first].setZero();
    std::map<std::string, int> crlb_count;

    for (int trial = 0; trial < cr.trials; ++trial) {
      // Draw this trial's disturbance.
      const DisturbanceDraw draw = draw_disturbance(dc, tcp, rng);
      const double angle = draw.angle_rad;
      const Eigen::Isometry3d cam_new_from_cam =
          disturbance_cam_new_from_cam(draw.axis_in_cam, dc.pivot_in_cam, angle);
      const Eigen::Isometry3d truth = cam_new_from_cam * cam_from_gripper;
      const Eigen::Vector3d tcp_true = truth.translation();
      cr.mean_tcp_displacement_m += tcp_true - tcp;
      cr.mean_angle_rad += std::abs(angle);

      // The noisy on-line observation of every point.
      std::vector<Eigen::Vector2d> observed;
      for (const auto& g : gripper) {
        const auto px = project(s.camera, truth * g);
        if (!px || !s.camera.in_image(*px))
          throw ScenarioError(s.file + ": case '" + dc.name +
                              "': a gripper point leaves the image; reduce the disturbance");
        observed.push_back(*px + sigma * Eigen::Vector2d(n01(rng), n01(rng)));
      }

      for (const auto& m : methods) {
        const auto pts = pick(in_cam, m.points);
        const auto obs = pick(observed, m.points);
        std::optional<Eigen::Vector3d> tcp_est;
        if (m.rule == MethodSpec::Rule::kIterated) {
          IterationOptions io;
          io.sigma_px = sigma;
          const MotionEstimate e = refine_motion(s.camera, pts, obs, io);
          if (e.ok()) tcp_est = (e.cam_new_from_cam * cam_from_gripper).translation();
        } else {
          const MotionEstimate e = solve_differential_motion(s.camera, pts, obs);
          if (e.ok()) {
            tcp_est = m.rule == MethodSpec::Rule::kPaper
                          ? Eigen::Vector3d(
                                update_first_order(e.xi, cam_from_gripper.matrix()).block<3, 1>(0, 3))
                          : update_exact(e.xi, cam_from_gripper).translation();
          }
        }
        if (tcp_est) acc[m.name].add(*tcp_est - tcp_true);
        else acc[m.name].add_failure();
      }
      for (const auto& [set, idx] : sets) {
        const auto cov = crlb_tcp_covariance(s.camera, truth, pick(gripper, idx), sigma);
        if (cov) {
          crlb_var[set] += cov->diagonal();
          ++crlb_count[set];
        }
      }
    }
    cr.mean_tcp_displacement_m /= double(cr.trials);
    cr.mean_angle_rad /= double(cr.trials);
    for (const auto& m : methods) cr.methods[m.name] = acc[m.name].stats();
    for (const auto& st : sets)
      if (crlb_count[st.first] > 0)
        cr.crlb_m[st.first] = (crlb_var[st.first] / crlb_count[st.first]).cwiseSqrt();
    report.cases.push_back(std::move(cr));
  }
  return report;
}

namespace {
nlohmann::json mm(const Eigen::Vector3d& v_m) {
  return nlohmann::json::array({v_m.x() * 1e3, v_m.y() * 1e3, v_m.z() * 1e3});
}
}  // namespace

nlohmann::json to_json(const EvaluationReport& r) {
  nlohmann::json j;
  j["scenario"] = r.scenario;
  j["mode"] = r.mode;
  j["corner_sigma_px"] = r.corner_sigma_px;
  j["seed"] = r.seed;
  j["cases"] = nlohmann::json::array();
  for (const auto& c : r.cases) {
    nlohmann::json jc;
    jc["name"] = c.name;
    jc["trials"] = c.trials;
    jc["tcp_displacement_mm"] = mm(c.mean_tcp_displacement_m);
    jc["mean_angle_deg"] = c.mean_angle_rad * 180.0 / M_PI;
    jc["methods"] = nlohmann::json::object();
    for (const auto& name : r.method_order) {
      const AxisStats& s = c.methods.at(name);
      jc["methods"][name] = {{"mean_mm", mm(s.mean_abs)}, {"max_mm", mm(s.max_abs)},
                             {"rms_mm", mm(s.rms)},       {"trials", s.count},
                             {"failures", s.failures}};
    }
    jc["crlb_mm"] = nlohmann::json::object();
    for (const auto& [set, v] : c.crlb_m) jc["crlb_mm"][set] = mm(v);
    if (!c.paper.empty()) {
      jc["paper"] = nlohmann::json::object();
      for (const auto& [name, f] : c.paper)
        jc["paper"][name] = {{"mean_mm", {f.mean_mm.x(), f.mean_mm.y(), f.mean_mm.z()}},
                             {"max_mm", {f.max_mm.x(), f.max_mm.y(), f.max_mm.z()}}};
    }
    j["cases"].push_back(jc);
  }
  return j;
}

std::string format_table(const EvaluationReport& r) {
  std::ostringstream o;
  char line[256];
  auto row = [&](const std::string& label, const Eigen::Vector3d& mean, const Eigen::Vector3d& max,
                 const Eigen::Vector3d* rms, const char* note) {
    std::snprintf(line, sizeof line, "  %-10s %6.3f %6.3f %6.3f   %6.3f %6.3f %6.3f", label.c_str(),
                  mean.x(), mean.y(), mean.z(), max.x(), max.y(), max.z());
    o << line;
    if (rms) {
      std::snprintf(line, sizeof line, "   %6.3f %6.3f %6.3f", rms->x(), rms->y(), rms->z());
      o << line;
    }
    o << note << "\n";
  };
  o << "scenario " << r.scenario << " (" << r.mode << " mode), corner noise " << r.corner_sigma_px
    << " px, seed " << r.seed << "\n";
  for (const auto& c : r.cases) {
    const Eigen::Vector3d d = c.mean_tcp_displacement_m * 1e3;
    std::snprintf(line, sizeof line,
                  "\n%s: %d trials, mean TCP displacement [%.2f %.2f %.2f] mm, mean turn %.2f deg\n",
                  c.name.c_str(), c.trials, d.x(), d.y(), d.z(), c.mean_angle_rad * 180.0 / M_PI);
    o << line;
    o << "  TCP error (mm)   mean c_x   c_y    c_z      max c_x   c_y    c_z      rms c_x   c_y    "
         "c_z\n";
    for (const auto& name : r.method_order) {
      const AxisStats& s = c.methods.at(name);
      const Eigen::Vector3d mean = s.mean_abs * 1e3, max = s.max_abs * 1e3, rms = s.rms * 1e3;
      std::string note;
      if (s.failures > 0) note = "   (" + std::to_string(s.failures) + " failed)";
      row(name, mean, max, &rms, note.c_str());
      const auto p = c.paper.find(name);
      if (p != c.paper.end()) row("  paper", p->second.mean_mm, p->second.max_mm, nullptr, "");
    }
    for (const auto& set : r.point_set_order) {
      const auto it = c.crlb_m.find(set);
      if (it == c.crlb_m.end()) continue;
      const Eigen::Vector3d b = it->second * 1e3;
      std::snprintf(line, sizeof line, "  CRLB %-5s %52s %6.3f %6.3f %6.3f  (std)\n", set.c_str(), "",
                    b.x(), b.y(), b.z());
      o << line;
    }
  }
  return o.str();
}

}  // namespace selfview

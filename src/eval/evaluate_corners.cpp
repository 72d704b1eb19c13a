#include "selfview/eval/evaluate_corners.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <limits>
#include <optional>
#include <random>
#include <sstream>
#include <stdexcept>

#include "selfview/detect/corners.h"
#include "selfview/detect/plate.h"
#include "selfview/eval/crb.h"
#include "selfview/sim/imaging.h"
#include "selfview/sim/self_viewing.h"

namespace selfview::detect {

namespace {

enum class Prediction { kTrue, kStale, kAcquire };

/// Bilinear sample of a CV_32F image at a pixel position (pixel (0,0) the
/// centre of the top-left pixel); nullopt outside.
std::optional<double> sample(const cv::Mat& m, const Eigen::Vector2d& p) {
  const double x = p.x(), y = p.y();
  if (!(x >= 0.0 && y >= 0.0 && x <= m.cols - 1.0 && y <= m.rows - 1.0)) return std::nullopt;
  const int u = std::min(int(x), m.cols - 2), v = std::min(int(y), m.rows - 2);
  const double a = x - u, b = y - v;
  return (1 - b) * ((1 - a) * m.at<float>(v, u) + a * m.at<float>(v, u + 1)) +
         b * ((1 - a) * m.at<float>(v + 1, u) + a * m.at<float>(v + 1, u + 1));
}

/// The step across an edge at p (unit normal n) in the expected image: its
/// height between the two plateaus `reach` px either side, and the mean noise
/// variance there.
struct Step {
  double contrast = 0.0, noise_var = 0.0;
};
std::optional<Step> step_at(const cv::Mat& expected, const Imaging& im, const Eigen::Vector2d& p,
                            const Eigen::Vector2d& n, double reach_in, double reach_out) {
  const auto lo = sample(expected, p - reach_in * n), hi = sample(expected, p + reach_out * n);
  if (!lo || !hi) return std::nullopt;
  return Step{std::abs(*hi - *lo), 0.5 * (sim::noise_variance(im, *lo) + sim::noise_variance(im, *hi))};
}

/// How far from an edge its blurred step has reached its plateaus: 3 PSF
/// sigmas, half a motion blur, and 1.5 px for the pixel and the sampling.
double plateau_px(const Imaging& im) { return 3.0 * im.psf_sigma_px + 0.5 * im.motion_blur_px + 1.5; }

/// J (eval::line_spread_energy) of the scenario's blur across an edge, by
/// the edge normal's direction at every degree, each computed when first
/// asked for (J changes smoothly with the direction; a direct call costs a
/// quarter millisecond, and a plate view asks for thousands). One per thread:
/// a lookup may fill it.
class SpreadTable {
 public:
  /// `im` must be the scenario's imaging (with the PSF that the renderer
  /// applies), not the simulator's exposure() (without it).
  explicit SpreadTable(const Imaging& im) {
    blur_.psf_sigma_px = im.psf_sigma_px;
    blur_.motion_px = im.motion_blur_px;
    blur_.motion_dir =
        Eigen::Vector2d(std::cos(im.motion_blur_angle_rad), std::sin(im.motion_blur_angle_rad));
    j_.fill(-1.0);
  }
  double operator()(const Eigen::Vector2d& normal) const {
    double deg = std::atan2(normal.y(), normal.x()) * 180.0 / M_PI;  // the blur is symmetric: mod 180
    deg = std::fmod(deg + 360.0, 180.0);
    const size_t d = size_t(std::lround(deg)) % 180;
    if (j_[d] < 0.0) {
      eval::EdgeBlur b = blur_;
      b.normal = Eigen::Vector2d(std::cos(double(d) * M_PI / 180.0), std::sin(double(d) * M_PI / 180.0));
      j_[d] = eval::line_spread_energy(b);
    }
    return j_[d];
  }

 private:
  eval::EdgeBlur blur_;
  mutable std::array<double, 180> j_{};
};

/// The evidence (eval/crb.h) of a fingertip corner's two edges in this frame,
/// for its Cramér-Rao bound: each edge as the true pose images it (from the
/// corner to the edge's end or the image border), with the mean information
/// of its step in the expected image. nullopt when an edge shows no step.
std::optional<std::array<eval::EdgeEvidence, 2>> corner_evidence(const Scenario& s, const SpreadTable& spread,
                                                                 const cv::Mat& expected, const CornerModel& m,
                                                                 const Eigen::Isometry3d& cam_from_gripper) {
  const Imaging& im = s.imaging;
  const CameraModel& cam = s.camera;
  const Eigen::Vector3d corner_in_cam = cam_from_gripper * m.in_gripper;
  const auto c = project(cam, corner_in_cam);
  if (!c) return std::nullopt;
  std::array<eval::EdgeEvidence, 2> ev;
  for (int e = 0; e < 2; ++e) {
    const Eigen::Vector3d dir_in_cam = cam_from_gripper.linear() * m.edge_dir[e];
    // The edge in the image, 1 mm steps, up to its end or the border.
    Eigen::Vector2d end = *c;
    const int steps = std::max(1, int(std::ceil(m.edge_len_m[e] / 0.001)));
    for (int i = 1; i <= steps; ++i) {
      const auto q = project(cam, corner_in_cam + (m.edge_len_m[e] * i / steps) * dir_in_cam);
      if (!q || !cam.in_image(*q)) break;
      end = *q;
    }
    const double len = (end - *c).norm();
    if (!(len > 1.0)) return std::nullopt;
    const Eigen::Vector2d d = (end - *c) / len, n(-d.y(), d.x());
    const double reach = plateau_px(im);
    double k_sum = 0.0, v = 0.0;
    int used = 0;
    const double J = spread(n);
    for (double f : {0.2, 0.35, 0.5, 0.65, 0.8}) {
      const auto st = step_at(expected, im, *c + f * len * d, n, reach, reach);
      if (!st || !(st->noise_var > 0.0)) continue;
      k_sum += st->contrast * st->contrast * J / st->noise_var;
      v += st->noise_var;
      ++used;
    }
    if (used == 0) return std::nullopt;
    ev[e].dir = d;
    ev[e].t0_px = 0.0, ev[e].t1_px = len;
    ev[e].spread_energy = J;
    // The mean information per pixel along the edge, as a contrast and a noise that give it.
    ev[e].noise_var_grey2 = v / used;
    ev[e].contrast_grey = std::sqrt(k_sum / used * ev[e].noise_var_grey2 / J);
  }
  return ev;
}

/// The bound on a disc's image centre from its rim as the shot images it:
/// 72 points round the printed radius on the plate's surface, each with the
/// step of the expected image there (inside, no deeper than 0.6 of the
/// local radius: a small blurred disc has no inner plateau, and its contrast
/// is then under-read, the bound over-stated).
eval::PointBound disc_crb(const Scenario& s, const SpreadTable& spread, const cv::Mat& expected,
                          const sim::Plane& plate, int col, int row) {
  const Imaging& im = s.imaging;
  const CameraModel& cam = s.camera;
  const double x0 = col * s.plate.pitch_m, y0 = row * s.plate.pitch_m, r = plate.material.disc_radius;
  constexpr int kN = 72;
  std::vector<Eigen::Vector2d> rim;
  for (int i = 0; i < kN; ++i) {
    const double a = 2.0 * M_PI * i / kN;
    const auto q = project(cam, plate.surface_point(x0 + r * std::cos(a), y0 + r * std::sin(a)));
    if (!q) return {};
    rim.push_back(*q);
  }
  const auto centre = project(cam, plate.surface_point(x0, y0));
  if (!centre) return {};
  std::vector<eval::RimSample> samples;
  const double reach = plateau_px(im);
  for (int i = 0; i < kN; ++i) {
    const Eigen::Vector2d t = rim[size_t((i + 1) % kN)] - rim[size_t((i + kN - 1) % kN)];
    Eigen::Vector2d n(t.y(), -t.x());
    n.normalize();
    if (n.dot(rim[size_t(i)] - *centre) < 0.0) n = -n;  // outward
    const double inside = std::min(reach, 0.6 * (rim[size_t(i)] - *centre).norm());
    const auto st = step_at(expected, im, rim[size_t(i)], n, inside, reach);
    if (!st || !(st->noise_var > 0.0)) continue;
    const double J = spread(n);
    samples.push_back({n, 0.5 * t.norm(), st->contrast * st->contrast * J / st->noise_var});
  }
  return eval::disc_centre_bound(samples);
}

CornerStats run(const Scenario& s, const std::string& label, bool online, Prediction pred, int frames,
                std::uint64_t seed, const CornerEvaluationOptions& o) {
  const sim::SelfViewSimulator sim(s, sim::evaluation_render_options(o.supersamples));
  std::mt19937_64 rng(seed);
  CornerStats st;
  st.label = label;
  double sq = 0.0, crb2 = 0.0, span2 = 0.0, round2 = 0.0;
  const SpreadTable spread(s.imaging);
  // Per corner (scenario order, as the models and the truth): the sum and count of its errors.
  std::vector<Eigen::Vector2d> err_sum(s.gripper_points.size(), Eigen::Vector2d::Zero());
  std::vector<int> err_n(s.gripper_points.size(), 0);
  const Eigen::Isometry3d nominal = s.mount.cam_from_gripper();
  // The extractor as each path runs it: the on-line tracking's defaults, or the off-line PCC image's.
  CornerOptions co = online ? CornerOptions{} : offline_corner_options();
  co.pixel_fit_half_px = o.pixel_fit_half_px;
  co.gamma = s.imaging.gamma;  // the camera's, as a user sets it (corner_gamma, calibrate-hand-eye --gamma)
  for (int i = 0; i < frames; ++i) {
    const auto d = sim.draw_disturbance(size_t(i) % s.cases.size(), rng);
    const sim::Shot shot = online ? sim.online_shot(rng(), d) : sim.random_pcc_shot(rng, d);
    cv::Mat expected;
    const sim::Frame f = sim.render(shot, nullptr, &expected);
    const Eigen::Isometry3d p = pred == Prediction::kTrue ? shot.cam_from_gripper : nominal;
    const auto models = corner_models(s, p);
    const auto true_models = pred == Prediction::kTrue ? models : corner_models(s, shot.cam_from_gripper);
    // A PCC view: the extractor is told the plate the fingertips stand on (ContactPlate), as
    // calibrate-hand-eye tells it the plate's detected pose; here its true pose.
    std::optional<ContactPlate> contact;
    if (shot.has_plate)
      contact = ContactPlate{shot.cam_from_plate, s.plate.cols, s.plate.rows, s.plate.pitch_m,
                             0.5 * s.plate.disc_diameter_m};
    const ContactPlate* on_plate = contact ? &*contact : nullptr;
    const auto obs = pred == Prediction::kAcquire ? acquire_corners(f.image, s.camera, models, p, co, on_plate)
                                                  : extract_corners(f.image, s.camera, models, p, co, on_plate);
    ++st.frames;
    for (size_t k = 0; k < obs.size(); ++k) {
      const sim::CornerTruth& t = f.truth.corners[k];
      st.truth_visible += t.visible;
      if (!obs[k].visible) continue;
      if (!t.visible) {
        ++st.invented;
        continue;
      }
      if (s.fingers.edge_radius_m > 0.0) {
        // The offset the extractor corrects: where the rounded edges' lines meet, from the sharp corner.
        const auto q = edge_line_corner_px(s.camera, true_models[k], shot.cam_from_gripper);
        if (!q) throw std::logic_error("corner evaluation: no edge-line corner for visible corner '" + t.name + "'");
        round2 += (*q - t.px).squaredNorm();
      }
      const double e = (obs[k].px - t.px).norm();
      sq += e * e;
      st.worst_px = std::max(st.worst_px, e);
      ++st.found;
      err_sum[k] += obs[k].px - t.px;
      ++err_n[k];
      // The bound of the whole edges, and of the stretch of each that the extractor scans
      // (CornerQuality::span_px, px from the corner).
      if (auto ev = corner_evidence(s, spread, expected, true_models[k], shot.cam_from_gripper)) {
        crb2 += std::pow(eval::corner_bound((*ev)[0], (*ev)[1]).rms_px, 2);
        for (int q = 0; q < 2; ++q) {
          eval::EdgeEvidence& edge = (*ev)[size_t(q)];
          const double len = edge.t1_px;
          edge.t0_px = std::min(obs[k].quality.span_px[q][0], len);
          edge.t1_px = std::min(obs[k].quality.span_px[q][1], len);
        }
        span2 += std::pow(eval::corner_bound((*ev)[0], (*ev)[1]).rms_px, 2);
      } else {
        crb2 = span2 = std::numeric_limits<double>::infinity();
      }
    }
  }
  st.rms_px = st.found ? std::sqrt(sq / st.found) : 0.0;
  st.crb_px = st.found ? std::sqrt(crb2 / st.found) : 0.0;
  st.span_crb_px = st.found ? std::sqrt(span2 / st.found) : 0.0;
  st.rounding_px = st.found ? std::sqrt(round2 / st.found) : 0.0;
  double b2 = 0.0;
  for (size_t k = 0; k < err_sum.size(); ++k)
    if (err_n[k] > 0) b2 += err_sum[k].squaredNorm() / err_n[k];  // n_k |mean_k|^2
  st.bias_px = st.found ? std::sqrt(b2 / st.found) : 0.0;
  return st;
}

CornerStats run_discs(const Scenario& s, const std::string& label, bool pcc, int frames, std::uint64_t seed,
                      int supersamples) {
  const sim::SelfViewSimulator sim(s, sim::evaluation_render_options(supersamples));
  std::mt19937_64 rng(seed);
  char spec[128];
  std::snprintf(spec, sizeof spec, "circles:%dx%d:%.17g:%.17g", s.plate.cols, s.plate.rows, s.plate.pitch_m,
                s.plate.disc_diameter_m);
  const PlatePattern pattern = PlatePattern::parse(spec);
  CornerStats st;
  st.label = label;
  double sq = 0.0, crb2 = 0.0;
  const SpreadTable spread(s.imaging);
  for (int i = 0; i < frames; ++i) {
    const sim::Shot shot = pcc ? sim.random_pcc_shot(rng, sim.draw_disturbance(size_t(i) % s.cases.size(), rng))
                               : sim.random_plate_shot(rng);
    cv::Mat expected;
    const sim::Frame f = sim.render(shot, nullptr, &expected);
    const sim::Scene scene = sim.scene(shot);
    const sim::Plane& plate = scene.planes[0];
    const PlateDetection d = detect_plate(f.image, pattern, PlateDetectOptions{}, &s.camera);
    ++st.frames;
    for (const sim::DiscTruth& t : f.truth.discs) st.truth_visible += t.whole;
    for (const PlatePoint& p : d.points) {
      // The truth disc this detection is of: the nearest projected centre.
      const sim::DiscTruth* best = nullptr;
      for (const sim::DiscTruth& t : f.truth.discs)
        if (!best || (t.px - p.px).squaredNorm() < (best->px - p.px).squaredNorm()) best = &t;
      if (!best || !best->visible) {
        ++st.invented;
        continue;
      }
      const double e = (p.px - best->px).norm();
      sq += e * e;
      st.worst_px = std::max(st.worst_px, e);
      ++(best->whole ? st.found : st.marginal);
      crb2 += std::pow(disc_crb(s, spread, expected, plate, best->col, best->row).rms_px, 2);
    }
  }
  const int measured = st.found + st.marginal;
  st.rms_px = measured ? std::sqrt(sq / measured) : 0.0;
  st.crb_px = measured ? std::sqrt(crb2 / measured) : 0.0;
  return st;
}

/// The scenario under more blur (PSF sigmas), then under more read noise,
/// each with its row label.
std::vector<std::pair<std::string, Scenario>> imaging_variants(const Scenario& s, const std::string& prefix,
                                                               std::initializer_list<double> psf_px,
                                                               std::initializer_list<double> read_noise) {
  std::vector<std::pair<std::string, Scenario>> out;
  char label[96];
  for (double sigma : psf_px) {
    std::snprintf(label, sizeof label, "%s, PSF %.1f px", prefix.c_str(), sigma);
    out.emplace_back(label, s);
    out.back().second.imaging.psf_sigma_px = sigma;
  }
  for (double read : read_noise) {
    std::snprintf(label, sizeof label, "%s, read noise %.0f", prefix.c_str(), read);
    out.emplace_back(label, s);
    out.back().second.imaging.read_noise_grey = read;
  }
  return out;
}

/// The scenario under each harsh effect of real prints and cameras
/// (config/scenarios/README.md), labelled.
/// With `print`, the print's own effects (marks, bend, ink) too, which only a view of the plate shows.
std::vector<std::pair<std::string, Scenario>> harsh_variants(const Scenario& s, const std::string& prefix,
                                                             bool print = true) {
  std::vector<std::pair<std::string, Scenario>> out;
  auto add = [&](const std::string& what, auto&& change) {
    out.emplace_back(prefix + ", " + what, s);
    change(&out.back().second);
  };
  auto add_print = [&](const std::string& what, auto&& change) {
    if (print) add(what, change);
  };
  add("light 3:1", [](Scenario* v) { v->imaging.illumination_ratio = 3.0, v->imaging.illumination_angle_rad = 0.4; });
  add("shadow 3:1", [](Scenario* v) {
    v->imaging.shadow_depth = 2.0 / 3.0, v->imaging.shadow_width_px = 150.0, v->imaging.shadow_angle_rad = 2.0;
  });
  add_print("digits", [](Scenario* v) { v->scene.plate_marks = "digits"; });
  add_print("digits+lines", [](Scenario* v) { v->scene.plate_marks = "both"; });
  add_print("bent 1 mm", [](Scenario* v) { v->scene.plate_bend_m = 0.001; });
  add_print("ink +3%", [](Scenario* v) { v->scene.ink_bleed = 0.03; });
  add_print("ink -3%", [](Scenario* v) { v->scene.ink_bleed = -0.03; });
  add("gamma 2.2 + AE", [](Scenario* v) { v->imaging.gamma = 2.2, v->imaging.auto_exposure_grey = 100.0; });
  add("JPEG q60", [](Scenario* v) { v->imaging.jpeg_quality = 60; });
  add("JPEG q90", [](Scenario* v) { v->imaging.jpeg_quality = 90; });
  add("defocus 2 px", [](Scenario* v) { v->imaging.psf_sigma_px = 2.0; });
  add("motion 3 px", [](Scenario* v) { v->imaging.motion_blur_px = 3.0, v->imaging.motion_blur_angle_rad = 0.7; });
  return out;
}

/// The fingers as machined parts: edges rounded to 0.2 and 0.5 mm (the extractor is told the radius; the
/// rows' rounding_px is the offset it corrects, between where the rounded edges' lines meet and the
/// sharp corner) and a specular
/// highlight; and fingers of the albedo of what is behind them (the table on-line, the plate in a PCC
/// view), whose edges then show by their shading alone.
std::vector<std::pair<std::string, Scenario>> finger_variants(const Scenario& s, const std::string& prefix,
                                                              bool online) {
  std::vector<std::pair<std::string, Scenario>> out;
  auto add = [&](const std::string& what, auto&& change) {
    out.emplace_back(prefix + ", " + what, s);
    change(&out.back().second);
  };
  add("edges rounded 0.2 mm", [](Scenario* v) { v->fingers.edge_radius_m = 0.0002; });
  add("edges rounded 0.5 mm", [](Scenario* v) { v->fingers.edge_radius_m = 0.0005; });
  add("specular", [](Scenario* v) { v->scene.finger_specular = 0.35, v->scene.finger_shininess = 30.0; });
  add(online ? "finger albedo = table's" : "finger albedo = plate's", [online](Scenario* v) {
    v->scene.finger_albedo = online ? v->scene.table_albedo : v->scene.plate_albedo;
  });
  return out;
}

}  // namespace

std::optional<std::array<eval::EdgeEvidence, 2>>
corner_edge_evidence(const Scenario& s, const cv::Mat& expected_grey, const CornerModel& m,
                     const Eigen::Isometry3d& cam_from_gripper) {
  return corner_evidence(s, SpreadTable(s.imaging), expected_grey, m, cam_from_gripper);
}

eval::PointBound disc_centre_bound_in_image(const Scenario& s, const cv::Mat& expected_grey, const sim::Plane& plate,
                                            int col, int row) {
  return disc_crb(s, SpreadTable(s.imaging), expected_grey, plate, col, row);
}

CornerEvaluation evaluate_corners(const Scenario& s, const CornerEvaluationOptions& o) {
  CornerEvaluation ev;
  ev.supersamples = o.supersamples;
  ev.pixel_fit_half_px = o.pixel_fit_half_px;
  const int n = o.frames;
  ev.rows.push_back(run(s, "on-line, true pose", true, Prediction::kTrue, n, o.seed, o));
  ev.rows.push_back(run(s, "on-line, stale (jump)", true, Prediction::kStale, n, o.seed, o));
  ev.rows.push_back(run(s, "on-line, acquisition", true, Prediction::kAcquire, n, o.seed, o));
  ev.rows.push_back(run(s, "PCC, true pose", false, Prediction::kTrue, n, o.seed + 1, o));
  ev.rows.push_back(run(s, "PCC, acquisition", false, Prediction::kAcquire, n, o.seed + 1, o));
  ev.disc_rows.push_back(run_discs(s, "plate view", false, n, o.seed + 5, o.supersamples));
  ev.disc_rows.push_back(run_discs(s, "PCC view (fingers on it)", true, n, o.seed + 6, o.supersamples));
  if (!o.degradation) return ev;
  for (const auto& [label, v] : imaging_variants(s, "plate view", {1.0, 1.5}, {4.0, 8.0}))
    ev.disc_rows.push_back(run_discs(v, label, false, n, o.seed + 5, o.supersamples));
  for (const auto& [label, v] : harsh_variants(s, "plate view"))
    ev.disc_rows.push_back(run_discs(v, label, false, n, o.seed + 5, o.supersamples));
  int k = 0;
  for (const auto& [label, v] : imaging_variants(s, "on-line", {0.5, 1.0, 1.5}, {4.0, 8.0}))
    ev.rows.push_back(run(v, label, true, Prediction::kTrue, n, o.seed + (k++ < 3 ? 2 : 3), o));
  for (const auto& [label, v] : harsh_variants(s, "on-line", false))
    ev.rows.push_back(run(v, label, true, Prediction::kTrue, n, o.seed + 7, o));
  for (const auto& [label, v] : finger_variants(s, "on-line", true))
    ev.rows.push_back(run(v, label, true, Prediction::kTrue, n, o.seed + 8, o));
  for (const auto& [label, v] : finger_variants(s, "PCC", false))
    ev.rows.push_back(run(v, label, false, Prediction::kTrue, n, o.seed + 9, o));
  {
    // A block standing in front of the inner right back corner, placed from that corner so that it
    // stays between the fingers, 2 mm clear of the inner face, on every gripper: 10 mm wide along x,
    // centred 7 mm inside the inner face; 30 mm tall along z, centred 16 mm back from the tips. Along
    // y (the finger's depth D) it spans 5/8 D, centred D/4 towards the front from the corner: the
    // paper's 10 mm and 4 mm on its 16 mm deep fingers. It hides the back 9/16 of the tip's inner edge
    // on every gripper, and leaves the rest to the inner front corner, which shares that edge.
    // Without an inner right back corner there is no such row.
    const auto corner = std::find_if(s.gripper_points.begin(), s.gripper_points.end(),
                                     [](const GripperPoint& g) { return g.name == "inner_right_back"; });
    if (corner != s.gripper_points.end()) {
      Scenario v = s;
      const double D = s.fingers.depth_m;
      v.scene.object_size_m << 0.01, 0.625 * D, 0.03;
      const double inward = corner->in_gripper.x() > 0.0 ? -1.0 : 1.0;
      const double frontward = corner->in_gripper.y() > 0.0 ? -1.0 : 1.0;
      v.scene.object_centre_in_gripper_m =
          corner->in_gripper + Eigen::Vector3d(inward * 0.007, frontward * 0.25 * D, -0.016);
      ev.rows.push_back(
          run(v, "on-line, a corner occluded", true, Prediction::kTrue, n, o.seed + 4, o));
    }
  }
  {
    // A control, not a harsh effect: the on-line frames of the first row with a plain table behind
    // the fingers (scene.table_texture 0). The bound takes the texture as known; an edge's step fit
    // does not, and a texture gradient within its window moves the edge. The two rows' difference
    // is the texture's share of the error.
    Scenario v = s;
    v.scene.table_texture = 0.0;
    ev.rows.push_back(
        run(v, "on-line, true pose, plain table", true, Prediction::kTrue, n, o.seed, o));
  }
  return ev;
}

namespace {
nlohmann::json finite_or_null(double x) { return std::isfinite(x) ? nlohmann::json(x) : nlohmann::json(nullptr); }
}  // namespace

nlohmann::json to_json(const CornerEvaluation& e) {
  nlohmann::json j = nlohmann::json::array();
  for (const auto& r : e.rows)
    j.push_back({{"label", r.label}, {"frames", r.frames}, {"truth_visible", r.truth_visible}, {"found", r.found},
                 {"invented", r.invented}, {"rms_px", r.rms_px}, {"worst_px", r.worst_px}, {"bias_px", r.bias_px},
                 {"rounding_px", r.rounding_px}, {"crb_px", finite_or_null(r.crb_px)},
                 {"span_crb_px", finite_or_null(r.span_crb_px)}});
  nlohmann::json d = nlohmann::json::array();
  for (const auto& r : e.disc_rows)
    d.push_back({{"label", r.label}, {"frames", r.frames}, {"truth_visible", r.truth_visible}, {"found", r.found},
                 {"invented", r.invented}, {"marginal", r.marginal}, {"rms_px", r.rms_px}, {"worst_px", r.worst_px},
                 {"crb_px", finite_or_null(r.crb_px)}});
  return {{"corners", j},
          {"discs", d},
          {"supersamples", e.supersamples},
          {"pixel_fit_half_px", e.pixel_fit_half_px}};
}

std::string format_table(const CornerEvaluation& e) {
  std::ostringstream o;
  char line[220];
  std::snprintf(line, sizeof line, "%-36s %6s %8s %6s %8s %8s %8s %8s %8s %8s %9s\n", "fingertip corners", "frames",
                "visible", "found", "invented", "rms px", "worst px", "bias px", "CRB px", "rms/CRB", "rms/span");
  o << line;
  auto rows = [&](const std::vector<CornerStats>& rs, bool bias) {
    for (const auto& r : rs) {
      char b[16] = "";
      if (bias) std::snprintf(b, sizeof b, "%.3f", r.bias_px);
      else std::snprintf(b, sizeof b, "%d", r.marginal);
      char span[16] = "";
      if (bias) std::snprintf(span, sizeof span, "%.2f", r.span_crb_px > 0.0 ? r.rms_px / r.span_crb_px : 0.0);
      std::snprintf(line, sizeof line, "%-36s %6d %8d %6d %8d %8.3f %8.3f %8s %8.4f %8.2f %9s\n", r.label.c_str(),
                    r.frames, r.truth_visible, r.found, r.invented, r.rms_px, r.worst_px, b, r.crb_px,
                    r.crb_px > 0.0 ? r.rms_px / r.crb_px : 0.0, span);
      o << line;
    }
  };
  rows(e.rows, true);
  for (const auto& r : e.rows)
    if (r.rounding_px > 0.0) {
      std::snprintf(line, sizeof line, "  %s: the rounded edges' lines meet %.3f px (rms) off the sharp corners\n",
                    r.label.c_str(), r.rounding_px);
      o << line;
    }
  if (!e.disc_rows.empty()) {
    std::snprintf(line, sizeof line, "\n%-36s %6s %8s %6s %8s %8s %8s %8s %8s %8s\n", "disc centres", "frames",
                  "whole", "found", "invented", "rms px", "worst px", "marginal", "CRB px", "rms/CRB");
    o << line;
    rows(e.disc_rows, false);
  }
  return o.str();
}

}  // namespace selfview::detect

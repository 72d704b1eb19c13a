// Fingertip corner extraction on rendered images.
// The accuracy target (rms <= 0.05 px, nothing visible off by more
// than 0.5 px): on-line frames meet it (0.041-0.046 px rms, worst 0.16 px);
// the PCC image meets the worst case (0.19 px) and is at the rms only within
// the seeds' spread (0.049-0.056 px, 8-15% of its corners refused). The
// accuracy tests guard the level measured now (README, "Image front-end",
// `selfview evaluate --mode corners`) so it cannot silently regress.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <random>

#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "selfview/detect/corners.h"
#include "selfview/sim/imaging.h"
#include "selfview/sim/renderer.h"
#include "selfview/sim/self_viewing.h"
#include "paper_scenario.h"
#include "test_files.h"

using namespace selfview;
using namespace selfview::detect;
using namespace selfview::sim;

namespace {
const Scenario& paper() { return selfview::test::paper_scenario(); }

struct Errors {
  double sq = 0.0, worst = 0.0;
  int n = 0, missed = 0, false_visible = 0;
  void add(const CornerObservation& o, const CornerTruth& t) {
    if (o.visible && !t.visible) ++false_visible;
    if (!o.visible) {
      missed += t.visible;
      return;
    }
    const double e = (o.px - t.px).norm();
    sq += e * e;
    worst = std::max(worst, e);
    ++n;
  }
  double rms() const { return n ? std::sqrt(sq / n) : 0.0; }
};

/// `n` seeded on-line frames of s and the corners extracted in each from the true pose (told the
/// camera's gamma).
struct ObservedFrame {
  Frame frame;
  std::vector<CornerObservation> obs;
};
std::vector<ObservedFrame> observe_online_frames(const Scenario& s, int n, std::uint64_t seed) {
  const SelfViewSimulator sim(s);
  std::mt19937_64 rng(seed);
  CornerOptions co;
  co.gamma = s.imaging.gamma;
  std::vector<ObservedFrame> out;
  for (int i = 0; i < n; ++i) {
    const std::uint64_t shot_seed = rng();  // before the disturbance's draws, on any compiler
    const Shot shot = sim.online_shot(shot_seed, sim.draw_disturbance(size_t(i) % s.cases.size(), rng));
    ObservedFrame o{sim.render(shot), {}};
    o.obs = extract_corners(o.frame.image, s.camera, corner_models(s, shot.cam_from_gripper), shot.cam_from_gripper, co);
    out.push_back(std::move(o));
  }
  return out;
}

/// Corners of `frames` seeded frames of one kind, predicted from the true pose
/// or from the undisturbed mount (stale: off by up to ~40 px after table2's drift).
Errors measure(bool online, bool stale, int frames, std::uint64_t seed) {
  const SelfViewSimulator sim(paper());
  std::mt19937_64 rng(seed);
  Errors e;
  for (int i = 0; i < frames; ++i) {
    const std::optional<Disturbance> d = sim.draw_disturbance(size_t(i % 2), rng);
    const Shot shot = online ? sim.online_shot(rng(), d) : sim.random_pcc_shot(rng, d);
    const Frame f = sim.render(shot);
    const Eigen::Isometry3d prediction = stale ? paper().mount.cam_from_gripper() : shot.cam_from_gripper;
    const auto obs = extract_corners(f.image, paper().camera, corner_models(paper(), prediction), prediction);
    for (size_t k = 0; k < obs.size(); ++k) e.add(obs[k], f.truth.corners[k]);
  }
  std::printf("%s, %s prediction: rms %.3f px, worst %.3f px, %d found, %d missed, %d invented\n",
              online ? "on-line" : "PCC", stale ? "stale" : "exact", e.rms(), e.worst, e.n, e.missed, e.false_visible);
  return e;
}

/// The same seeded frames of a scenario (on-line, or PCC with `pcc`), each extracted with two option
/// sets from the true pose: the errors of each and the corners the truth calls visible.
struct OptionComparison {
  Errors a, b;
  int visible = 0;
};
OptionComparison compare_options(const Scenario& s, const CornerOptions& a, const CornerOptions& b, int frames,
                                 std::uint64_t seed, bool pcc = false) {
  const SelfViewSimulator sim(s);
  std::mt19937_64 rng(seed);
  OptionComparison c;
  for (int i = 0; i < frames; ++i) {
    // The draws in a fixed order (an on-line frame's seed first, then its disturbance).
    const std::uint64_t online_seed = pcc ? 0 : rng();
    const auto d = sim.draw_disturbance(size_t(i) % s.cases.size(), rng);
    const Shot shot = pcc ? sim.random_pcc_shot(rng, d) : sim.online_shot(online_seed, d);
    const Frame f = sim.render(shot);
    const auto models = corner_models(s, shot.cam_from_gripper);
    const auto oa = extract_corners(f.image, s.camera, models, shot.cam_from_gripper, a);
    const auto ob = extract_corners(f.image, s.camera, models, shot.cam_from_gripper, b);
    for (size_t k = 0; k < oa.size(); ++k) {
      c.visible += f.truth.corners[k].visible;
      c.a.add(oa[k], f.truth.corners[k]);
      c.b.add(ob[k], f.truth.corners[k]);
    }
  }
  return c;
}
}  // namespace

TEST(CornerModels, EdgesSeenFromTheMount) {
  const auto models = corner_models(paper(), paper().mount.cam_from_gripper());
  ASSERT_EQ(models.size(), 6u);
  for (const auto& m : models) {
    EXPECT_GT(m.edge_len_m[0], 0.0) << m.name;
    EXPECT_GT(m.edge_len_m[1], 0.0) << m.name;
    EXPECT_NEAR(std::abs(m.edge_dir[0].dot(m.edge_dir[1])), 0.0, 1e-12) << m.name;  // box edges
  }
  // The inner front corners use their two contact-plane edges; the back ones the vertical edge.
  EXPECT_EQ(models[0].name, "inner_left_front");
  EXPECT_EQ(models[0].edge_dir[0].z() + models[0].edge_dir[1].z(), 0.0);
  EXPECT_EQ(models[2].name, "inner_right_back");
  EXPECT_EQ(std::min(models[2].edge_dir[0].z(), models[2].edge_dir[1].z()), -1.0);
  Scenario bad = paper();
  bad.gripper_points[0].in_gripper.x() = 0.02;
  EXPECT_THROW(corner_models(bad, paper().mount.cam_from_gripper()), std::invalid_argument);
}

namespace {
/// The smallest distance from the ray o + t v (t >= 0) to the axis-aligned box [lo, hi] (ternary
/// search: the distance from a convex set is convex along a line).
double ray_box_distance(const Eigen::Vector3d& o, const Eigen::Vector3d& v, const Eigen::Vector3d& lo,
                        const Eigen::Vector3d& hi) {
  auto dist = [&](double t) {
    const Eigen::Vector3d p = o + t * v;
    return (p - p.cwiseMax(lo).cwiseMin(hi)).norm();
  };
  double a = 0.0, b = 2.0;
  for (int i = 0; i < 200; ++i) {
    const double m1 = a + (b - a) / 3.0, m2 = b - (b - a) / 3.0;
    if (dist(m1) < dist(m2))
      b = m2;
    else
      a = m1;
  }
  return dist(0.5 * (a + b));
}
}  // namespace

// Fingers with rounded edges: the image lines of a corner's edges are the outlines of the rounded
// solid, and edge_line_corner_px is where they cross. Checked against the outline found by casting
// rays at the rounded finger (the points within the radius of the box shrunk by it) across each edge,
// 15-45 px from the corner, and intersecting the lines through those crossings; two scenarios,
// several poses, both radii of the corner evaluation.
TEST(CornerModels, RoundedEdgeLinesMeetWhereTheOutlinesCross) {
  int checked = 0;
  for (const std::string name : {"paper", "baxter_c920"}) {
    Scenario s = load_scenario(std::string(SELFVIEW_SOURCE_DIR) + "/config/scenarios/" + name + ".yaml");
    const CameraModel& cam = s.camera;
    const SelfViewSimulator sim(s);
    std::mt19937_64 rng(5);
    for (int pose = 0; pose < 3; ++pose) {
      const std::uint64_t shot_seed = pose == 0 ? 0 : rng();  // before the disturbance's draws, on any compiler
      const Eigen::Isometry3d T = pose == 0 ? s.mount.cam_from_gripper()
                                            : sim.online_shot(shot_seed, sim.draw_disturbance(0, rng)).cam_from_gripper;
      const Eigen::Vector3d centre = T.inverse().translation();
      for (double r : {0.0002, 0.0005}) {
        s.fingers.edge_radius_m = r;
        for (const CornerModel& m : corner_models(s, T)) {
          const auto sharp = project(cam, T * m.in_gripper);
          const auto got = edge_line_corner_px(cam, m, T);
          ASSERT_TRUE(sharp && got) << m.name;
          CornerModel flat = m;  // the same corner of sharp fingers
          flat.edge_radius_m = 0.0;
          EXPECT_LT((*edge_line_corner_px(cam, flat, T) - *sharp).norm(), 1e-9) << m.name;
          // The finger box of this corner, shrunk by r.
          const Fingers& fg = s.fingers;
          const double a = 0.5 * fg.opening_m, b = a + fg.thickness_m, sx = m.in_gripper.x() > 0 ? 1.0 : -1.0;
          const Eigen::Vector3d lo(sx > 0 ? a : -b, -0.5 * fg.depth_m, -fg.length_m),
              hi(sx > 0 ? b : -a, 0.5 * fg.depth_m, 0.0), shrink = Eigen::Vector3d::Constant(r);
          auto hits = [&](const Eigen::Vector2d& ideal) {
            const Eigen::Vector3d ray((ideal.x() - cam.cx) / cam.fx, (ideal.y() - cam.cy) / cam.fy, 1.0);
            return ray_box_distance(centre, T.linear().transpose() * ray.normalized(), lo + shrink, hi - shrink) <= r;
          };
          auto ideal = [&](const Eigen::Vector2d& px) {
            const Eigen::Vector2d xu = undistort_normalised(cam.kdu, pixel_to_normalised(cam, px));
            return Eigen::Vector2d(cam.cx + cam.fx * xu.x(), cam.cy + cam.fy * xu.y());
          };
          const Eigen::Vector2d corner = ideal(*sharp);
          Eigen::Vector3d line[2];
          bool outlines = true;
          for (int k = 0; k < 2 && outlines; ++k) {
            const Eigen::Vector2d along =
                (ideal(*project(cam, T * (m.in_gripper + 0.002 * m.edge_dir[k]))) - corner).normalized();
            const Eigen::Vector2d across(-along.y(), along.x());
            std::vector<Eigen::Vector2d> crossing;
            for (double d = 15.0; d <= 45.0; d += 5.0) {
              double in = -3.0, out = 3.0;  // offsets across the edge: which side is the finger?
              const Eigen::Vector2d at = corner + d * along;
              if (hits(at + in * across) == hits(at + out * across)) break;  // a shading edge, or past the edge
              if (!hits(at + in * across)) std::swap(in, out);
              for (int i = 0; i < 50; ++i) {
                const double mid = 0.5 * (in + out);
                (hits(at + mid * across) ? in : out) = mid;
              }
              crossing.push_back(at + 0.5 * (in + out) * across);
            }
            if (crossing.size() < 5) {
              outlines = false;
              break;
            }
            line[k] = Eigen::Vector3d(crossing.front().x(), crossing.front().y(), 1.0)
                          .cross(Eigen::Vector3d(crossing.back().x(), crossing.back().y(), 1.0));
            for (const auto& c : crossing)  // a straight outline
              EXPECT_LT(std::abs(line[k].dot(Eigen::Vector3d(c.x(), c.y(), 1.0))) / line[k].head<2>().norm(), 1e-4);
          }
          if (!outlines) continue;
          const Eigen::Vector3d h = line[0].cross(line[1]);
          const Eigen::Vector2d xu((h.x() / h.z() - cam.cx) / cam.fx, (h.y() / h.z() - cam.cy) / cam.fy);
          const Eigen::Vector2d want = normalised_to_pixel(cam, *distort_normalised(cam.kdu, xu));
          EXPECT_LT((*got - want).norm(), 2e-3) << name << " " << m.name << " r " << r;
          EXPECT_GT((*got - *sharp).norm(), 0.1) << name << " " << m.name << " r " << r;
          ++checked;
        }
      }
    }
  }
  std::printf("%d corners checked against the ray-cast outlines\n", checked);
  EXPECT_GE(checked, 24);
}

// Fingers with rounded edges, the extractor told the radius (Fingers::edge_radius_m, from the corner
// models): the corner is where the rounded edges' lines meet, reported at the sharp corner by the
// offset at the predicted pose. Told, it finds nearly what it finds on the same poses with sharp
// fingers, nearly as well (the rest is the shading of the arc near its outline). Not told (radius 0
// in the models), every corner stays that offset away, and a pose no longer explains them all. Two
// scenarios (cameras, grippers), both radii of the corner evaluation, on-line and PCC frames.
TEST(Corners, RoundedFingersAreReportedAtTheirSharpCorners) {
  for (const std::string name : {"paper", "baxter_c920"}) {
    for (double r : {0.0002, 0.0005}) {
      const Scenario sharp = load_scenario(std::string(SELFVIEW_SOURCE_DIR) + "/config/scenarios/" + name + ".yaml");
      Scenario s = sharp;
      s.fingers.edge_radius_m = r;
      const SelfViewSimulator sim(s), sharp_sim(sharp);
      CornerOptions co;
      co.gamma = s.imaging.gamma;
      std::mt19937_64 rng(23);
      Errors told, not_told, sharp_fingers;
      int visible = 0;
      double offset2 = 0.0;
      for (int i = 0; i < 8; ++i) {
        const auto d = sim.draw_disturbance(size_t(i) % s.cases.size(), rng);
        const Shot shot = i < 6 ? sim.online_shot(rng(), d) : sim.random_pcc_shot(rng, d);
        const Frame f = sim.render(shot), g = sharp_sim.render(shot);
        const auto models = corner_models(s, shot.cam_from_gripper);
        const auto untold = corner_models(sharp, shot.cam_from_gripper);
        const auto obs = extract_corners(f.image, s.camera, models, shot.cam_from_gripper, co);
        const auto raw = extract_corners(f.image, s.camera, untold, shot.cam_from_gripper, co);
        const auto ref = extract_corners(g.image, s.camera, untold, shot.cam_from_gripper, co);
        for (size_t k = 0; k < obs.size(); ++k) {
          told.add(obs[k], f.truth.corners[k]);
          not_told.add(raw[k], f.truth.corners[k]);
          sharp_fingers.add(ref[k], g.truth.corners[k]);
          if (!f.truth.corners[k].visible) continue;
          ++visible;
          offset2 += (*edge_line_corner_px(s.camera, models[k], shot.cam_from_gripper) - f.truth.corners[k].px)
                         .squaredNorm();
        }
      }
      const double offset = std::sqrt(offset2 / visible);
      std::printf("%s, edges rounded %.1f mm (edge lines' corner %.3f px rms off the sharp one), of %d visible: "
                  "told the radius %d found, rms %.3f px, worst %.3f px; not told %d, rms %.3f px; sharp "
                  "fingers %d, rms %.3f px\n",
                  name.c_str(), r * 1e3, offset, visible, told.n, told.rms(), told.worst, not_told.n,
                  not_told.rms(), sharp_fingers.n, sharp_fingers.rms());
      EXPECT_EQ(told.false_visible, 0) << name << " " << r;
      EXPECT_GE(told.n, sharp_fingers.n - 3) << name << " " << r;
      EXPECT_LT(told.rms(), 2.0 * sharp_fingers.rms()) << name << " " << r;  // 1.1-1.75 x measured
      EXPECT_LT(told.worst, 0.5) << name << " " << r;  // the accuracy target's worst case
      EXPECT_GT(not_told.rms(), 0.5 * offset) << name << " " << r;
      EXPECT_LT(told.rms(), 0.25 * offset) << name << " " << r;  // 0.04-0.2 x measured
    }
  }
}

TEST(Corners, OnlineFramesAccuracyRegressionGuard) {
  const Errors exact = measure(true, false, 12, 21);
  EXPECT_EQ(exact.false_visible, 0);
  EXPECT_EQ(exact.missed, 0);
  EXPECT_LT(exact.rms(), 0.06);   // the target 0.05: 0.058 on these 12 frames, 0.043 px over 40
  EXPECT_LT(exact.worst, 0.5);    // the limit holds on on-line frames
  // A prediction tens of pixels off is recovered by the widening search.
  const Errors stale = measure(true, true, 12, 21);
  EXPECT_EQ(stale.false_visible, 0);
  EXPECT_GE(stale.n, exact.n - 2);
  EXPECT_LT(stale.worst, 0.5);
}

TEST(Corners, PccFramesAccuracyRegressionGuard) {
  // Discs beside the fingertips make the PCC image harder: edge points with
  // a disc rim in their flanks are left out, and a corner whose evidence is
  // then too thin is refused rather than guessed.
  const Errors exact = measure(false, false, 12, 22);
  EXPECT_EQ(exact.false_visible, 0);
  EXPECT_GE(exact.n, 60);         // of 72
  EXPECT_LT(exact.rms(), 0.055);  // 0.046 on these 12 frames, 0.046-0.047 px over 40; the target is 0.05
  EXPECT_LT(exact.worst, 0.5);    // the 0.5 px limit
}

// A defocused camera: the scan distances follow the blur measured on each edge (the fits' width), so
// the corners are found at PSF 1.5 and 2 px, with nothing invented (distances fixed for the nominal
// 0.7 px would find none at 2 px). A defocused edge's gradient is flat-topped and noise ripples it
// into several maxima: they are one step, not a second edge beside it (kSamePeakValley). On three
// scenarios (cameras, grippers), 95 % of the visible corners or more.
TEST(Corners, ADefocusedCameraKeepsItsCorners) {
  for (const std::string name : {"paper", "baxter_c920", "franka_d435"}) {
    for (double psf : {1.5, 2.0}) {
      Scenario s = load_scenario(std::string(SELFVIEW_SOURCE_DIR) + "/config/scenarios/" + name + ".yaml");
      s.imaging.psf_sigma_px = psf;
      Errors e;
      int visible = 0;
      for (const ObservedFrame& o : observe_online_frames(s, 10, 31))
        for (size_t k = 0; k < o.obs.size(); ++k) {
          e.add(o.obs[k], o.frame.truth.corners[k]);
          visible += o.frame.truth.corners[k].visible;
        }
      std::printf("%s, PSF %.1f px: %d of %d corners, rms %.3f px, worst %.3f px, %d invented\n", name.c_str(), psf,
                  e.n, visible, e.rms(), e.worst, e.false_visible);
      EXPECT_EQ(e.false_visible, 0) << name;
      EXPECT_GE(e.n, 0.95 * visible) << name << ", PSF " << psf;
      EXPECT_LT(e.worst, 1.0) << name << ", PSF " << psf;
    }
  }
}

// A camera that encodes with gamma 2.2 (and auto-exposure) makes a blurred edge's step asymmetric:
// fitted as linear, each edge moves towards its dark side and the corners with it. Told the gamma
// (CornerOptions::gamma), the step fit works in linear light. On two scenarios (cameras, grippers,
// plates), the mean error of each corner (its bias) over seeded on-line frames from the true pose.
TEST(Corners, AGammaEncodingCameraIsFittedInLinearLight) {
  for (const std::string name : {"paper", "baxter_c920"}) {
    Scenario s = load_scenario(std::string(SELFVIEW_SOURCE_DIR) + "/config/scenarios/" + name + ".yaml");
    s.imaging.gamma = 2.2;
    s.imaging.auto_exposure_grey = 100.0;
    const SelfViewSimulator sim(s);
    CornerOptions linear, told;
    told.gamma = 2.2;
    std::mt19937_64 rng(41);
    struct Bias {
      std::vector<Eigen::Vector2d> sum;
      std::vector<int> n;
      Errors e;
      double worst_bias() const {
        double w = 0.0;
        for (size_t k = 0; k < sum.size(); ++k)
          if (n[k] >= 4) w = std::max(w, (sum[k] / n[k]).norm());
        return w;
      }
    } as_linear{std::vector<Eigen::Vector2d>(s.gripper_points.size(), Eigen::Vector2d::Zero()),
                std::vector<int>(s.gripper_points.size(), 0), {}},
        as_told = as_linear;
    for (int i = 0; i < 10; ++i) {
      const std::uint64_t shot_seed = rng();  // before the disturbance's draws, on any compiler
      const Shot shot = sim.online_shot(shot_seed, sim.draw_disturbance(size_t(i) % s.cases.size(), rng));
      const Frame f = sim.render(shot);
      const auto models = corner_models(s, shot.cam_from_gripper);
      for (auto* b : {&as_linear, &as_told}) {
        const auto obs = extract_corners(f.image, s.camera, models, shot.cam_from_gripper, b == &as_told ? told : linear);
        for (size_t k = 0; k < obs.size(); ++k) {
          b->e.add(obs[k], f.truth.corners[k]);
          if (obs[k].visible && f.truth.corners[k].visible) b->sum[k] += obs[k].px - f.truth.corners[k].px, ++b->n[k];
        }
      }
    }
    std::printf("%s, gamma 2.2 + AE: fitted as linear rms %.3f px, worst corner bias %.3f px (%d found); "
                "told the gamma rms %.3f px, worst corner bias %.3f px (%d found)\n",
                name.c_str(), as_linear.e.rms(), as_linear.worst_bias(), as_linear.e.n, as_told.e.rms(),
                as_told.worst_bias(), as_told.e.n);
    EXPECT_EQ(as_told.e.false_visible, 0) << name;
    EXPECT_GE(as_told.e.n, as_linear.e.n - 2) << name;
    EXPECT_LT(as_told.worst_bias(), 0.5 * as_linear.worst_bias()) << name;
    EXPECT_LT(as_told.e.rms(), as_linear.e.rms()) << name;
  }
  CornerOptions bad;
  bad.gamma = 0.0;
  const auto models = corner_models(paper(), paper().mount.cam_from_gripper());
  EXPECT_THROW(extract_corners(cv::Mat(576, 768, CV_8U, cv::Scalar(0)), paper().camera, models,
                               paper().mount.cam_from_gripper(), bad),
               std::invalid_argument);
}

// CornerQuality::span_px, the stretch of each edge the fine pass scans (what the corner evaluation's
// span bound is computed over): it starts at near_px or beyond, ends at far_px or before, and follows
// the options.
TEST(Corners, ReportsTheStretchOfEachEdgeItScans) {
  for (const std::string name : {"paper", "franka_d435"}) {
    const Scenario s = load_scenario(std::string(SELFVIEW_SOURCE_DIR) + "/config/scenarios/" + name + ".yaml");
    const SelfViewSimulator sim(s);
    for (const double far_px : {CornerOptions{}.far_px, 40.0}) {
      CornerOptions o;
      o.far_px = far_px;
      std::mt19937_64 rng(29);
      int checked = 0;
      for (int i = 0; i < 3; ++i) {
        const Shot shot = sim.online_shot(rng(), sim.draw_disturbance(0, rng));
        const Frame f = sim.render(shot);
        const auto obs = extract_corners(f.image, s.camera, corner_models(s, shot.cam_from_gripper),
                                         shot.cam_from_gripper, o);
        for (const CornerObservation& c : obs) {
          if (!c.visible) continue;
          for (int k = 0; k < 2; ++k) {
            EXPECT_GE(c.quality.span_px[k][0], o.near_px) << name << " " << c.name;
            EXPECT_LE(c.quality.span_px[k][1], far_px) << name << " " << c.name;
            EXPECT_GT(c.quality.span_px[k][1], c.quality.span_px[k][0] + 10.0) << name << " " << c.name;
          }
          // Every fingertip edge is longer than 42 px in these views: scanned to far_px = 40.
          if (far_px == 40.0)
            for (int k = 0; k < 2; ++k) EXPECT_DOUBLE_EQ(c.quality.span_px[k][1], far_px) << name << " " << c.name;
          ++checked;
        }
      }
      EXPECT_GE(checked, 6) << name;
    }
  }
}

TEST(Corners, PredictedUncertaintyFollowsTheEvidence) {
  // CornerQuality::std_px comes from the two edge fits' scatter. It must
  // grow when the evidence gets worse (the same frames with 2.5x the read
  // noise), and the normalised error must stay within a small factor of 1
  // (it omits edge biases, so it is somewhat optimistic).
  auto run = [](double read_noise, double* mean_std, double* z2_per_dof, int* n) {
    Scenario s = paper();
    s.imaging.read_noise_grey = read_noise;
    const SelfViewSimulator sim(s);
    std::mt19937_64 rng(23);
    double sum_std = 0.0, z2 = 0.0;
    *n = 0;
    for (int i = 0; i < 8; ++i) {
      const Shot shot = sim.random_pcc_shot(rng, sim.draw_disturbance(size_t(i % 2), rng));
      const Frame f = sim.render(shot);
      const auto obs = extract_corners(f.image, s.camera, corner_models(s, shot.cam_from_gripper), shot.cam_from_gripper);
      for (size_t k = 0; k < obs.size(); ++k) {
        if (!obs[k].visible || !f.truth.corners[k].visible) continue;
        const Eigen::Vector2d e = obs[k].px - f.truth.corners[k].px;
        EXPECT_GT(obs[k].quality.std_px, 0.0);
        EXPECT_LE(obs[k].quality.std_px, CornerOptions{}.max_std_px);
        sum_std += obs[k].quality.std_px;
        z2 += e.dot(obs[k].quality.covariance_px2.inverse() * e);
        ++*n;
      }
    }
    *mean_std = *n ? sum_std / *n : 0.0;
    *z2_per_dof = *n ? z2 / *n / 2.0 : 0.0;
  };
  double std_clean, z2_clean, std_noisy, z2_noisy;
  int n_clean, n_noisy;
  run(2.0, &std_clean, &z2_clean, &n_clean);
  run(5.0, &std_noisy, &z2_noisy, &n_noisy);
  std::printf("read noise 2: mean std %.3f px, z^2/dof %.2f (%d); read noise 5: %.3f px, %.2f (%d)\n", std_clean,
              z2_clean, n_clean, std_noisy, z2_noisy, n_noisy);
  ASSERT_GE(n_clean, 40);
  ASSERT_GE(n_noisy, 10);
  EXPECT_GT(std_noisy, 1.5 * std_clean);
  EXPECT_GT(z2_clean, 0.5);
  EXPECT_LT(z2_clean, 4.0);  // ~2 measured: the errors are ~1.4x the predicted std
}

// Under read noise 8 about a third of the corners a Baxter camera sees have a predicted std over
// 0.15 px. Their covariance is as honest as the quieter corners': on three scenarios' seeded frames,
// their mean squared Mahalanobis error is no larger. So the extractor reports them (max_std_px
// 0.5), with their covariance, and finds 95 % of the visible corners or more.
TEST(Corners, NoisierCornersKeepAnHonestCovariance) {
  for (const std::string name : {"paper", "baxter_c920", "franka_d435"}) {
    Scenario s = load_scenario(std::string(SELFVIEW_SOURCE_DIR) + "/config/scenarios/" + name + ".yaml");
    s.imaging.read_noise_grey = 8.0;
    const SelfViewSimulator sim(s);
    std::mt19937_64 rng(53);
    int visible = 0, invented = 0, quiet = 0, noisy = 0;
    double z2_quiet = 0.0, z2_noisy = 0.0;
    for (int i = 0; i < 24; ++i) {
      const std::uint64_t online_seed = rng();
      const Shot shot = sim.online_shot(online_seed, sim.draw_disturbance(size_t(i) % s.cases.size(), rng));
      const Frame f = sim.render(shot);
      const auto obs = extract_corners(f.image, s.camera, corner_models(s, shot.cam_from_gripper), shot.cam_from_gripper);
      for (size_t k = 0; k < obs.size(); ++k) {
        const CornerTruth& t = f.truth.corners[k];
        visible += t.visible;
        if (!obs[k].visible) continue;
        if (!t.visible) {
          ++invented;
          continue;
        }
        const Eigen::Vector2d e = obs[k].px - t.px;
        const double z2 = e.dot(obs[k].quality.covariance_px2.inverse() * e);
        EXPECT_LE(obs[k].quality.std_px, CornerOptions{}.max_std_px);
        if (obs[k].quality.std_px > 0.15)
          z2_noisy += z2, ++noisy;
        else
          z2_quiet += z2, ++quiet;
      }
    }
    const int found = quiet + noisy;
    std::printf("%s, read noise 8: %d of %d visible found, %d invented; std <= 0.15 px: %d, mean z^2 %.2f; "
                "std > 0.15 px: %d, mean z^2 %.2f\n",
                name.c_str(), found, visible, invented, quiet, quiet ? z2_quiet / quiet : 0.0, noisy,
                noisy ? z2_noisy / noisy : 0.0);
    EXPECT_EQ(invented, 0) << name;
    EXPECT_GE(found, 0.95 * visible) << name;
    ASSERT_GE(quiet, 20) << name;
    ASSERT_GE(noisy, 5) << name;
    EXPECT_LE(z2_noisy / noisy, 1.25 * z2_quiet / quiet) << name;
  }
}

// One of the Baxter scenario's back corners meets its edges at about 15 degrees, and under a PSF of
// 1.5 px its fitted edges meet at a little less. The intersection's covariance carries the small
// angle's amplification: those corners' mean squared Mahalanobis error is that of the others, so
// the angle limit (10 degrees) keeps them, where 15 degrees lost them.
TEST(Corners, ASmallAngleBetweenTheEdgesIsInTheCovariance) {
  Scenario s = load_scenario(std::string(SELFVIEW_SOURCE_DIR) + "/config/scenarios/baxter_c920.yaml");
  s.imaging.psf_sigma_px = 1.5;
  CornerOptions at15;
  at15.min_angle_deg = 15.0;
  const SelfViewSimulator sim(s);
  std::mt19937_64 rng(s.seed + 2);  // the frames of evaluate --mode corners' PSF rows
  int visible = 0, found = 0, found15 = 0, narrow = 0;
  double z2_narrow = 0.0, z2_rest = 0.0;
  for (int i = 0; i < 40; ++i) {
    const auto d = sim.draw_disturbance(size_t(i) % s.cases.size(), rng);
    const Shot shot = sim.online_shot(rng(), d);
    const Frame f = sim.render(shot);
    const auto models = corner_models(s, shot.cam_from_gripper);
    const auto obs = extract_corners(f.image, s.camera, models, shot.cam_from_gripper);
    const auto obs15 = extract_corners(f.image, s.camera, models, shot.cam_from_gripper, at15);
    for (size_t k = 0; k < obs.size(); ++k) {
      const CornerTruth& t = f.truth.corners[k];
      visible += t.visible;
      found15 += obs15[k].visible && t.visible;
      if (!obs[k].visible) continue;
      ASSERT_TRUE(t.visible) << obs[k].name;
      ++found;
      const Eigen::Vector2d e = obs[k].px - t.px;
      const double z2 = e.dot(obs[k].quality.covariance_px2.inverse() * e);
      if (obs[k].quality.angle_deg < 15.0)
        z2_narrow += z2, ++narrow;
      else
        z2_rest += z2;
    }
  }
  std::printf("baxter_c920, PSF 1.5 px: %d visible; limit 15 deg %d found; limit 10 deg %d found, %d of them under "
              "15 deg, mean z^2 %.2f against %.2f\n",
              visible, found15, found, narrow, narrow ? z2_narrow / narrow : 0.0,
              found > narrow ? z2_rest / (found - narrow) : 0.0);
  EXPECT_GE(found, 0.95 * visible);
  ASSERT_GE(narrow, 3);
  EXPECT_GE(found, found15 + 3);
  EXPECT_LE(z2_narrow / narrow, 1.5 * z2_rest / (found - narrow));
}

TEST(Corners, AnOccludedCornerIsNotInvented) {
  // A block in front of inner_right_back has a corner of its own with the
  // same two edge directions a few pixels away: only the pose gate (one
  // camera pose must explain every corner) tells it apart.
  Scenario s = paper();
  s.scene.object_size_m << 0.01, 0.01, 0.03;
  s.scene.object_centre_in_gripper_m << 0.018, 0.004, -0.016;
  const SelfViewSimulator sim(s);
  for (std::uint64_t seed : {3u, 4u, 5u}) {
    const Shot shot = sim.online_shot(seed);
    const Frame f = sim.render(shot);
    const auto obs = extract_corners(f.image, s.camera, corner_models(s, shot.cam_from_gripper), shot.cam_from_gripper);
    for (size_t k = 0; k < obs.size(); ++k) {
      EXPECT_EQ(obs[k].visible, f.truth.corners[k].visible) << obs[k].name << ": " << obs[k].reason;
      if (obs[k].name == "inner_right_back") {
        EXPECT_FALSE(obs[k].reason.empty());
      }
    }
    // Without the gate the block's corner would be taken for the fingertip's.
    CornerOptions ungated;
    ungated.max_pose_residual_px = 0.0;
    const auto raw = extract_corners(f.image, s.camera, corner_models(s, shot.cam_from_gripper), shot.cam_from_gripper,
                                     ungated);
    EXPECT_TRUE(raw[2].visible && raw[2].name == "inner_right_back");
  }
}

// In a PCC image the fingertips stand on the disc plate, and a dark disc beside a dark fingertip edge
// hides that stretch of it: on the Franka scenario's camera a disc is 40 px of a 110 px fingertip
// edge. The coverage an edge needs (min_coverage, 0.4) allows one such gap. On two scenarios, the
// same seeded PCC frames with it and with the 0.6 it replaced: more corners where the discs are
// large, none invented; and a block hiding a corner on the Baxter scenario (the corner evaluation's
// occlusion row and seed), where a short stretch of the block's edge must not pass for the finger's.
TEST(Corners, AFingertipEdgeBesideADiscIsNotBroken) {
  for (const std::string name : {"franka_d435", "paper"}) {
    const Scenario s = load_scenario(std::string(SELFVIEW_SOURCE_DIR) + "/config/scenarios/" + name + ".yaml");
    CornerOptions strict;
    strict.min_coverage = 0.6;
    const OptionComparison c = compare_options(s, strict, CornerOptions{}, 16, 42, true);
    const Errors &es = c.a, &ed = c.b;
    const int visible = c.visible;
    std::printf("%s PCC frames: %d visible; coverage 0.6 %d found, rms %.3f px; 0.4 %d found, rms %.3f px, "
                "worst %.3f px\n", name.c_str(), visible, es.n, es.rms(), ed.n, ed.rms(), ed.worst);
    EXPECT_EQ(ed.false_visible, 0) << name;
    EXPECT_GE(ed.n, es.n) << name;
    if (name == "franka_d435") EXPECT_GE(ed.n, es.n + visible / 10) << name;  // 62 -> 81 of 96 measured
    EXPECT_LT(ed.worst, 0.5) << name;
    EXPECT_LT(ed.rms(), 1.3 * es.rms()) << name;  // the corners it adds have fewer points: 0.057 -> 0.069 px
  }
  Scenario s = load_scenario(std::string(SELFVIEW_SOURCE_DIR) + "/config/scenarios/baxter_c920.yaml");
  const auto corner = std::find_if(s.gripper_points.begin(), s.gripper_points.end(),
                                   [](const GripperPoint& g) { return g.name == "inner_right_back"; });
  ASSERT_NE(corner, s.gripper_points.end());
  s.scene.object_size_m << 0.01, 0.01, 0.03;
  s.scene.object_centre_in_gripper_m =
      corner->in_gripper + Eigen::Vector3d(corner->in_gripper.x() > 0.0 ? -0.007 : 0.007, -0.004, -0.016);
  const SelfViewSimulator sim(s);
  std::mt19937_64 rng(s.seed + 4);
  Errors e;
  for (int i = 0; i < 20; ++i) {
    const std::uint64_t shot_seed = rng();  // before the disturbance's draws, on any compiler
    const Shot shot = sim.online_shot(shot_seed, sim.draw_disturbance(size_t(i) % s.cases.size(), rng));
    const Frame f = sim.render(shot);
    const auto obs = extract_corners(f.image, s.camera, corner_models(s, shot.cam_from_gripper), shot.cam_from_gripper);
    for (size_t k = 0; k < obs.size(); ++k) e.add(obs[k], f.truth.corners[k]);
  }
  std::printf("baxter_c920, a corner occluded: %d found, %d invented\n", e.n, e.false_visible);
  EXPECT_EQ(e.false_visible, 0);
}

// In a PCC view a dark plate disc under a fingertip corner leaves the edges there without a step,
// so their inliers stop short of the corner. Told the plate (ContactPlate), the extractor extrapolates
// the edges over the disc. On three scenarios' seeded PCC frames, with the plate against without:
// more corners, none invented, the added ones' covariance as honest as the rest's; and a block that
// hides a corner is still refused.
TEST(Corners, AFingertipEdgeOverAPlateDiscReachesItsCorner) {
  struct Count {
    int n = 0, invented = 0;
    double sq = 0.0, worst = 0.0, z2 = 0.0;
    std::vector<double> z2s;  // each corner's squared Mahalanobis error
    void add(const CornerObservation& o, const CornerTruth& t) {
      if (!o.visible) return;
      if (!t.visible) {
        ++invented;
        return;
      }
      const Eigen::Vector2d e = o.px - t.px;
      const double z = e.dot(o.quality.covariance_px2.inverse() * e);
      sq += e.squaredNorm(), worst = std::max(worst, e.norm()), z2 += z;
      z2s.push_back(z);
      ++n;
    }
    double median_z2() const {
      std::vector<double> v = z2s;
      std::sort(v.begin(), v.end());
      return v.empty() ? 0.0 : v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
    }
  };
  auto contact = [](const Scenario& s, const Shot& shot) {
    return ContactPlate{shot.cam_from_plate, s.plate.cols, s.plate.rows, s.plate.pitch_m, 0.5 * s.plate.disc_diameter_m};
  };
  for (const std::string name : {"franka_d435", "paper", "baxter_c920"}) {
    const Scenario s = load_scenario(std::string(SELFVIEW_SOURCE_DIR) + "/config/scenarios/" + name + ".yaml");
    const SelfViewSimulator sim(s);
    std::mt19937_64 rng(44);
    int visible = 0;
    Count without, with, added;
    for (int i = 0; i < 16; ++i) {
      const auto d = sim.draw_disturbance(size_t(i) % s.cases.size(), rng);
      const Shot shot = sim.random_pcc_shot(rng, d);
      const Frame f = sim.render(shot);
      const auto models = corner_models(s, shot.cam_from_gripper);
      const ContactPlate plate = contact(s, shot);
      const auto a = extract_corners(f.image, s.camera, models, shot.cam_from_gripper);
      const auto b = extract_corners(f.image, s.camera, models, shot.cam_from_gripper, CornerOptions{}, &plate);
      for (size_t k = 0; k < a.size(); ++k) {
        visible += f.truth.corners[k].visible;
        without.add(a[k], f.truth.corners[k]);
        with.add(b[k], f.truth.corners[k]);
        if (b[k].visible && !a[k].visible) added.add(b[k], f.truth.corners[k]);
      }
    }
    std::printf("%s PCC frames: %d visible; without the plate %d found, rms %.3f px, z^2 mean %.2f median %.2f; "
                "with it %d found, rms %.3f px, worst %.3f px, z^2 mean %.2f (the %d added: mean %.2f median %.2f)\n",
                name.c_str(), visible, without.n, std::sqrt(without.sq / std::max(1, without.n)),
                without.z2 / std::max(1, without.n), without.median_z2(), with.n,
                std::sqrt(with.sq / std::max(1, with.n)), with.worst, with.z2 / std::max(1, with.n), added.n,
                added.z2 / std::max(1, added.n), added.median_z2());
    EXPECT_EQ(with.invented, 0) << name;
    EXPECT_GE(with.n, without.n) << name;
    EXPECT_GE(with.n, 0.95 * visible) << name;
    EXPECT_LT(with.worst, 0.5) << name;
    if (name == "franka_d435") {
      EXPECT_GE(added.n, visible / 10) << name;
      // Their covariance is as honest as the others': the median squared Mahalanobis error, since
      // among a dozen corners one can hold most of the sum (every error stays under 0.5 px, above).
      EXPECT_LE(added.median_z2(), 1.5 * without.median_z2()) << name;
    }
  }
  // A corner covered by something of the board's shade (a patch 24 px across painted over it), in
  // turn each corner of each frame: refused with the plate as without it, over a disc or not.
  const Scenario s = load_scenario(std::string(SELFVIEW_SOURCE_DIR) + "/config/scenarios/franka_d435.yaml");
  const SelfViewSimulator sim(s);
  std::mt19937_64 rng(45);
  int covered = 0, invented = 0;
  for (int i = 0; i < 24; ++i) {
    const Shot shot = sim.random_pcc_shot(rng, sim.draw_disturbance(size_t(i) % s.cases.size(), rng));
    Frame f = sim.render(shot);
    const size_t k = size_t(i) % f.truth.corners.size();
    if (!f.truth.corners[k].visible) continue;
    const Eigen::Vector2d c = f.truth.corners[k].px;
    cv::rectangle(f.image, cv::Point(int(c.x()) - 12, int(c.y()) - 12), cv::Point(int(c.x()) + 12, int(c.y()) + 12),
                  cv::Scalar(200), cv::FILLED);
    const ContactPlate plate = contact(s, shot);
    const auto obs = extract_corners(f.image, s.camera, corner_models(s, shot.cam_from_gripper), shot.cam_from_gripper,
                                     CornerOptions{}, &plate);
    ++covered;
    invented += obs[k].visible;
  }
  std::printf("franka_d435 PCC frames, a corner covered: %d covered, %d reported\n", covered, invented);
  EXPECT_GE(covered, 16);
  EXPECT_EQ(invented, 0);
}

// Acquisition in a PCC view, told the plate: the fingertips lie on it, so the pose has three degrees
// of freedom and three consistent corners fix it (four without the plate). On the Franka fingers a
// dark disc under a corner often leaves fewer than four corner features to start from. From the
// undisturbed mount's pose, on every scenario: 95 % of the visible corners or more, none invented,
// each within 0.5 px.
TEST(Corners, APccViewIsAcquiredFromThreeCornersOnThePlate) {
  for (const std::string name : {"franka_d435", "paper", "baxter_c920"}) {
    const Scenario s = load_scenario(std::string(SELFVIEW_SOURCE_DIR) + "/config/scenarios/" + name + ".yaml");
    const SelfViewSimulator sim(s);
    std::mt19937_64 rng(46);
    int visible = 0, without = 0, with = 0, invented = 0;
    double worst = 0.0;
    const auto models = corner_models(s, s.mount.cam_from_gripper());
    CornerOptions co;
    co.gamma = s.imaging.gamma;
    for (int i = 0; i < 16; ++i) {
      const Shot shot = sim.random_pcc_shot(rng, sim.draw_disturbance(size_t(i) % s.cases.size(), rng));
      const Frame f = sim.render(shot);
      const ContactPlate plate{shot.cam_from_plate, s.plate.cols, s.plate.rows, s.plate.pitch_m,
                               0.5 * s.plate.disc_diameter_m};
      const auto a = acquire_corners(f.image, s.camera, models, s.mount.cam_from_gripper(), co);
      const auto b = acquire_corners(f.image, s.camera, models, s.mount.cam_from_gripper(), co, &plate);
      for (size_t k = 0; k < b.size(); ++k) {
        const CornerTruth& t = f.truth.corners[k];
        visible += t.visible;
        without += a[k].visible && t.visible;
        if (!b[k].visible) continue;
        if (!t.visible) {
          ++invented;
          continue;
        }
        ++with;
        worst = std::max(worst, (b[k].px - t.px).norm());
      }
    }
    std::printf("%s PCC acquisition: %d visible, %d found without the plate, %d with it (worst %.3f px)\n",
                name.c_str(), visible, without, with, worst);
    EXPECT_EQ(invented, 0) << name;
    EXPECT_GE(with, 0.95 * visible) << name;
    EXPECT_GE(with, without) << name;
    EXPECT_LT(worst, 0.5) << name;
  }
}

TEST(Corners, OutOfViewCornersAreNotVisibleAndNothingIsInvented) {
  const SelfViewSimulator sim(paper());
  // A camera turned far to the left: the right fingertips leave the image.
  Disturbance d;
  d.cam_new_from_cam = disturbance_cam_new_from_cam(Eigen::Vector3d::UnitY(), Eigen::Vector3d::Zero(), -0.3);
  const Shot away = sim.online_shot(4, d);
  const Frame g = sim.render(away);
  const auto obs = extract_corners(g.image, paper().camera, corner_models(paper(), away.cam_from_gripper),
                                   away.cam_from_gripper);
  int hidden = 0;
  for (size_t k = 0; k < obs.size(); ++k) {
    if (!g.truth.corners[k].visible) {
      ++hidden;
      EXPECT_FALSE(obs[k].visible) << obs[k].name;
      EXPECT_FALSE(obs[k].reason.empty()) << obs[k].name;
    }
  }
  EXPECT_GE(hidden, 2);
  // An image without a gripper: nothing is invented.
  const cv::Mat flat(576, 768, CV_8U, cv::Scalar(128));
  const Eigen::Isometry3d nominal = paper().mount.cam_from_gripper();
  for (const auto& o : extract_corners(flat, paper().camera, corner_models(paper(), nominal), nominal)) {
    EXPECT_FALSE(o.visible) << o.name;
  }
}

TEST(Corners, AcquisitionFindsTheFingertipsWithoutAPositionPrediction) {
  // Only the nominal mount's edge directions are used; the disturbed frames
  // move the corners by up to ~40 px from the nominal positions.
  const SelfViewSimulator sim(paper());
  std::mt19937_64 rng(31);
  const Eigen::Isometry3d nominal = paper().mount.cam_from_gripper();
  int found = 0, truth_visible = 0;
  for (int i = 0; i < 4; ++i) {
    const std::optional<Disturbance> d = sim.draw_disturbance(size_t(i % 2), rng);
    const Shot shot = i < 2 ? sim.online_shot(rng(), d) : sim.random_pcc_shot(rng, d);
    const Frame f = sim.render(shot);
    const auto obs = acquire_corners(f.image, paper().camera, corner_models(paper(), nominal), nominal);
    for (size_t k = 0; k < obs.size(); ++k) {
      truth_visible += f.truth.corners[k].visible;
      if (!obs[k].visible) continue;
      ++found;
      EXPECT_TRUE(f.truth.corners[k].visible) << obs[k].name;
      // On-line within 0.5 px; PCC frames (discs beside the corners) within 1 px: open.
      EXPECT_LT((obs[k].px - f.truth.corners[k].px).norm(), i < 2 ? 0.5 : 1.0) << "frame " << i << " " << obs[k].name;
    }
  }
  EXPECT_GE(found, truth_visible - 2);
  // Nothing to acquire in an image without a gripper.
  const cv::Mat flat(576, 768, CV_8U, cv::Scalar(128));
  for (const auto& o : acquire_corners(flat, paper().camera, corner_models(paper(), nominal), nominal)) {
    EXPECT_FALSE(o.visible);
  }
}

TEST(Corners, BadImagesAreRejectedClearly) {
  const auto models = corner_models(paper(), paper().mount.cam_from_gripper());
  EXPECT_THROW(extract_corners(cv::Mat(), paper().camera, models, paper().mount.cam_from_gripper()),
               std::invalid_argument);
  EXPECT_THROW(extract_corners(cv::Mat(576, 768, CV_32F), paper().camera, models, paper().mount.cam_from_gripper()),
               std::invalid_argument);
  for (const double half : {0.5, std::numeric_limits<double>::quiet_NaN()}) {
    CornerOptions o;
    o.pixel_fit_half_px = half;
    try {
      extract_corners(cv::Mat(576, 768, CV_8U, cv::Scalar(128)), paper().camera, models,
                      paper().mount.cam_from_gripper(), o);
      ADD_FAILURE() << "pixel_fit_half_px " << half << " accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("pixel_fit_half_px"), std::string::npos) << e.what();
    }
  }
}

// Each edge reports the band its intersected line was fitted to: the scan lines' step fits' span, or
// the every-pixel fit's band of CornerOptions::pixel_fit_half_px, at the paper's nominal blur (where
// neither is widened) exactly those.
TEST(Corners, ReportTheBandEachLineWasFittedTo) {
  const SelfViewSimulator sim(paper());
  std::mt19937_64 rng(71);
  const Shot shot = sim.online_shot(rng(), sim.draw_disturbance(0, rng));
  const Frame f = sim.render(shot);
  const auto models = corner_models(paper(), shot.cam_from_gripper);
  CornerOptions scan_lines, every_pixel;
  every_pixel.pixel_line_fit = true;
  every_pixel.pixel_fit_half_px = 5.0;
  int every = 0, edges = 0;
  for (const CornerOptions& o : {scan_lines, every_pixel}) {
    const auto obs = extract_corners(f.image, paper().camera, models, shot.cam_from_gripper, o);
    for (const CornerObservation& ob : obs) {
      if (!ob.visible) continue;
      for (const double h : ob.quality.band_half_px) {
        if (!o.pixel_line_fit) {
          EXPECT_DOUBLE_EQ(h, 3.5) << ob.name;
        } else {
          EXPECT_TRUE(h == 3.5 || h == 5.0) << ob.name << ": " << h;  // 3.5 where the scan lines' line stood
          every += h == 5.0, ++edges;
        }
      }
    }
  }
  EXPECT_GE(every, edges - 1);
  EXPECT_GE(edges, 10);
}

TEST(Cli, DetectPlateAndCornersWriteJson) {
  namespace fs = std::filesystem;
  const fs::path dir = selfview::test::fresh_test_dir("selfview_detect");
  const std::string cli = SELFVIEW_CLI, scen = std::string(SELFVIEW_SOURCE_DIR) + "/config/scenarios/paper.yaml";
  const auto run = [&](const std::string& args) { return std::system((cli + " " + args + " > /dev/null 2>&1").c_str()); };
  ASSERT_EQ(run("render " + scen + " --kind pcc --count 1 --out " + dir.string()), 0);
  const std::string img = (dir / "pcc_0000.png").string(), gt = (dir / "pcc_0000.json").string();
  ASSERT_EQ(run("detect plate --pattern circles:8x8:0.01:0.005 --scenario " + scen + " " + img + " --json " +
                (dir / "plate.json").string()),
            0);
  std::ifstream pin(dir / "plate.json");
  const nlohmann::json plate = nlohmann::json::parse(pin);
  EXPECT_TRUE(plate["rejected"].is_null());
  EXPECT_GE(plate["points"].size(), 25u);
  EXPECT_EQ(plate["points"][0]["index"].size(), 2u);
  ASSERT_EQ(run("detect corners --scenario " + scen + " --cam-from-gripper " + gt + " " + img + " --json " +
                (dir / "corners.json").string()),
            0);
  std::ifstream cin(dir / "corners.json");
  const nlohmann::json corners = nlohmann::json::parse(cin);
  std::ifstream gin(gt);
  const nlohmann::json truth = nlohmann::json::parse(gin);
  ASSERT_EQ(corners["corners"].size(), 6u);
  for (const auto& [name, c] : corners["corners"].items()) {
    EXPECT_TRUE(c.contains("quality")) << name;
    if (!c["visible"].get<bool>()) continue;
    const double du = c["px"][0].get<double>() - truth["corners"][name]["px"][0].get<double>();
    const double dv = c["px"][1].get<double>() - truth["corners"][name]["px"][1].get<double>();
    EXPECT_LT(std::hypot(du, dv), 1.0) << name;
  }
  // Bad input: a corrupt image and a pose that is no rigid transform are refused.
  std::ofstream(dir / "bad.png") << "not a png";
  EXPECT_NE(run("detect plate --pattern circles:8x8:0.01 " + (dir / "bad.png").string()), 0);
  std::ofstream(dir / "pose.json") << "[[2,0,0,0],[0,1,0,0],[0,0,1,0.1],[0,0,0,1]]";
  EXPECT_NE(run("detect corners --scenario " + scen + " --cam-from-gripper " + (dir / "pose.json").string() + " " + img), 0);
}

namespace {
/// The true side line of corner model m in ideal pixels (straight there): the
/// distances (px) of the measured line's ends (its inliers' extent) from it.
Eigen::Vector2d side_line_error(const CameraModel& cam, const CornerModel& m, const Eigen::Isometry3d& cam_from_gripper,
                                const SideLine& l) {
  auto ideal = [&](const Eigen::Vector3d& g) {
    const Eigen::Vector3d p = cam_from_gripper * g;
    return Eigen::Vector2d(cam.cx + cam.fx * p.x() / p.z(), cam.cy + cam.fy * p.y() / p.z());
  };
  const Eigen::Vector2d a = ideal(m.in_gripper), b = ideal(m.in_gripper + 0.04 * l.dir_in_gripper);
  const Eigen::Vector2d t = (b - a).normalized(), n(-t.y(), t.x());
  return {n.dot(l.point + l.s_min_px * l.dir - a), n.dot(l.point + l.s_max_px * l.dir - a)};
}
}  // namespace

TEST(CornerSides, SideEdgesOfTheInnerFrontCornersAgreeWithTheTruth) {
  // On-line frames (seeded, half of them disturbed): the inner front corners'
  // vertical box edge is measured as a line; its ends lie on the true
  // projected edge within a few hundredths of a pixel, consistently with the
  // predicted offset std; corners without a side edge in view report none.
  // In the paper's lighting the left finger's crease is a ~20 grey-level
  // step; the right one's two faces are lit alike (no step): it must be
  // refused there, not invented. The corners whose own edge is vertical
  // (back, outer) give its part beyond the corner fit's far_px.
  const SelfViewSimulator sim(paper());
  std::mt19937_64 rng(41);
  int lines = 0, refused_outer = 0, refused_crease = 0;
  double worst = 0.0, z2 = 0.0, len = 0.0;
  for (int i = 0; i < 8; ++i) {
    const std::uint64_t shot_seed = rng();  // before the disturbance's draws, on any compiler
    const Shot shot = sim.online_shot(shot_seed, sim.draw_disturbance(size_t(i % 2), rng));
    const Frame f = sim.render(shot);
    const auto models = corner_models(paper(), shot.cam_from_gripper);
    const auto obs = extract_corners(f.image, paper().camera, models, shot.cam_from_gripper);
    for (size_t k = 0; k < obs.size(); ++k) {
      const bool vertical = models[k].has_side || std::abs(models[k].edge_dir[0].z()) > 0.5 ||
                            std::abs(models[k].edge_dir[1].z()) > 0.5;
      if (!vertical) {
        EXPECT_FALSE(obs[k].side.visible) << obs[k].name;
        continue;
      }
      ASSERT_TRUE(obs[k].visible) << obs[k].name << ": " << obs[k].reason;
      if (obs[k].name == "inner_right_front") {
        EXPECT_FALSE(obs[k].side.visible) << "a side edge without contrast";
        EXPECT_FALSE(obs[k].side.reason.empty());
        continue;
      }
      if (obs[k].name.rfind("outer", 0) == 0 && !obs[k].side.visible) {
        // The outer corners' vertical silhouette edges: measured or refused, never wrong.
        EXPECT_FALSE(obs[k].side.reason.empty());
        ++refused_outer;
        continue;
      }
      if (obs[k].name == "inner_left_front" && !obs[k].side.visible) {
        // The crease is a ~20 grey-level step: only 43-55 % of its scan lines find it (the
        // floor is side_min_coverage, 40 %), so a frame's noise can leave too few. Broken
        // is then the right answer; anything else is not.
        EXPECT_NE(obs[k].side.reason.find("broken"), std::string::npos) << obs[k].side.reason;
        ++refused_crease;
        continue;
      }
      ASSERT_TRUE(obs[k].side.visible) << obs[k].name << ": " << obs[k].side.reason;
      const SideLine& l = obs[k].side;
      EXPECT_EQ(l.dir_in_gripper.z(), -1.0);
      const Eigen::Vector2d e = side_line_error(paper().camera, models[k], shot.cam_from_gripper, l);
      worst = std::max({worst, std::abs(e.x()), std::abs(e.y())});
      Eigen::Matrix2d C;
      C << l.offset_covariance(l.s_min_px, l.s_min_px), l.offset_covariance(l.s_min_px, l.s_max_px),
          l.offset_covariance(l.s_max_px, l.s_min_px), l.offset_covariance(l.s_max_px, l.s_max_px);
      z2 += e.dot(C.inverse() * e) / 2.0;
      len += l.s_max_px - l.s_min_px;
      ++lines;
      std::printf("%s: %d inliers of %d, %.0f px long, rms %.3f px, end errors [% .3f % .3f] px, std [%.3f %.3f]\n",
                  obs[k].name.c_str(), l.inliers, l.scanned, l.s_max_px - l.s_min_px, l.residual_px, e.x(), e.y(),
                  std::sqrt(C(0, 0)), std::sqrt(C(1, 1)));
    }
  }
  std::printf("%d side lines, mean length %.0f px, worst end error %.3f px, z^2/dof %.2f; outer refused %d, "
              "crease refused %d\n", lines, len / lines, worst, z2 / lines, refused_outer, refused_crease);
  ASSERT_EQ(lines + refused_outer + refused_crease, 40);  // inner_left_front, the two back and the two outer corners, 8 frames
  EXPECT_GE(lines + refused_crease, 24);  // the three inner corners with a vertical edge, 8 frames
  EXPECT_LE(refused_crease, 2);  // of 8 frames (0 built by GCC -O3, 1 by clang-14 -O1 with ASan)
  EXPECT_GT(len / lines, 100.0);
  EXPECT_LT(worst, 0.15);  // 0.099 px measured (8 frames); the ends' std ~0.04 px
  EXPECT_LT(z2 / lines, 3.0);  // 1.33 measured: the predicted covariance is honest
  // Off: no side lines.
  CornerOptions off;
  off.side_edges = false;
  const Shot shot = sim.online_shot(7);
  const Frame f = sim.render(shot);
  for (const auto& o : extract_corners(f.image, paper().camera, corner_models(paper(), shot.cam_from_gripper),
                                       shot.cam_from_gripper, off))
    EXPECT_FALSE(o.side.visible);
}

TEST(CornerSides, AnOccludedSideEdgeIsNotReportedWrong) {
  // A dark block standing in front of the left finger's side edge, a thin plate
  // 28-40 mm above the fingertips: the line is either refused or measured
  // on its clean part, on the true edge; never pulled onto the block.
  Scenario s = paper();
  const SelfViewSimulator clean(s);
  s.scene.object_size_m << 0.008, 0.001, 0.012;
  s.scene.object_centre_in_gripper_m << -0.022, -0.0095, -0.034;
  const SelfViewSimulator sim(s);
  int refused = 0;
  for (std::uint64_t seed : {3u, 4u, 5u}) {
    const Shot shot = sim.online_shot(seed);
    const Frame f = sim.render(shot);
    const auto models = corner_models(s, shot.cam_from_gripper);
    const auto obs = extract_corners(f.image, s.camera, models, shot.cam_from_gripper);
    ASSERT_EQ(obs[0].name, "inner_left_front");
    std::printf("corner %s (%s), side: %s\n", obs[0].visible ? "found" : "not found", obs[0].reason.c_str(),
                obs[0].side.reason.c_str());
    ASSERT_TRUE(obs[0].visible) << "the plate is above the corner: " << obs[0].reason;
    if (!obs[0].side.visible) {
      ++refused;
      EXPECT_FALSE(obs[0].side.reason.empty());
      continue;
    }
    const Eigen::Vector2d e = side_line_error(s.camera, models[0], shot.cam_from_gripper, obs[0].side);
    std::printf("occluded side edge measured: %.0f px long, end errors [% .3f % .3f] px\n",
                obs[0].side.s_max_px - obs[0].side.s_min_px, e.x(), e.y());
    EXPECT_LT(e.cwiseAbs().maxCoeff(), 0.15);
  }
  std::printf("occluded side edge refused in %d of 3 frames\n", refused);
  // An image without a gripper: no side line either.
  const cv::Mat flat(576, 768, CV_8U, cv::Scalar(128));
  const Eigen::Isometry3d nominal = paper().mount.cam_from_gripper();
  for (const auto& o : extract_corners(flat, paper().camera, corner_models(paper(), nominal), nominal))
    EXPECT_FALSE(o.side.visible) << o.name;
}

// Each edge point's standard deviation comes from its own step fit (the pixels' residual about the
// fitted step). Over a straight edge the points' scatter about their line must then match it: the
// edge's residual_px against its point_sigma_px, the median over the edges found, on two scenarios
// at three read noises.
TEST(Corners, EdgePointsKnowTheirOwnScatter) {
  for (const std::string name : {"paper", "baxter_c920"}) {
    for (const double read_noise : {2.0, 4.0, 8.0}) {
      Scenario s = load_scenario(std::string(SELFVIEW_SOURCE_DIR) + "/config/scenarios/" + name + ".yaml");
      s.imaging.read_noise_grey = read_noise;
      const SelfViewSimulator sim(s);
      std::mt19937_64 rng(17);
      std::vector<double> ratio;
      for (int i = 0; i < 8; ++i) {
        const std::uint64_t shot_seed = rng();  // before the disturbance's draws, on any compiler
        const Shot shot = sim.online_shot(shot_seed, sim.draw_disturbance(size_t(i) % s.cases.size(), rng));
        const Frame f = sim.render(shot);
        for (const auto& o : extract_corners(f.image, s.camera, corner_models(s, shot.cam_from_gripper),
                                             shot.cam_from_gripper))
          for (int k = 0; k < 2 && o.visible; ++k) {
            ASSERT_GT(o.quality.point_sigma_px[k], 0.0) << o.name;
            ratio.push_back(o.quality.residual_px[k] / o.quality.point_sigma_px[k]);
          }
      }
      ASSERT_GE(ratio.size(), 40u) << name;
      std::sort(ratio.begin(), ratio.end());
      const double median = ratio[ratio.size() / 2];
      std::printf("%s, read noise %.0f: %zu edges, residual / point sigma median %.2f (quartiles %.2f %.2f)\n",
                  name.c_str(), read_noise, ratio.size(), median, ratio[ratio.size() / 4], ratio[3 * ratio.size() / 4]);
      EXPECT_GT(median, 0.6) << name << " " << read_noise;
      EXPECT_LT(median, 1.4) << name << " " << read_noise;
    }
  }
}

// A dim or noisy edge scatters its points more without bending: a soft shadow (3:1) that dims the
// table behind a finger to the finger's own shade along part of an edge, or a read noise of 8 grey.
// On two scenarios, the same seeded frames with the straightness limit scaled with the points' own
// sigma and with the fixed limit alone (max_residual_sigmas 0: straight only within 0.2 px rms):
// more corners, none invented, no worse.
TEST(Corners, ADimOrNoisyEdgeIsNotCalledBent) {
  for (const std::string name : {"paper", "baxter_c920"}) {
    for (const bool shadow : {true, false}) {
      Scenario s = load_scenario(std::string(SELFVIEW_SOURCE_DIR) + "/config/scenarios/" + name + ".yaml");
      if (shadow)
        s.imaging.shadow_depth = 2.0 / 3.0, s.imaging.shadow_width_px = 150.0, s.imaging.shadow_angle_rad = 2.0;
      else
        s.imaging.read_noise_grey = 8.0;
      CornerOptions fixed, adaptive;
      fixed.max_residual_sigmas = 0.0;
      // The on-line calibrator's gate at its default noise (3 x sigma_px 0.05): this test is of the
      // straightness limit, not of the noisier corners the extractor also reports.
      fixed.max_std_px = adaptive.max_std_px = 0.15;
      const OptionComparison c = compare_options(s, fixed, adaptive, 16, 48);
      const Errors &ef = c.a, &ea = c.b;
      const int visible = c.visible;
      std::printf("%s, %s: %d visible; residual limit fixed %d found, rms %.3f px; scaled with the points' "
                  "sigma %d found, rms %.3f px, worst %.3f px\n",
                  name.c_str(), shadow ? "shadow 3:1" : "read noise 8", visible, ef.n, ef.rms(), ea.n, ea.rms(),
                  ea.worst);
      EXPECT_EQ(ea.false_visible, 0) << name;
      EXPECT_GE(ea.n, ef.n) << name;
      // At read noise 8: paper 79 -> 83, Baxter 42 -> 57 of 96. In the shadow the step fit's fallback
      // already keeps those points close enough to their line (paper 93 of 96 either way); the
      // corner lost on Baxter is one whose fading edge leaves it too uncertain (max_std_px).
      if (!shadow) EXPECT_GE(ea.n, ef.n + 3) << name;
      EXPECT_LT(ea.worst, 0.6) << name;
      EXPECT_LT(ea.rms(), 1.3 * ef.rms()) << name;
    }
  }
}

// At a read noise of 8 grey the noise of a pixel's gradient is a third of a fingertip edge's, so the
// fixed flank test (nothing within 2.5-3.5 px above a quarter of the peak) refused most scan lines
// and with them most corners. The flank test also allows for the noise measured around the corner
// (CornerOptions::flank_noise_sigmas). On two scenarios, the same seeded frames with it and
// without: more corners found, none invented, and at the nominal read noise no change.
TEST(Corners, ANoisyCameraKeepsItsCorners) {
  for (const std::string name : {"paper", "baxter_c920"}) {
    for (const double read_noise : {8.0, 2.0}) {
      Scenario s = load_scenario(std::string(SELFVIEW_SOURCE_DIR) + "/config/scenarios/" + name + ".yaml");
      s.imaging.read_noise_grey = read_noise;
      CornerOptions fixed, with_noise;
      fixed.flank_noise_sigmas = 0.0;
      fixed.max_std_px = with_noise.max_std_px = 0.15;  // the on-line calibrator's gate, as above
      const OptionComparison c = compare_options(s, fixed, with_noise, 20, 41);
      const Errors &ef = c.a, &en = c.b;
      const int visible = c.visible;
      std::printf("%s, read noise %.0f: %d visible; flank test by ratio alone %d found, rms %.3f px; "
                  "allowing for the noise %d found, rms %.3f px, worst %.3f px\n",
                  name.c_str(), read_noise, visible, ef.n, ef.rms(), en.n, en.rms(), en.worst);
      EXPECT_EQ(en.false_visible, 0) << name;
      if (read_noise > 2.0) {
        // Paper 97 -> 105, Baxter 42 -> 72 of 120 (before the step fit's fixed-width fallback, which
        // helps both: 67 -> 97 and 1 -> 46).
        EXPECT_GE(en.n, ef.n + visible / 16) << name;
        EXPECT_LT(en.worst, 0.6) << name;
        if (ef.n >= 20) EXPECT_LT(en.rms(), 1.15 * ef.rms()) << name;  // the corners it adds are no worse
      } else {
        EXPECT_GE(en.n, ef.n) << name;
        EXPECT_LT(en.rms(), 1.05 * ef.rms()) << name;
      }
    }
  }
}

// Each edge's line fitted to every pixel along it (CornerOptions::pixel_line_fit) against the line
// through the scan lines' step fits alone, on the same seeded frames of three cameras and grippers,
// on-line and PCC: no corner invented, at most one lost, and the rms down over each scenario's frames
// (measured: 0.73 / 0.80 of the scan lines' on the paper's on-line / PCC frames, 0.78 / 0.82 on the
// Baxter's, 1.07 / 0.70 on the Franka's; its on-line back corners, where the grazing tip face shows as
// a second step beside the edge, are the exception, and no mode may be more than 10 % worse).
TEST(Corners, EdgeLinesFromEveryPixelAreCloserToTheTruth) {
  for (const std::string name : {"paper", "baxter_c920", "franka_d435"}) {
    const Scenario s = load_scenario(std::string(SELFVIEW_SOURCE_DIR) + "/config/scenarios/" + name + ".yaml");
    CornerOptions scan_lines, every_pixel;
    scan_lines.pixel_line_fit = false;
    every_pixel.pixel_line_fit = true;
    double sq_a = 0.0, sq_b = 0.0;
    for (const bool pcc : {false, true}) {
      const OptionComparison c = compare_options(s, scan_lines, every_pixel, 8, 61, pcc);
      std::printf("%-12s %-8s of %d visible: scan lines %d found, rms %.4f px; every pixel %d found, rms %.4f px "
                  "(%.2f)\n",
                  name.c_str(), pcc ? "PCC" : "on-line", c.visible, c.a.n, c.a.rms(), c.b.n, c.b.rms(),
                  c.b.rms() / c.a.rms());
      EXPECT_EQ(c.b.false_visible, 0) << name << " " << pcc;
      EXPECT_GE(c.b.n, c.a.n - 1) << name << " " << pcc;
      EXPECT_LT(c.b.rms(), 1.1 * c.a.rms()) << name << " " << pcc;
      EXPECT_LT(c.b.worst, 0.5) << name << " " << pcc;
      sq_a += c.a.sq, sq_b += c.b.sq;
    }
    EXPECT_LT(std::sqrt(sq_b), 0.9 * std::sqrt(sq_a)) << name;
  }
}

// The edges' lines where the finger stands against a plain background, and
// against the table's texture as the scenarios render it (noise-free, so
// only the background differs). The texture's grey varies by a grey level or
// two within the blur of an edge, and a least-squares step reads a slope
// across the edge as a shift: a few hundredths of a pixel, and always the
// same, since the table moves with the gripper in the on-line frames. The
// estimator itself, on a plain background, is unbiased.
TEST(Corners, EdgeLinesAreUnbiasedOnAPlainBackground) {
  for (const std::string name : {"paper", "baxter_c920", "franka_d435"}) {
    Scenario s = load_scenario(std::string(SELFVIEW_SOURCE_DIR) + "/config/scenarios/" + name + ".yaml");
    s.imaging.read_noise_grey = 0.0, s.imaging.shot_noise = false;
    const SelfViewSimulator sim(s);
    Imaging exposure = s.imaging;
    exposure.psf_sigma_px = 0.0;  // applied by the renderer
    RenderOptions ro;
    ro.psf_sigma_px = s.imaging.psf_sigma_px;
    const Renderer renderer(s.camera, ro);
    std::mt19937_64 rng(67);
    double worst_mean[2] = {0.0, 0.0};
    for (const bool plain : {false, true}) {
      std::map<std::string, std::pair<double, int>> offset;  // per corner and edge: sum, count
      for (int frame = 0; frame < 3; ++frame) {
        const Shot shot = sim.online_shot(rng(), sim.draw_disturbance(0, rng));
        Scene scene = sim.scene(shot);
        if (plain)
          for (Plane& p : scene.planes) p.material.kind = PlaneMaterial::Kind::kUniform, p.material.texture = nullptr;
        std::vector<float> radiance;
        renderer.render(scene, &radiance);
        const cv::Mat image = expose(s.camera, radiance, exposure, shot.seed);
        const auto models = corner_models(s, shot.cam_from_gripper);
        const auto obs = extract_corners(image, s.camera, models, shot.cam_from_gripper, {});
        for (size_t k = 0; k < obs.size(); ++k) {
          if (!obs[k].visible) continue;
          const CornerModel& m = models[k];
          for (int q = 0; q < 2; ++q) {
            // The true edge in ideal pixels, at the middle of its length in view (at most 40 px out).
            auto ideal = [&](const Eigen::Vector3d& P) {
              const Eigen::Vector3d c = shot.cam_from_gripper * P;
              return Eigen::Vector2d(s.camera.cx + s.camera.fx * c.x() / c.z(), s.camera.cy + s.camera.fy * c.y() / c.z());
            };
            const Eigen::Vector2d a = ideal(m.in_gripper), b = ideal(m.in_gripper + 1e-3 * m.edge_dir[q]);
            const Eigen::Vector2d d = (b - a).normalized(), n(-d.y(), d.x());
            const Eigen::Vector2d x = a + 20.0 * d;
            const Eigen::Vector2d fd = obs[k].quality.edge_dir[q], fn(-fd.y(), fd.x());
            const double off = fn.dot(obs[k].quality.edge_point[q] - x) / fn.dot(n);  // fitted line - truth, along n
            auto& acc = offset[m.name + " " + std::to_string(q)];
            acc.first += off, acc.second += 1;
          }
        }
      }
      for (const auto& [edge, acc] : offset) worst_mean[plain] = std::max(worst_mean[plain], std::abs(acc.first / acc.second));
      EXPECT_GE(offset.size(), 8u) << name;
    }
    std::printf("%-12s largest mean offset of an edge's line from the truth: textured table %.4f px, plain %.4f px\n",
                name.c_str(), worst_mean[0], worst_mean[1]);
    EXPECT_LT(worst_mean[1], 0.01) << name;
  }
}

// Under defocus most of a corner's error repeats from frame to frame. Part of it is the table behind
// the fingers: blurred by 2 px, its texture moves the edges more. The same seeded on-line frames of
// three scenarios with the table plain (scene.table_texture 0): the rms falls on each; how much of
// the largest per-corner mean error goes with the texture depends on the scenario (printed).
TEST(Corners, TheTablesTextureIsPartOfTheErrorUnderDefocus) {
  for (const std::string name : {"franka_d435", "baxter_c920", "paper"}) {
    double worst_mean[2] = {0.0, 0.0}, rms[2] = {0.0, 0.0};
    for (const bool plain : {false, true}) {
      Scenario s = load_scenario(std::string(SELFVIEW_SOURCE_DIR) + "/config/scenarios/" + name + ".yaml");
      s.imaging.psf_sigma_px = 2.0;
      if (plain) s.scene.table_texture = 0.0;
      std::vector<Eigen::Vector2d> sum(s.gripper_points.size(), Eigen::Vector2d::Zero());
      std::vector<int> n(s.gripper_points.size(), 0);
      Errors e;
      for (const ObservedFrame& o : observe_online_frames(s, 16, 71))
        for (size_t k = 0; k < o.obs.size(); ++k) {
          const CornerTruth& t = o.frame.truth.corners[k];
          e.add(o.obs[k], t);
          if (o.obs[k].visible && t.visible) sum[k] += o.obs[k].px - t.px, ++n[k];
        }
      for (size_t k = 0; k < sum.size(); ++k)
        if (n[k] >= 8) worst_mean[plain] = std::max(worst_mean[plain], (sum[k] / n[k]).norm());
      rms[plain] = e.rms();
    }
    std::printf("%s, PSF 2 px: largest mean corner error %.3f px with the textured table, %.3f px with a plain one; "
                "rms %.3f and %.3f px\n",
                name.c_str(), worst_mean[0], worst_mean[1], rms[0], rms[1]);
    EXPECT_LT(rms[1], rms[0]) << name;
  }
}

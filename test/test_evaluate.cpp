#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include <nlohmann/json.hpp>

#include "cli_run.h"
#include "test_files.h"
#include "paper_scenario.h"
#include "selfview/eval/crb.h"
#include "selfview/eval/evaluate_corners.h"
#include "selfview/eval/evaluate_offline.h"
#include "selfview/eval/evaluate_points.h"
#include "selfview/eval/sweep.h"
#include "selfview/differential.h"
#include "selfview/sim/imaging.h"
#include "selfview/sim/self_viewing.h"

using namespace selfview;

namespace {
const std::string kPaper = std::string(SELFVIEW_SOURCE_DIR) + "/config/scenarios/paper.yaml";
const Scenario& paper() { return test::paper_scenario(); }

std::string tmpdir(const std::string& name) { return test::fresh_test_dir("selfview_evaluate_" + name).string(); }
using test::read_json;
using test::run_cli_quietly;
}  // namespace

TEST(EvaluatePoints, IteratedFourPointUpdateIsWithinTenPercentOfTheCrlb) {
  // The acceptance figure: 2000 trials, both cases, every axis.
  const Scenario s = load_scenario(kPaper);
  EvaluationOptions o;
  o.trials = 2000;
  const EvaluationReport r = evaluate_points(s, o);
  ASSERT_EQ(r.cases.size(), 2u);
  for (const auto& c : r.cases) {
    const AxisStats& it = c.methods.at("4P-I");
    EXPECT_EQ(it.failures, 0);
    const Eigen::Vector3d bound = c.crlb_m.at("4P");
    for (int a = 0; a < 3; ++a)
      EXPECT_NEAR(it.rms(a) / bound(a), 1.0, 0.10) << c.name << " axis " << a;
    // More points never hurt the bound; with 3 points it is worse in every axis, and so is 3P-U.
    for (int a = 0; a < 3; ++a) {
      EXPECT_LE(c.crlb_m.at("6P")(a), c.crlb_m.at("4P")(a) * (1.0 + 1e-9));
      EXPECT_GT(c.crlb_m.at("3P")(a), c.crlb_m.at("4P")(a));
    }
    EXPECT_GT(c.methods.at("3P-U").rms.norm(), c.methods.at("4P-U").rms.norm());
    // The exact update moves the TCP exactly as the paper's (it differs in orientation only).
    EXPECT_NEAR(c.methods.at("4P-E").rms.norm(), c.methods.at("4P-U").rms.norm(), 1e-12);
    EXPECT_LE(it.rms.norm(), c.methods.at("4P-U").rms.norm() * 1.01);
  }
  EXPECT_GT(std::abs(r.cases[1].mean_tcp_displacement_m.y()), 0.004);
  EXPECT_GT(r.cases[0].mean_tcp_displacement_m.x(), 0.0012);
}

TEST(EvaluatePoints, NoiseFreeTheIterationRemovesThePapersLinearisationError) {
  const Scenario s = load_scenario(kPaper);
  EvaluationOptions o;
  o.trials = 20;
  o.corner_sigma_px = 0.0;
  const EvaluationReport r = evaluate_points(s, o);
  for (const auto& c : r.cases) {
    EXPECT_LT(c.methods.at("4P-I").max_abs.maxCoeff(), 1e-9) << c.name;
    EXPECT_LT(c.methods.at("6P-I").max_abs.maxCoeff(), 1e-9) << c.name;
    EXPECT_GT(c.methods.at("4P-U").max_abs.maxCoeff(), 1e-7) << c.name;  // first order: a bias
  }
  // The bias is second order: the same turn three times larger gives about nine times the bias.
  Scenario one = s;
  one.cases.resize(1);
  one.cases[0].spread = 0.0;
  one.cases[0].axis_jitter_rad = 0.0;
  one.cases[0].tcp_displacement_m = 0.0005;
  Scenario three = one;
  three.cases[0].tcp_displacement_m = 0.0015;
  const double b1 = evaluate_points(one, o).cases[0].methods.at("4P-U").rms.norm();
  const double b3 = evaluate_points(three, o).cases[0].methods.at("4P-U").rms.norm();
  EXPECT_NEAR(b3 / b1, 9.0, 1.5);
}

TEST(EvaluatePoints, SameSeedSameNumbersOtherSeedOtherNumbers) {
  const Scenario s = load_scenario(kPaper);
  EvaluationOptions o;
  o.trials = 50;
  const auto a = to_json(evaluate_points(s, o));
  const auto b = to_json(evaluate_points(s, o));
  EXPECT_EQ(a, b);
  o.seed = 99;
  EXPECT_NE(to_json(evaluate_points(s, o)), a);
}

TEST(EvaluatePoints, JsonHasTheDocumentedShape) {
  const Scenario s = load_scenario(kPaper);
  EvaluationOptions o;
  o.trials = 10;
  const nlohmann::json j = to_json(evaluate_points(s, o));
  EXPECT_EQ(j["scenario"], "paper");
  ASSERT_EQ(j["cases"].size(), 2u);
  for (const auto& c : j["cases"]) {
    EXPECT_TRUE(c["name"].is_string());
    EXPECT_EQ(c["tcp_displacement_mm"].size(), 3u);
    for (const char* m : {"3P-U", "4P-U", "5P-U", "3P-E", "4P-E", "5P-E", "4P-I", "6P-I"}) {
      ASSERT_TRUE(c["methods"].contains(m)) << m;
      for (const char* k : {"mean_mm", "max_mm", "rms_mm"}) EXPECT_EQ(c["methods"][m][k].size(), 3u);
    }
    for (const char* set : {"3P", "4P", "5P", "6P"}) EXPECT_EQ(c["crlb_mm"][set].size(), 3u) << set;
  }
}

TEST(Cli, EvaluateWritesJsonAtomicallyAndReportsBadInput) {
  namespace fs = std::filesystem;
  const fs::path dir = test::fresh_test_dir("selfview_cli");
  const fs::path out = dir / "out.json";
  const std::string cmd = std::string(SELFVIEW_CLI) + " evaluate " + kPaper +
                          " --mode points --trials 5 --quiet --json " + out.string();
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  std::ifstream in(out);
  const nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_EQ(j["cases"][0]["methods"]["4P-U"]["trials"], 5);
  for (const auto& e : fs::directory_iterator(dir)) EXPECT_EQ(e.path(), out) << "left behind: " << e.path();

  // A bad scenario fails with a message naming the file, and leaves the old output alone.
  const fs::path bad = dir / "bad.yaml";
  std::ofstream(bad) << "version: 1\nname: x\n";
  const std::string err = (dir / "err.txt").string();
  const std::string bad_cmd = std::string(SELFVIEW_CLI) + " evaluate " + bad.string() + " --json " +
                              out.string() + " 2> " + err;
  EXPECT_NE(std::system(bad_cmd.c_str()), 0);
  std::ifstream e(err);
  const std::string msg((std::istreambuf_iterator<char>(e)), {});
  EXPECT_NE(msg.find(bad.string()), std::string::npos) << msg;
  EXPECT_NE(msg.find("seed"), std::string::npos) << msg;
  std::ifstream again(out);
  EXPECT_EQ(nlohmann::json::parse(again), j);
}

// ---------------------------------------------------------------- the corner evaluation (evaluate --mode corners)
namespace corner_eval {
using namespace selfview::detect;
// The every-pixel fit's band reaches the rows that run that fit, the PCC rows, and no others; the
// command line refuses a band under a pixel, naming the option.
TEST(CornerEvaluation, TheEveryPixelBandReachesThePccRows) {
  CornerEvaluationOptions o;
  o.frames = 2;
  o.seed = 33;
  o.degradation = false;
  o.supersamples = 34;
  CornerEvaluationOptions wide = o;
  wide.pixel_fit_half_px = 6.0;
  const CornerEvaluation a = evaluate_corners(paper(), o), b = evaluate_corners(paper(), wide);
  EXPECT_EQ(to_json(a)["supersamples"], 34);
  EXPECT_EQ(to_json(b)["pixel_fit_half_px"], 6.0);
  ASSERT_EQ(a.rows.size(), b.rows.size());
  for (size_t i = 0; i < a.rows.size(); ++i) {
    const bool pcc = a.rows[i].label.rfind("PCC", 0) == 0;
    EXPECT_EQ(a.rows[i].found, b.rows[i].found) << a.rows[i].label;
    if (pcc) {
      EXPECT_NE(a.rows[i].rms_px, b.rows[i].rms_px) << a.rows[i].label;
    } else {
      EXPECT_EQ(a.rows[i].rms_px, b.rows[i].rms_px) << a.rows[i].label;
    }
  }
  namespace fs = std::filesystem;
  const std::string err = test::test_tmp_path("selfview_band", "err.txt");
  EXPECT_NE(std::system((std::string(SELFVIEW_CLI) + " evaluate " + kPaper +
                         " --mode corners --pixel-fit-half 0.5 --quiet > /dev/null 2> " + err)
                            .c_str()),
            0);
  std::ifstream e(err);
  const std::string msg((std::istreambuf_iterator<char>(e)), {});
  EXPECT_NE(msg.find("--pixel-fit-half"), std::string::npos) << msg;
}

TEST(CornerEvaluation, ReportsCornersAndDiscsAgainstTheTruth) {
  CornerEvaluationOptions o;
  o.frames = 3;
  o.seed = 31;
  o.degradation = false;
  const CornerEvaluation ev = evaluate_corners(paper(), o);
  ASSERT_EQ(ev.rows.size(), 5u);
  ASSERT_EQ(ev.disc_rows.size(), 2u);
  for (const CornerStats& r : ev.rows) {
    EXPECT_EQ(r.frames, 3) << r.label;
    EXPECT_EQ(r.invented, 0) << r.label;
    EXPECT_GT(r.found, 0) << r.label;
    EXPECT_LT(r.worst_px, 0.5) << r.label;
    // The Cramér-Rao bound of the found corners: finite, and a bound (a few frames' rms may fall a
    // little below it by chance, not far).
    EXPECT_TRUE(std::isfinite(r.crb_px) && r.crb_px > 0.0) << r.label << ": " << r.crb_px;
    EXPECT_GT(r.rms_px, 0.7 * r.crb_px) << r.label;
    EXPECT_LE(r.bias_px, r.rms_px + 1e-12) << r.label;  // rms^2 = bias^2 + scatter^2
    // The bound over the stretches of the edges the extractor scans: from fewer pixels than the whole
    // edges, so no lower; the near end alone (3 px of an edge a hundred long) costs several per cent.
    EXPECT_TRUE(std::isfinite(r.span_crb_px)) << r.label << ": " << r.span_crb_px;
    EXPECT_GT(r.span_crb_px, 1.02 * r.crb_px) << r.label;
    EXPECT_LT(r.span_crb_px, 2.0 * r.crb_px) << r.label;
  }
  for (const CornerStats& r : ev.disc_rows) {
    EXPECT_EQ(r.invented, 0) << r.label;              // a disc with a hidden rim is never reported
    EXPECT_GE(r.found, 0.9 * r.truth_visible) << r.label;
    EXPECT_LT(r.rms_px, 0.03) << r.label;             // the disc target
    EXPECT_TRUE(std::isfinite(r.crb_px) && r.crb_px > 0.0) << r.label << ": " << r.crb_px;
    EXPECT_GT(r.rms_px, 0.7 * r.crb_px) << r.label;
  }
  const nlohmann::json j = to_json(ev);
  EXPECT_EQ(j["discs"].size(), 2u);
  EXPECT_EQ(j["corners"].size(), 5u);
  EXPECT_TRUE(j["corners"][0]["crb_px"].is_number());
  EXPECT_TRUE(j["corners"][0]["bias_px"].is_number());
  EXPECT_TRUE(j["corners"][0]["span_crb_px"].is_number());
  EXPECT_NE(format_table(ev).find("disc centres"), std::string::npos);
  EXPECT_NE(format_table(ev).find("rms/CRB"), std::string::npos);
  EXPECT_NE(format_table(ev).find("rms/span"), std::string::npos);
}

// How near the extractor's edges come to the bound on the renderer's own frames, and what keeps them
// from it. Each frame's expected image is exposed again and again with fresh noise (the renderer's
// noise model, rounded to 8 bits), so the scatter of each fitted edge about its own mean is the
// noise's part of its error alone, apart from the pose's bias (the table's texture, the model). An
// edge's offset at the corner has the bound 1 / (k w) over the stretch the extractor scans
// (docs/crb.md); an estimator that finds each pixel run's two levels from its own pixels keeps the
// share r of k (eval::level_nuisance_efficiency over the band the edge's line was fitted to,
// CornerQuality::band_half_px: +-3.5 px, times the blur's scale for a blurrier edge). On the on-line
// frames of two scenarios the every-pixel fit comes within 1.1-1.3 of that reduced bound (three noise
// seeds), and the scan lines alone, which see about a third of the runs, scatter 1.5-1.7 times it. On
// a PCC image the fit is at 1.3-1.9: the dark discs beside the fingertip edges. The runs next to a
// disc are not a step and are left out. With discs of the plate's own shade, the same PCC images are
// as near as the on-line frames.
TEST(CornerEvaluation, TheEveryPixelFitScattersNearTheBoundLessTheLevels) {
  struct Fit {
    const char* name;
    detect::CornerOptions options;
    double var_sum = 0.0, reduced_sum = 0.0;
    int edges = 0;
  };
  double every_pixel_online[2] = {}, scan_lines_online[2] = {};
  int sc = 0;
  for (const char* file : {"paper.yaml", "franka_d435.yaml"}) {
    const Scenario scenario = load_scenario(std::string(SELFVIEW_SOURCE_DIR) + "/config/scenarios/" + file);
    for (const char* view : {"on-line", "PCC", "PCC, plain discs"}) {
      const bool online = view[0] == 'o', plain = std::string(view).find("plain") != std::string::npos;
      Scenario s = scenario;
      if (plain) s.scene.disc_albedo = s.scene.plate_albedo;
      const sim::SelfViewSimulator sim(s, sim::evaluation_render_options());
      // On-line frames with both fits on the same noisy images; PCC images with the every-pixel fit,
      // as the off-line calibration runs it.
      std::vector<Fit> fits = {{"every pixel", detect::offline_corner_options()}};
      if (online) fits.push_back({"scan lines only", detect::CornerOptions{}});
      std::mt19937_64 rng(41);
      cv::RNG noise_rng(43);
      constexpr int kFrames = 8, kDraws = 8;
      for (int f = 0; f < kFrames; ++f) {
        const auto d = sim.draw_disturbance(size_t(f) % s.cases.size(), rng);
        const sim::Shot shot = online ? sim.online_shot(rng(), d) : sim.random_pcc_shot(rng, d);
        cv::Mat expected;
        const sim::Frame frame = sim.render(shot, nullptr, &expected);
        const auto models = detect::corner_models(s, shot.cam_from_gripper);
        std::optional<detect::ContactPlate> contact;
        if (shot.has_plate)
          contact = detect::ContactPlate{shot.cam_from_plate, s.plate.cols, s.plate.rows, s.plate.pitch_m,
                                         0.5 * s.plate.disc_diameter_m};
        cv::Mat sd(expected.size(), CV_32F);
        for (int y = 0; y < sd.rows; ++y)
          for (int x = 0; x < sd.cols; ++x)
            sd.at<float>(y, x) = float(std::sqrt(sim::noise_variance(s.imaging, expected.at<float>(y, x))));
        // Per fit, corner and edge: the fitted line's offset from the true corner along the true
        // normal (ideal px) in every draw that found the corner, and the stretch it scanned.
        std::vector<std::vector<std::array<std::vector<double>, 2>>> offsets(
            fits.size(), std::vector<std::array<std::vector<double>, 2>>(models.size()));
        std::vector<std::vector<detect::CornerQuality>> quality(
            fits.size(), std::vector<detect::CornerQuality>(models.size()));
        cv::Mat img, noise(expected.size(), CV_32F);
        for (int r = 0; r < kDraws; ++r) {
          noise_rng.fill(noise, cv::RNG::NORMAL, 0.0, 1.0);
          cv::Mat(expected + sd.mul(noise)).convertTo(img, CV_8U);  // rounded to the nearest, saturated
          for (size_t q = 0; q < fits.size(); ++q) {
            const auto obs = detect::extract_corners(img, s.camera, models, shot.cam_from_gripper,
                                                     fits[q].options, contact ? &*contact : nullptr);
            for (size_t k = 0; k < models.size(); ++k) {
              if (!obs[k].visible || !frame.truth.corners[k].visible) continue;
              const Eigen::Vector3d corner = shot.cam_from_gripper * models[k].in_gripper;
              const Eigen::Vector2d ci = *project_ideal(s.camera, corner);
              for (int e = 0; e < 2; ++e) {
                const Eigen::Vector3d along = shot.cam_from_gripper.linear() * models[k].edge_dir[e];
                const Eigen::Vector2d t =
                    (*project_ideal(s.camera, corner + 0.002 * along) - ci).normalized();
                Eigen::Matrix2d M;  // where the fitted line crosses the true normal through the true corner
                M << Eigen::Vector2d(-t.y(), t.x()), -obs[k].quality.edge_dir[e];
                offsets[q][k][size_t(e)].push_back(
                    M.colPivHouseholderQr().solve(obs[k].quality.edge_point[e] - ci)(0));
              }
              quality[q][k] = obs[k].quality;
            }
          }
        }
        for (size_t q = 0; q < fits.size(); ++q)
          for (size_t k = 0; k < models.size(); ++k) {
            if (offsets[q][k][0].size() < size_t(kDraws)) continue;  // found in every draw
            const auto ev = detect::corner_edge_evidence(s, expected, models[k], shot.cam_from_gripper);
            ASSERT_TRUE(ev) << models[k].name;
            for (int e = 0; e < 2; ++e) {
              eval::EdgeEvidence edge = (*ev)[size_t(e)];  // over the stretch the extractor scanned
              const double len = edge.t1_px;
              edge.t0_px = std::min(quality[q][k].span_px[e][0], len);
              edge.t1_px = std::min(quality[q][k].span_px[e][1], len);
              eval::EdgeBlur blur;
              blur.psf_sigma_px = s.imaging.psf_sigma_px;
              blur.normal = Eigen::Vector2d(-edge.dir.y(), edge.dir.x());
              // The levels' share of the pixels within the band the line was fitted to.
              ASSERT_GT(quality[q][k].band_half_px[e], 0.0);
              const double r = eval::level_nuisance_efficiency(blur, quality[q][k].band_half_px[e]);
              const std::vector<double>& o = offsets[q][k][size_t(e)];
              double mean = 0.0, var = 0.0;
              for (const double x : o) mean += x / double(o.size());
              for (const double x : o) var += (x - mean) * (x - mean) / double(o.size() - 1);
              fits[q].var_sum += var;
              fits[q].reduced_sum += 1.0 / (eval::edge_offset_information(edge) * r);
              ++fits[q].edges;
            }
          }
      }
      for (const Fit& fit : fits) {
        ASSERT_GE(fit.edges, 4 * kFrames) << file;
        const double ratio = std::sqrt(fit.var_sum / fit.reduced_sum);
        std::printf("[          ] %-17s %-16s %-15s %3d edges: scatter %.4f px, %.2f x the bound less the "
                    "levels (%.4f px)\n",
                    file, view, fit.name, fit.edges, std::sqrt(fit.var_sum / fit.edges), ratio,
                    std::sqrt(fit.reduced_sum / fit.edges));
        // A bound, less the sampling error.
        EXPECT_GT(ratio, 0.85) << file << ", " << view << ", " << fit.name;
        const bool every = &fit == &fits[0];
        EXPECT_LT(ratio, (online || plain) && every ? 1.45 : 2.2) << file << ", " << view << ", " << fit.name;
        if (online) (every ? every_pixel_online : scan_lines_online)[sc] = ratio;
      }
    }
    // The scan lines alone scatter more than the every-pixel fit (measured: by a quarter).
    EXPECT_GT(scan_lines_online[sc], 1.15 * every_pixel_online[sc]) << file;
    ++sc;
  }
}

// The disc rows' bound, read from an expected image, is the circle's bound of the scenario's blur
// and noise: a synthetic blurred disc (contrast 150 grey, the scenario's PSF and the pixel's box as
// one Gaussian) at the principal point of a fronto-parallel plate.
TEST(CornerEvaluation, DiscBoundFromAnImageIsTheCirclesBound) {
  Scenario s = paper();
  const sim::SelfViewSimulator sim(s);
  const double Z = 0.15;
  Eigen::Isometry3d cam_from_plate = Eigen::Isometry3d::Identity();
  cam_from_plate.translation() << -3 * s.plate.pitch_m, -3 * s.plate.pitch_m, Z;  // disc (3, 3) on the axis
  const sim::Scene scene = sim.scene(sim.plate_shot(cam_from_plate, 1));
  const sim::Plane& plate = scene.planes[0];
  const CameraModel& cam = s.camera;
  const Eigen::Vector2d p0(cam.cx, cam.cy);
  const double R = cam.fx * plate.material.disc_radius / Z;
  const double sigma = std::sqrt(s.imaging.psf_sigma_px * s.imaging.psf_sigma_px + 1.0 / 12.0);
  const double B = 200.0, c = 150.0;
  cv::Mat expected(cam.height, cam.width, CV_32F);
  for (int v = 0; v < cam.height; ++v)
    for (int u = 0; u < cam.width; ++u) {
      const double r = (Eigen::Vector2d(u, v) - p0).norm();
      expected.at<float>(v, u) = float(B - c * 0.5 * std::erfc(-(R - r) / (sigma * std::sqrt(2.0))));
    }
  const eval::PointBound got = disc_centre_bound_in_image(s, expected, plate, 3, 3);
  ASSERT_TRUE(got.finite);
  eval::EdgeBlur blur;
  blur.psf_sigma_px = s.imaging.psf_sigma_px;
  blur.normal = Eigen::Vector2d(1.0, 1.0).normalized();  // the box's J, averaged round the rim, is near the diagonal's
  const double v = 0.5 * (sim::noise_variance(s.imaging, B) + sim::noise_variance(s.imaging, B - c));
  const double k = c * c * eval::line_spread_energy(blur) / v;
  const eval::PointBound want = eval::circle_centre_bound(R, k);
  std::printf("disc bound from the image %.5f px, the circle's %.5f px (R %.1f px)\n", got.rms_px, want.rms_px, R);
  EXPECT_NEAR(got.rms_px / want.rms_px, 1.0, 0.05);
}

// Every scenario of config/scenarios/ (other cameras, grippers, mounts and plates than the paper's):
// the corner evaluation's nominal rows (the scenario's own seed, six frames each) invent nothing and
// keep every reported corner within 0.5 px. On-line frames find >= 95 % of the visible corners (the
// target). A PCC image, with the pose guess that calibrate-hand-eye tries first, gives at least the
// 2 corners it needs, on average (the target, 95 %, is not met on franka_d435.yaml: 20 of 36; without
// a guess, the acquisition that calibrate-hand-eye falls back on finds 10). Plate views find >= 99 %
// of the visible discs (the target), PCC views >= 95 % (target 99 %); the discs' rms is <= 0.05 px
// (the target).
TEST(CornerEvaluation, EveryScenarioFileFindsItsCornersAndDiscs) {
  std::vector<std::filesystem::path> files;
  for (const auto& e : std::filesystem::directory_iterator(std::string(SELFVIEW_SOURCE_DIR) + "/config/scenarios"))
    if (e.path().extension() == ".yaml") files.push_back(e.path());
  std::sort(files.begin(), files.end());
  ASSERT_GE(files.size(), 3u);
  for (const auto& f : files) {
    SCOPED_TRACE(f.filename().string());
    const Scenario s = load_scenario(f.string());
    CornerEvaluationOptions o;
    o.frames = 6;
    o.seed = s.seed;
    o.degradation = false;
    // What is found, not how exactly: the renderer's own lattice (a third of the time of the
    // evaluation's finer one) resolves an edge to a hundredth of a pixel.
    o.supersamples = sim::RenderOptions{}.supersamples;
    const CornerEvaluation ev = evaluate_corners(s, o);
    for (const CornerStats& r : ev.rows) {
      std::printf("%-12s %-28s visible %3d found %3d invented %d rms %.3f px worst %.3f px CRB %.4f px\n",
                  s.name.c_str(), r.label.c_str(), r.truth_visible, r.found, r.invented, r.rms_px, r.worst_px,
                  r.crb_px);
      EXPECT_EQ(r.invented, 0) << r.label;
      EXPECT_LT(r.worst_px, 0.5) << r.label;
      if (r.label.rfind("on-line", 0) == 0) EXPECT_GE(r.found, 0.95 * r.truth_visible) << r.label;
      if (r.label == "PCC, true pose") EXPECT_GE(r.found, 2 * r.frames) << r.label;
    }
    for (const CornerStats& r : ev.disc_rows) {
      std::printf("%-12s %-28s visible %3d found %3d invented %d rms %.4f px CRB %.4f px\n", s.name.c_str(),
                  r.label.c_str(), r.truth_visible, r.found, r.invented, r.rms_px, r.crb_px);
      EXPECT_EQ(r.invented, 0) << r.label;
      const bool pcc = r.label.rfind("PCC", 0) == 0;
      EXPECT_GE(r.found, (pcc ? 0.95 : 0.99) * r.truth_visible) << r.label;
      EXPECT_LT(r.rms_px, 0.05) << r.label;
    }
  }
}
}  // namespace corner_eval

// ---------------------------------------------------------------- the off-line evaluation (few trials, margins)
namespace offline_eval {
using namespace selfview::calib;
TEST(OfflineAccuracy, ShortRunMeetsTheTargetsWithMargin) {
  OfflineEvaluationOptions o;
  o.trials = 30;
  o.seed = 77;
  o.plate_views = 5;
  const OfflineEvaluation ev = evaluate_offline(paper(), o);
  ASSERT_EQ(ev.rows.size(), 4u);
  for (const auto& r : ev.rows) {
    SCOPED_TRACE(r.mode + " " + r.method);
    EXPECT_EQ(r.failures, 0);
    EXPECT_EQ(r.trials, o.trials);
    if (r.mode == "several-views") {
      for (int k = 0; k < 3; ++k) EXPECT_LT(r.tcp_err_rms_mm(k), 0.05);
      EXPECT_LT(r.rot_err_rms_deg, 0.02);
    }
    // Thirty trials: the scatter / predicted ratio is itself uncertain by ~13 %, and one
    // PCC image with a corner far off (the front-end's worst is 0.19 px) weighs on it:
    // with ten trials (seed 77) the single image's sequential rotation came out at 2.1x
    // its prediction.
    for (int k = 0; k < 3; ++k) {
      EXPECT_LT(r.tcp_err_rms_mm(k), 2.0 * r.tcp_pred_std_mm(k)) << "axis " << k;
      EXPECT_GT(r.tcp_err_rms_mm(k), 0.25 * r.tcp_pred_std_mm(k)) << "axis " << k;
    }
    EXPECT_LT(r.rot_err_rms_deg, 2.0 * r.rot_pred_deg);
    EXPECT_GT(r.rot_err_rms_deg, 0.25 * r.rot_pred_deg);
    if (r.mode == "single-image") {
      EXPECT_LT(r.f_err_rms_px, 2.0 * r.f_pred_std_px);
      EXPECT_GT(r.f_err_rms_px, 0.25 * r.f_pred_std_px);
    }
  }
  EXPECT_GT(ev.corner_err_rms_px, 0.0);
  // The corner model's measurement: the extractor's covariance, scaled about
  // each corner's mean, is near kPccCornerCovScale (0.98).
  EXPECT_GT(ev.corner_cov_scale_measured, 0.8);
  EXPECT_LT(ev.corner_cov_scale_measured, 1.6);
  EXPECT_EQ(ev.single_view_focal_trials, o.trials);
  EXPECT_GT(ev.single_view_focal_variance_ratio, 0.0);
}

// The render lattice is an option of every mode that renders: it reaches the renderer (the same
// trial on another lattice gives other numbers) and the JSON; a mode that does not render, or a
// lattice the renderer cannot make, is refused with the option or the value named.
TEST(OfflineAccuracy, TheRenderLatticeIsAnOptionOfTheModesThatRender) {
  OfflineEvaluationOptions o;
  o.trials = 1;
  o.seed = 78;
  o.plate_views = 3;
  OfflineEvaluationOptions coarse = o;
  coarse.supersamples = 34;
  const OfflineEvaluation fine = evaluate_offline(paper(), o), c = evaluate_offline(paper(), coarse);
  ASSERT_EQ(fine.rows.size(), c.rows.size());
  for (size_t i = 0; i < fine.rows.size(); ++i)
    EXPECT_NE(fine.rows[i].tcp_err_rms_mm, c.rows[i].tcp_err_rms_mm) << fine.rows[i].mode << " " << fine.rows[i].method;
  EXPECT_EQ(to_json(fine)["supersamples"], sim::kEvaluationSupersamples);
  EXPECT_EQ(to_json(c)["supersamples"], 34);

  const std::string dir = tmpdir("lattice"), err = dir + "/err.txt";
  const auto refusal = [&](const std::string& args) {
    EXPECT_NE(std::system((std::string(SELFVIEW_CLI) + " evaluate " + kPaper + " " + args + " --quiet > /dev/null 2> " +
                           err).c_str()),
              0)
        << args;
    return test::read_file(err);
  };
  EXPECT_NE(refusal("--mode points --trials 2 --supersamples 34").find("--supersamples"), std::string::npos);
  EXPECT_NE(refusal("--mode offline --trials 1 --pixel-fit-half 4").find("--pixel-fit-half"), std::string::npos);
  const std::string bad = refusal("--mode offline --trials 1 --supersamples 35");
  EXPECT_NE(bad.find("supersamples"), std::string::npos) << bad;
  EXPECT_NE(bad.find("35"), std::string::npos) << bad;
}
}  // namespace offline_eval

// ---------------------------------------------------------------- evaluate --mode images
TEST(EvaluateImages, HasThePointsModeShape) {
  const std::string dir = tmpdir("evaluate");
  const std::string out = dir + "/images.json";
  ASSERT_EQ(run_cli_quietly("evaluate " + kPaper + " --mode images --trials 1 --supersamples 34 --quiet --json " + out),
            0);
  const auto j = read_json(out);
  EXPECT_EQ(j["mode"], "images");
  EXPECT_EQ(j["supersamples"], 34);
  ASSERT_EQ(j["cases"].size(), 2u);
  for (const auto& c : j["cases"]) {
    for (const char* m : {"3P-U", "4P-U", "5P-U", "4P-R", "5P-R", "4P-I", "4P-A", "4P-F"}) {
      ASSERT_TRUE(c["methods"].contains(m)) << m;
      EXPECT_EQ(c["methods"][m]["mean_mm"].size(), 3u);
      EXPECT_TRUE(c["against_paper_reference"].contains(m)) << m;
    }
    EXPECT_TRUE(c["crlb_mm"].contains("4P"));
    EXPECT_GT(c["corner_noise"]["sigma_px"].get<double>(), 0.0);
    EXPECT_TRUE(c.contains("targets"));
    // One trial: still a sub-0.1 mm TCP from rendered images for the 4P update.
    for (int a = 0; a < 3; ++a) EXPECT_LT(c["methods"]["4P-I"]["max_mm"][size_t(a)].get<double>(), 0.1);
  }
}

// The switching point of an update against a recalibration: where the update's error rises past
// sqrt(2) times the recalibration's for good; the first displacement when it is above from the
// start, -1 when it never is, and NaN points are skipped.
TEST(Sweep, CrossoverOfAnUpdateWithTheRecalibration) {
  const std::vector<double> x = {0.0, 1.0, 2.0, 3.0};
  const std::vector<double> b = {1.0, 1.0, 1.0, 1.0};
  const double k = std::sqrt(2.0);
  EXPECT_NEAR(online::crossover(x, {1.0, 1.2, k + 0.2, 3.0}, b), 1.0 + (k - 1.2) / (k + 0.2 - 1.2), 1e-12);
  // Above once and back below does not count: it is the last rise that stays.
  EXPECT_NEAR(online::crossover(x, {1.0, 2.0, 1.0, 2.0 * k}, b), 2.0 + (k - 1.0) / (2.0 * k - 1.0), 1e-12);
  EXPECT_EQ(online::crossover(x, {1.0, 1.1, 1.2, 1.3}, b), -1.0);
  EXPECT_EQ(online::crossover(x, {2.0, 2.0, 2.0, 2.0}, b), 0.0);
  EXPECT_NEAR(online::crossover(x, {1.0, std::nan(""), 1.0, 3.0}, b), 2.0 + (k - 1.0) / 2.0, 1e-12);
  EXPECT_EQ(online::crossover(x, std::vector<double>(4, std::nan("")), b), -1.0);
}

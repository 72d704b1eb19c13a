// The test bench's commands: the evaluations and the sweep (src/eval/). A build
// without the evaluations (SELFVIEW_BUILD_EVALUATIONS off) leaves this file out.
//   selfview evaluate SCENARIO --mode points|corners|offline|images [--json OUT] [--trials N] [--seed S]
//   selfview evaluate SCENARIO --mode corners|offline|images|axxb [--supersamples N]
//   selfview evaluate SCENARIO --mode corners [--pixel-fit-half PX]
//   selfview evaluate SCENARIO --mode axxb [--quick] [--json OUT] [--png OUT] [--trials N] [--seed S]
//   selfview sweep SCENARIO --max-mm 10 --steps 11 --json OUT --png OUT [--config-out FILE] [--supersamples N]
#include <cstdio>
#include <iostream>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "cli_io.h"
#include "commands.h"
#include "selfview/calib/hand_eye.h"
#include "selfview/eval/evaluate_axxb.h"
#include "selfview/eval/evaluate_corners.h"
#include "selfview/eval/evaluate_images.h"
#include "selfview/eval/evaluate_offline.h"
#include "selfview/eval/evaluate_points.h"
#include "selfview/eval/sweep.h"
#include "selfview/io.h"
#include "selfview/online/options_file.h"
#include "selfview/scenario.h"

namespace {

/// The options of `selfview evaluate`.
struct EvaluateArgs {
  std::string scenario, mode = "points", json_out, png_out;
  bool quick = false, quiet = false, per_trial = false;
  std::optional<int> trials, supersamples;
  std::optional<double> pixel_fit_half;
  std::optional<std::uint64_t> seed;
  std::optional<double> sigma, cov_scale, bias_px, focal_excess;
};

void write_report(const EvaluateArgs& a, const nlohmann::json& j, const std::string& table) {
  if (!a.json_out.empty()) selfview::write_file_atomic(a.json_out, j.dump(2) + "\n");
  if (!a.quiet) std::cout << table;
}

/// `--mode points|corners|offline|images`.
void run_evaluate(const EvaluateArgs& a) {
  const selfview::Scenario s = selfview::load_scenario(a.scenario);
  if (a.mode == "offline") {
    selfview::calib::OfflineEvaluationOptions oo;
    const selfview::calib::HandEyeOptions from_scenario = selfview::calib::hand_eye_options(s);
    oo.corner_cov_scale = a.cov_scale.value_or(from_scenario.corner_cov_scale);
    oo.focal_excess_variance = a.focal_excess.value_or(from_scenario.focal_excess_variance);
    if (a.bias_px) oo.corner_bias_px = *a.bias_px;
    if (a.trials) oo.trials = *a.trials;
    oo.seed = a.seed.value_or(s.seed);
    if (a.sigma) oo.corner_sigma_px = *a.sigma;
    oo.per_trial = a.per_trial;
    if (a.supersamples) oo.supersamples = *a.supersamples;
    const auto ev = selfview::calib::evaluate_offline(s, oo);
    write_report(a, selfview::calib::to_json(ev), selfview::calib::format_table(ev));
  } else if (a.mode == "images") {
    selfview::online::ImageEvaluationOptions io;
    io.trials = a.trials;
    io.seed = a.seed;
    if (a.supersamples) io.supersamples = *a.supersamples;
    selfview::online::run_evaluate_images(s, io, a.json_out, a.quiet);
  } else if (a.mode == "corners") {
    selfview::detect::CornerEvaluationOptions co;
    if (a.trials) co.frames = *a.trials;
    co.seed = a.seed.value_or(s.seed);
    if (a.supersamples) co.supersamples = *a.supersamples;
    if (a.pixel_fit_half) co.pixel_fit_half_px = *a.pixel_fit_half;
    const auto ev = selfview::detect::evaluate_corners(s, co);
    write_report(a, selfview::detect::to_json(ev), selfview::detect::format_table(ev));
  } else {
    selfview::EvaluationOptions opt;
    opt.trials = a.trials;
    opt.seed = a.seed;
    opt.corner_sigma_px = a.sigma;
    const selfview::EvaluationReport r = selfview::evaluate_points(s, opt);
    write_report(a, selfview::to_json(r), selfview::format_table(r));
  }
}

/// `--mode axxb`: the AX = XB comparison (eval/evaluate_axxb.h); --quick: the CI size. The plot's
/// caption is the command that made it, without where its JSON went.
void run_evaluate_axxb(const EvaluateArgs& a) {
  const selfview::Scenario s = selfview::load_scenario(a.scenario);
  selfview::calib::AxxbEvaluationOptions o;
  o.seed = a.seed.value_or(s.seed);
  if (a.quick) {
    o.trials = 3;
    o.views = 8;
    o.view_counts = {4, 8};
  }
  if (a.trials) o.trials = *a.trials;
  if (a.supersamples) o.supersamples = *a.supersamples;
  const auto ev = selfview::calib::evaluate_axxb(s, o);
  write_report(a, selfview::calib::to_json(ev), selfview::calib::format_table(ev));
  if (!a.png_out.empty()) {
    std::string command = "scripts/selfview";
    const std::vector<std::string>& args = selfview::cli::command_line();
    for (size_t i = 1; i < args.size(); ++i) {
      if (args[i] == "--json" && i + 1 < args.size()) ++i;
      else if (args[i].rfind("--json=", 0) != 0) command += " " + args[i];
    }
    selfview::write_file_atomic(a.png_out, selfview::cli::png_bytes(selfview::calib::plot_axxb(ev, command)));
  }
}

}  // namespace

SELFVIEW_CLI_COMMAND(evaluate) {
  auto a = std::make_shared<EvaluateArgs>();
  CLI::App* c = app.add_subcommand(
      "evaluate", "Run the on-line methods on a scenario's disturbance cases and report TCP errors");
  c->add_option("scenario", a->scenario, "scenario YAML file")->required()->check(CLI::ExistingFile);
  c->add_option("--mode", a->mode,
                   "points: the on-line methods on simulated corner observations; "
                   "corners: the corner extractor on rendered images (--trials = frames per row); "
                   "offline: camera and PCC hand-eye calibration on rendered images (--sigma-px = the corner noise "
                   "the covariance assumes); "
                   "images: the on-line methods on rendered images (the paper's protocol); "
                   "axxb: PCC from one image against AX = XB hand-eye (OpenCV, ViSP) from many robot poses as the "
                   "arm's kinematic error grows")
      ->check(CLI::IsMember({"points", "corners", "offline", "images", "axxb"}));
  c->add_option("--png", a->png_out, "axxb: write the plot (atomically)");
  c->add_flag("--quick", a->quick, "axxb: the small run CI makes (3 trials, N = 4 and 8)");
  c->add_option("--json", a->json_out, "write the report as JSON to this file (atomically)");
  c->add_option("--trials", a->trials, "trials per case (overrides the file)")->check(CLI::PositiveNumber);
  c->add_option("--seed", a->seed, "random seed (overrides the file)");
  c->add_option("--supersamples", a->supersamples,
                   "corners, offline, images, axxb: the renderer's samples per edge pixel, a Fibonacci number "
                   "(default 233; 34, the node's simulated camera's, renders several times faster and leaves an "
                   "edge's truth about 1/80 px off)")
      ->check(CLI::PositiveNumber);
  c->add_option("--pixel-fit-half", a->pixel_fit_half,
                   "corners: the every-pixel edge fit's band, px either side of the edge at the nominal "
                   "blur, on the PCC rows that run it (default 3.5; at least 1)")
      ->check(CLI::Range(1.0, 1e3));
  c->add_option("--sigma-px", a->sigma, "corner noise in pixels (overrides the file)")
      ->check(CLI::NonNegativeNumber);
  c->add_flag("--quiet", a->quiet, "do not print the table");
  c->add_option("--corner-cov-scale", a->cov_scale,
                   "offline: the corner model's scale of the extractor's covariance (default: the scenario's "
                   "noise.pcc_corner_cov_scale, else kPccCornerCovScale)")
      ->check(CLI::NonNegativeNumber);
  c->add_option("--corner-bias-px", a->bias_px, "offline: the corner model's bias term (default kPccCornerBiasPx)")
      ->check(CLI::NonNegativeNumber);
  c->add_option("--focal-excess", a->focal_excess,
                   "offline: the single-image discs' excess f variance (default: the scenario's "
                   "noise.disc_focal_excess_variance, else kDiscFocalExcessVariance)")
      ->check(CLI::NonNegativeNumber);
  c->add_flag("--per-trial", a->per_trial,
                 "offline: add every trial's errors, covariances and detections against the truth to the JSON");

  c->callback([a] {
    if (a->supersamples && a->mode == "points")
      throw std::invalid_argument("--supersamples is for the modes that render (corners, offline, images, axxb)");
    if (a->pixel_fit_half && a->mode != "corners") throw std::invalid_argument("--pixel-fit-half is for --mode corners");
    if (a->mode == "axxb") return run_evaluate_axxb(*a);
    if (!a->png_out.empty() || a->quick) throw std::invalid_argument("--png and --quick are for --mode axxb");
    run_evaluate(*a);
  });
}

SELFVIEW_CLI_COMMAND(online_sweep) {
  struct Args {
    std::string scenario, json, png, config_out;
    selfview::online::SweepOptions sweep;
  };
  auto a = std::make_shared<Args>();
  CLI::App* c = app.add_subcommand(
      "sweep", "The switching limit found experimentally: each on-line method's error against the drift (rendered images)");
  c->add_option("scenario", a->scenario, "scenario YAML file")->required()->check(CLI::ExistingFile);
  c->add_option("--max-mm", a->sweep.max_mm, "largest TCP displacement (mm)")->check(CLI::PositiveNumber);
  c->add_option("--steps", a->sweep.steps, "displacements from 0 to --max-mm")->check(CLI::Range(2, 100));
  c->add_option("--trials", a->sweep.trials, "trials per case and displacement")->check(CLI::PositiveNumber);
  c->add_option("--frames", a->sweep.frames, "frames for the filtered methods")->check(CLI::PositiveNumber);
  c->add_option("--seed", a->sweep.seed, "random seed (overrides the file)");
  c->add_option("--json", a->json, "write the curves and the derived limits (atomically)");
  c->add_option("--png", a->png, "write the plot (atomically)");
  c->add_option("--config-out", a->config_out, "write the derived on-line options (e.g. config/online.yaml)");
  c->add_option("--supersamples", a->sweep.supersamples,
                "the renderer's samples per edge pixel, as evaluate's (default 233)")
      ->check(CLI::PositiveNumber);
  c->callback([a] {
    const selfview::Scenario s = selfview::load_scenario(a->scenario);
    const auto r = selfview::online::sweep(s, a->sweep, [](const selfview::online::SweepResult& so_far) {
      std::printf("%5.2f mm:", so_far.tcp_displacement_mm.back());
      for (const char* n : {"4P-U", "4P-E", "4P-I", "4P-R"})
        if (so_far.rms_tcp_error_mm.count(n)) std::printf("  %s %.4f", n, so_far.rms_tcp_error_mm.at(n).back());
      std::printf("\n");
      std::fflush(stdout);
    });
    if (!a->json.empty()) selfview::write_file_atomic(a->json, selfview::online::to_json(r).dump(2) + "\n");
    if (!a->png.empty()) {
      const cv::Mat plot = selfview::online::plot_sweep(
          r, {"3P-U", "4P-U", "5P-U", "4P-E", "4P-I", "6P-I", "4P-R", "5P-R", "4P-F", "6P-F"});
      selfview::write_file_atomic(a->png, selfview::cli::png_bytes(plot));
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
                    a->scenario.c_str(), a->sweep.max_mm, a->sweep.steps, a->sweep.trials, r.crossover_u_mm,
                    r.crossover_e_mm, r.crossover_i_mm);
      selfview::write_file_atomic(a->config_out, selfview::online::online_options_yaml(r.derived, note));
    }
    std::printf("crossover 4P-U/4P-R %.2f mm, 4P-E/4P-R %.2f mm, 4P-I/4P-R %.2f mm\n", r.crossover_u_mm,
                r.crossover_e_mm, r.crossover_i_mm);
  });
}

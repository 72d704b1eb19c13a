// selfview: the command-line front end of the core library.
//   selfview evaluate SCENARIO --mode points [--json OUT] [--trials N] [--seed S]
//   selfview render SCENARIO --kind pcc|plate|online --count N --out DIR [--case NAME] [--seed S]
#include <cstdio>
#include <filesystem>
#include <random>
#include <iostream>
#include <optional>
#include <string>

#include <CLI/CLI.hpp>

#include "selfview/evaluate.h"
#include "selfview/io.h"
#include "selfview/scenario.h"
#include "selfview/sim/self_viewing.h"

#include <opencv2/imgcodecs.hpp>

namespace {

int run_evaluate(const std::string& scenario_path, const std::string& mode, const std::string& json_out,
                 std::optional<int> trials, std::optional<std::uint64_t> seed,
                 std::optional<double> sigma, bool quiet) {
  const selfview::Scenario s = selfview::load_scenario(scenario_path);
  selfview::EvaluationOptions opt;
  opt.trials = trials;
  opt.seed = seed;
  opt.corner_sigma_px = sigma;
  if (mode != "points") throw std::invalid_argument("--mode: only 'points' is available");
  const selfview::EvaluationReport r = selfview::evaluate_points(s, opt);
  if (!json_out.empty()) selfview::write_file_atomic(json_out, selfview::to_json(r).dump(2) + "\n");
  if (!quiet) std::cout << selfview::format_table(r);
  return 0;
}

struct RenderArgs {
  std::string scenario, kind = "pcc", out, case_name;
  int count = 1;
  std::optional<std::uint64_t> seed;
  bool sequence = false;
};

int run_render(const RenderArgs& a) {
  namespace fs = std::filesystem;
  using namespace selfview::sim;
  const selfview::Scenario s = selfview::load_scenario(a.scenario);
  std::optional<size_t> case_index;
  if (!a.case_name.empty()) {
    for (size_t i = 0; i < s.cases.size(); ++i)
      if (s.cases[i].name == a.case_name) case_index = i;
    if (!case_index) throw std::invalid_argument("--case: no case '" + a.case_name + "' in " + a.scenario);
    if (a.kind == "plate") throw std::invalid_argument("--case: plate views have no camera disturbance");
  }
  std::error_code ec;
  fs::create_directories(a.out, ec);
  if (ec) throw selfview::FileError(a.out + ": cannot create the output directory: " + ec.message());
  const SelfViewSimulator sim(s);
  std::mt19937_64 rng(a.seed.value_or(s.seed));
  std::mt19937_64 draw_rng;
  for (int i = 0; i < a.count; ++i) {
    std::optional<Disturbance> d;
    if (case_index) {
      // A sequence ramps one drawn disturbance from 0 to its full size.
      if (!a.sequence || i == 0) draw_rng = std::mt19937_64(rng());
      std::mt19937_64 r = draw_rng;
      const double fraction = a.sequence ? (a.count > 1 ? double(i) / (a.count - 1) : 1.0) : 1.0;
      d = sim.draw_disturbance(*case_index, r, fraction);
    }
    Shot shot;
    if (a.kind == "pcc") shot = sim.random_pcc_shot(rng, d);
    else if (a.kind == "plate") shot = sim.random_plate_shot(rng);
    else shot = sim.online_shot(rng(), d);
    const Frame f = sim.render(shot);
    char stem[64];
    std::snprintf(stem, sizeof stem, "%s_%04d", a.kind.c_str(), i);
    std::vector<unsigned char> png;
    if (!cv::imencode(".png", f.image, png)) throw std::runtime_error("PNG encoding failed");
    const fs::path img = fs::path(a.out) / (std::string(stem) + ".png");
    selfview::write_file_atomic(img.string(), std::string(png.begin(), png.end()));
    selfview::write_file_atomic((fs::path(a.out) / (std::string(stem) + ".json")).string(),
                                to_json(f.truth, img.filename().string()).dump(2) + "\n");
    std::cout << img.string() << "\n";
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"selfview: self-viewing eye-on-hand calibration (Meinicke & Zhang)"};
  app.require_subcommand(1);

  std::string scenario, mode = "points", json_out;
  std::optional<int> trials;
  std::optional<std::uint64_t> seed;
  std::optional<double> sigma;
  bool quiet = false;
  CLI::App* eval = app.add_subcommand(
      "evaluate", "Run the on-line methods on a scenario's disturbance cases and report TCP errors");
  eval->add_option("scenario", scenario, "scenario YAML file")->required()->check(CLI::ExistingFile);
  eval->add_option("--mode", mode, "points: simulate corner observations")
      ->check(CLI::IsMember({"points"}));
  eval->add_option("--json", json_out, "write the report as JSON to this file (atomically)");
  eval->add_option("--trials", trials, "trials per case (overrides the file)")->check(CLI::PositiveNumber);
  eval->add_option("--seed", seed, "random seed (overrides the file)");
  eval->add_option("--sigma-px", sigma, "corner noise in pixels (overrides the file)")
      ->check(CLI::NonNegativeNumber);
  eval->add_flag("--quiet", quiet, "do not print the table");

  RenderArgs ra;
  CLI::App* render = app.add_subcommand(
      "render", "Render synthetic self-viewing images with ground-truth JSON beside each");
  render->add_option("scenario", ra.scenario, "scenario YAML file")->required()->check(CLI::ExistingFile);
  render->add_option("--kind", ra.kind, "pcc: fingertips on the plate; plate: calibration views; online: in use")
      ->check(CLI::IsMember({"pcc", "plate", "online"}));
  render->add_option("--count", ra.count, "number of images")->check(CLI::PositiveNumber);
  render->add_option("--out", ra.out, "output directory")->required();
  render->add_option("--case", ra.case_name, "disturb the camera as this scenario case says");
  render->add_option("--seed", ra.seed, "random seed (overrides the file)");
  render->add_flag("--sequence", ra.sequence, "with --case: ramp one disturbance from 0 to full over the images");

  CLI11_PARSE(app, argc, argv);
  try {
    if (eval->parsed()) return run_evaluate(scenario, mode, json_out, trials, seed, sigma, quiet);
    if (render->parsed()) return run_render(ra);
  } catch (const std::exception& e) {
    std::cerr << "selfview: error: " << e.what() << "\n";
    return 2;
  }
  return 0;
}

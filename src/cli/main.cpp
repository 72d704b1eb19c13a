// selfview: the command-line front end of the core library.
//   selfview evaluate SCENARIO --mode points [--json OUT] [--trials N] [--seed S]
#include <cstdio>
#include <iostream>
#include <optional>
#include <string>

#include <CLI/CLI.hpp>

#include "selfview/evaluate.h"
#include "selfview/io.h"
#include "selfview/scenario.h"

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

  CLI11_PARSE(app, argc, argv);
  try {
    if (eval->parsed()) return run_evaluate(scenario, mode, json_out, trials, seed, sigma, quiet);
  } catch (const std::exception& e) {
    std::cerr << "selfview: error: " << e.what() << "\n";
    return 2;
  }
  return 0;
}

// The switching limit found experimentally (`selfview sweep`): each on-line
// method's TCP error on rendered images against the size of the camera
// drift, the crossover of the updates with the recalibration, and the
// update / recalibration limits (OnlineOptions, eq 14) derived from it.
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "selfview/online/calibrator.h"
#include "selfview/scenario.h"
#include "selfview/sim/renderer.h"

namespace selfview::online {

struct SweepOptions {
  double max_mm = 10.0;  ///< largest TCP displacement
  int steps = 11;        ///< displacements from 0 to max_mm
  int trials = 8;        ///< per case and displacement
  int frames = 4;        ///< for the filtered methods
  std::optional<std::uint64_t> seed;  ///< overrides the scenario's
  int supersamples = sim::kEvaluationSupersamples;  ///< ImageEvaluationOptions::supersamples
};

struct SweepResult {
  std::string scenario;
  std::vector<double> tcp_displacement_mm;
  /// Per method: the rms 3D TCP error over cases and trials at each displacement (NaN: no estimate).
  std::map<std::string, std::vector<double>> rms_tcp_error_mm;
  std::map<std::string, std::vector<int>> failures;
  std::vector<std::string> method_order;
  int trials_per_point = 0;
  /// Where 4P-U, 4P-E and 4P-I cross sqrt(2) x 4P-R (crossover()); -1: not within the sweep.
  double crossover_u_mm = -1.0, crossover_e_mm = -1.0, crossover_i_mm = -1.0;
  /// Default options with the limits derived from crossover_u_mm.
  OnlineOptions derived;
};

/// Runs evaluate_images at each displacement (every case's TCP displacement
/// set, spread 0, no paper reference), then derives the limits: update below
/// 0.9x, recalibrate beyond 1.1x the paper's update's crossover (the
/// hysteresis band between), in the eq-14 terms of the case that reaches them
/// first (largest delta and d per mm). A crossover at the first displacement
/// gives limits of 0 (always recalibrate); none within the sweep, limits at
/// its largest displacement. `on_step` (if set) sees the result so
/// far after each displacement.
SweepResult sweep(const Scenario& s, const SweepOptions& options = {},
                  const std::function<void(const SweepResult&)>& on_step = {});

/// The switching point of an update `a` against a recalibration `b`: the
/// displacement from which on a's error stays above sqrt(2) times b's (its
/// own linearisation error then exceeds the measurement noise both share),
/// linearly interpolated; the first displacement if a stays above from the
/// start; -1 if never within the sweep. NaN entries (no estimate) are skipped.
double crossover(const std::vector<double>& x, const std::vector<double>& a, const std::vector<double>& b);

/// {"scenario", "tcp_displacement_mm", "rms_tcp_error_mm", "failures",
/// "trials_per_point", "crossover_mm": {"4P-U", "4P-E", "4P-I"}, "derived": {limits}}.
nlohmann::json to_json(const SweepResult& r);

/// A line plot of the methods in `shown` (those present), log error axis,
/// with the 4P-U crossover marked (BGR, 960 x 600).
cv::Mat plot_sweep(const SweepResult& r, const std::vector<std::string>& shown);

}  // namespace selfview::online

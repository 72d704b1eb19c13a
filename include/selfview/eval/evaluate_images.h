// The paper's protocol (section 5) on rendered images: `selfview evaluate
// SCENARIO --mode images`. Per scenario case and trial:
//   1. off-line: render the PCC image of the undisturbed camera and
//      calibrate (offline.h) -> the reference cam_from_gripper (once);
//   2. disturb the camera as the case says, render the on-line frame(s);
//   3. extract the corners predicted from the reference and run every method
//      through the OnlineCalibrator: the points mode's methods (3P/4P/5P-U:
//      the paper's eq 17 + eq 13, -E exact, -I iterated; evaluate_points.h
//      default_methods), 4P-R / 5P-R (recalibration by ViSP exterior
//      orientation), and 4P-F / 6P-F (iterated and filtered over K frames);
//   4. compare each method's TCP with the ground truth, and with the paper's
//      own reference: the off-line PCC repeated on the disturbed camera.
// The report has the JSON shape of the points mode (evaluate_points.h to_json),
// with the CRLB for the corner noise measured on these frames (rms of the
// extracted corners against the renderer's truth, per image axis).
#pragma once

#include <cstdint>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "selfview/eval/evaluate_points.h"
#include "selfview/scenario.h"
#include "selfview/sim/renderer.h"

namespace selfview::online {

struct ImageEvaluationOptions {
  std::optional<int> trials;          ///< overrides every case's trial count
  std::optional<std::uint64_t> seed;  ///< overrides the scenario's seed
  int filter_frames = 8;              ///< K: frames of the static drift the filtered methods see
  double frame_interval_s = 0.04;     ///< between those frames (25 Hz)
  /// Scales every case's disturbance (the sweep); 1 = as the file says.
  double disturbance_scale = 1.0;
  /// Overrides every case's TCP displacement (metres; the sweep), spread 0.
  std::optional<double> tcp_displacement_m;
  bool paper_reference = true;        ///< also render and calibrate the disturbed PCC image
  /// The renderer's samples per edge pixel (sim::RenderOptions::supersamples, a Fibonacci
  /// number): the truth is as exact as the lattice (CornerEvaluationOptions::supersamples).
  int supersamples = sim::kEvaluationSupersamples;
};

struct CaseTargets {
  /// Per method in the paper's table: per cell (mean/max x 3 axes) whether
  /// ours meets the paper's figure at its two decimals, or (where the
  /// paper's cell is below what the CRLB allows) 1.3x the bound.
  nlohmann::json cells = nlohmann::json::object();
  bool all_met = true;
  bool iterated_4p_within_crlb = true;  ///< 4P-I rms <= 1.3 x CRLB on every axis
};

struct ImageEvaluation {
  EvaluationReport truth;            ///< errors against the ground truth (mode "images")
  EvaluationReport paper_reference;  ///< errors against the PCC repeated on the disturbed camera
  /// Off-line calibration's TCP error against the truth (metres, camera axes).
  Eigen::Vector3d offline_tcp_error_m = Eigen::Vector3d::Zero();
  /// Measured corner noise per case (rms per image axis over found corners), px.
  std::vector<double> corner_sigma_px;
  /// The same per image axis (u, v); the CRLB uses these.
  std::vector<Eigen::Vector2d> corner_sigma_uv_px;
  std::vector<int> corners_found, corners_visible;
  std::vector<CaseTargets> targets;
  int filter_frames = 0;
  int supersamples = 0;  ///< ImageEvaluationOptions::supersamples of the run
};

ImageEvaluation evaluate_images(const Scenario& s, const ImageEvaluationOptions& options = {});

/// to_json(truth) of evaluate_points.h, plus "against_paper_reference" (the same
/// per-case method statistics), "offline", "corner_noise" and "targets".
nlohmann::json to_json(const ImageEvaluation& e);
std::string format_table(const ImageEvaluation& e);

/// E[max of n |N(0,1)|] (the expected largest absolute error of n trials).
double expected_max_abs_normal(int n);

/// `selfview evaluate SCENARIO --mode images`: runs, writes the JSON (if
/// json_out is not empty, atomically), prints the table unless quiet.
int run_evaluate_images(const Scenario& s, const ImageEvaluationOptions& options, const std::string& json_out,
                        bool quiet);

}  // namespace selfview::online

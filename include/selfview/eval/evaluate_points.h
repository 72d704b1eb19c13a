// Points-level evaluation of the on-line methods (paper section 5): each
// trial disturbs the camera as a scenario case says, projects the gripper
// points with Gaussian pixel noise, runs every method and compares the TCP
// (gripper origin) in the disturbed camera frame with the truth, as the
// paper's Tables 1 and 2 do. The Cramer-Rao bound of each point set is
// reported beside, so every method is seen against the physical limit.
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "selfview/scenario.h"

namespace selfview {

/// Per-axis statistics of a TCP error in camera coordinates, metres.
struct AxisStats {
  Eigen::Vector3d mean_abs = Eigen::Vector3d::Zero();
  Eigen::Vector3d max_abs = Eigen::Vector3d::Zero();
  Eigen::Vector3d rms = Eigen::Vector3d::Zero();
  int count = 0;     ///< trials that produced an estimate
  int failures = 0;  ///< trials where the method returned a status instead
};

/// Accumulates signed per-axis errors into AxisStats.
class AxisAccumulator {
 public:
  void add(const Eigen::Vector3d& e) {
    sum_abs_ += e.cwiseAbs();
    sum_sq_ += e.cwiseAbs2();
    max_abs_ = max_abs_.cwiseMax(e.cwiseAbs());
    ++count_;
  }
  void add_failure() { ++failures_; }
  AxisStats stats() const {
    AxisStats s;
    s.count = count_;
    s.failures = failures_;
    if (count_ > 0) {
      s.mean_abs = sum_abs_ / count_;
      s.max_abs = max_abs_;
      s.rms = (sum_sq_ / count_).cwiseSqrt();
    }
    return s;
  }

 private:
  Eigen::Vector3d sum_abs_ = Eigen::Vector3d::Zero(), sum_sq_ = Eigen::Vector3d::Zero(),
                  max_abs_ = Eigen::Vector3d::Zero();
  int count_ = 0, failures_ = 0;
};

/// One on-line method: a point set and an update rule.
struct MethodSpec {
  enum class Rule {
    kPaper,     ///< eq 17 least squares, eq 13 first-order update ("XP-U")
    kExact,     ///< eq 17 least squares, exact SE(3) update ("XP-E")
    kIterated,  ///< Gauss-Newton on SE(3) from the eq-17 start ("XP-I")
  };
  std::string name;
  std::string point_set;  ///< e.g. "4P"
  std::vector<int> points;
  Rule rule = Rule::kPaper;
};

/// The methods the points mode runs for a scenario: 3P/4P/5P with the
/// paper's and the exact update, and the iterated update on 4P, 5P and all
/// points. Point sets: 3P = three inner corners, 4P = the rectangle,
/// 5P = rectangle + the first outer corner, NP = every point.
std::vector<MethodSpec> default_methods(const Scenario& s);

struct CaseReport {
  std::string name;
  std::string description;
  int trials = 0;
  Eigen::Vector3d mean_tcp_displacement_m = Eigen::Vector3d::Zero();  ///< signed, camera axes
  double mean_angle_rad = 0.0;
  std::map<std::string, AxisStats> methods;
  /// sqrt of the trial-averaged CRLB variance of the TCP per camera axis, metres.
  std::map<std::string, Eigen::Vector3d> crlb_m;
  std::map<std::string, PaperFigures> paper;
};

struct EvaluationReport {
  std::string scenario;
  std::string mode = "points";
  double corner_sigma_px = 0.0;
  std::uint64_t seed = 0;
  std::vector<std::string> method_order;
  std::vector<std::string> point_set_order;
  std::vector<CaseReport> cases;
};

struct EvaluationOptions {
  std::optional<int> trials;            ///< overrides every case's trial count
  std::optional<std::uint64_t> seed;    ///< overrides the scenario's seed
  std::optional<double> corner_sigma_px;
};

EvaluationReport evaluate_points(const Scenario& s, const EvaluationOptions& options = {});

/// The JSON of `selfview evaluate`: {"scenario", "cases": [{"name",
/// "tcp_displacement_mm", "methods": {name: {"mean_mm", "max_mm", "rms_mm"}},
/// "crlb_mm": {set: [x,y,z]}}]} plus informative extras.
nlohmann::json to_json(const EvaluationReport& r);

/// A table like the paper's (millimetres), with its figures beside where known.
std::string format_table(const EvaluationReport& r);

}  // namespace selfview

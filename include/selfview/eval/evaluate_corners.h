// Accuracy of the fingertip corner extractor on rendered images against the
// renderer's ground truth, and how it degrades with blur, noise and
// occlusion. `selfview evaluate SCENARIO --mode corners`.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "selfview/detect/corners.h"
#include "selfview/eval/crb.h"
#include "selfview/scenario.h"
#include "selfview/sim/renderer.h"

namespace selfview::detect {

struct CornerStats {
  std::string label;
  int frames = 0;
  int truth_visible = 0;  ///< corners the truth says are visible
  int found = 0;          ///< reported visible and visible in truth
  int invented = 0;       ///< reported visible where the truth says hidden
  /// Discs: detections of discs that are visible but not whole
  /// (sim::DiscTruth::whole: the rim's blur is cut by the border or a
  /// finger). Neither found nor invented; their errors are in rms and worst.
  int marginal = 0;
  double rms_px = 0.0, worst_px = 0.0;
  /// The Cramér-Rao bound (eval/crb.h) for the found points: the root mean
  /// square over them of each one's bound, from its frame's expected image
  /// (contrast and noise at its edges or rim, the blur, the edges' lengths).
  /// +inf when one of them has no finite bound.
  double crb_px = 0.0;
  /// Fingertip corners: the same bound with each edge's evidence limited to
  /// the stretch the extractor scans (CornerQuality::span_px) instead of the
  /// whole edge in view. rms_px / span_crb_px is how far the extractor is from
  /// the bound of its own pixels; crb_px / span_crb_px what the pixels it
  /// leaves out (next to the corner, beyond far_px) cost. 0 for the discs.
  double span_crb_px = 0.0;
  /// Fingertip corners: the part of the rms that is systematic, the root mean
  /// square over the found corners of their own corner's mean error over the
  /// row's frames (rms^2 = bias^2 + scatter^2). 0 for the discs (a disc is a
  /// different one in every view).
  double bias_px = 0.0;
  /// Fingertip corners with rounded edges (Fingers::edge_radius_m): the root
  /// mean square over the found corners of the offset between where the two
  /// rounded edges' lines meet in the image (edge_line_corner_px) and the
  /// sharp corner's projection (the gripper point, what rms_px, worst_px and
  /// bias_px are measured against). The bias the rounding gives a corner
  /// found by intersecting edges, which the extractor corrects when it is
  /// told the radius; 0 for sharp fingers.
  double rounding_px = 0.0;
};

struct CornerEvaluation {
  std::vector<CornerStats> rows;
  /// The plate's disc centres in the same terms: `truth_visible` discs whose
  /// whole rim is seen, `found` detections of those, `invented` detections
  /// of a disc the truth calls hidden (rim occluded or cut by the border).
  std::vector<CornerStats> disc_rows;
  /// The run's CornerEvaluationOptions::supersamples and pixel_fit_half_px.
  int supersamples = 0;
  double pixel_fit_half_px = 0.0;
};

struct CornerEvaluationOptions {
  int frames = 20;       ///< per row
  std::uint64_t seed = 1;
  bool degradation = true;  ///< also the blur / noise / occlusion rows
  /// The renderer's samples per edge pixel (sim::RenderOptions::supersamples,
  /// a Fibonacci number). The truth the extractor is measured against is only
  /// as exact as the render: its lattice resolves an edge to about 1/N px,
  /// and along an edge aligned with the pixel grid (a fingertip's front edge)
  /// that error is the same in every row, so a line fit keeps it. At the
  /// renderer's default (34) it is about 1/80 px rms, near an edge's own
  /// bound (0.008-0.01 px); at 233 it is well below it (test_render).
  int supersamples = sim::kEvaluationSupersamples;
  /// The every-pixel fit's band (CornerOptions::pixel_fit_half_px) where the
  /// extractor runs that fit: the PCC rows, as the off-line calibration does.
  double pixel_fit_half_px = CornerOptions{}.pixel_fit_half_px;
};

/// Rows: on-line and PCC frames (both disturbance cases alternating) with
/// the true pose and with the stale undisturbed mount as prediction, and
/// acquisition; then on-line frames under more blur, more noise, each harsh
/// effect of a camera (uneven light, a soft shadow, gamma and auto-exposure,
/// JPEG, defocus, motion blur), fingers with rounded edges (0.2, 0.5 mm:
/// the extractor told the radius, with the offset it corrects as
/// rounding_px), a specular highlight and
/// fingers of the background's albedo, PCC frames with those fingers, and an
/// object that hides a corner. Disc rows: plate-only views, under more blur
/// and noise and under each harsh effect of real prints and cameras (uneven
/// light, a soft shadow, printed marks, a bent sheet, ink bleed, gamma and
/// auto-exposure, JPEG, defocus, motion blur), and PCC views (the fingers
/// hide some discs and touch others).
CornerEvaluation evaluate_corners(const Scenario& s, const CornerEvaluationOptions& options = {});

/// The evidence (eval/crb.h) of a fingertip corner's two edges, read from a
/// frame's expected linear image (the `expected_grey` of sim::expose) as the
/// corner rows' bound reads it: each edge as `cam_from_gripper` images it,
/// from the corner to the edge's end or the image border, with the mean
/// information of its step at five points along it. nullopt when an edge
/// shows no step there.
std::optional<std::array<eval::EdgeEvidence, 2>>
corner_edge_evidence(const Scenario& s, const cv::Mat& expected_grey, const CornerModel& m,
                     const Eigen::Isometry3d& cam_from_gripper);

/// The Cramér-Rao bound (eval/crb.h) on the image centre of disc (col, row)
/// of `plate` (a scene's planes[0]), read from an expected linear image (the
/// `expected_grey` of sim::expose) under the scenario's blur and noise: what
/// the disc rows' `crb_px` is made of.
eval::PointBound disc_centre_bound_in_image(const Scenario& s, const cv::Mat& expected_grey, const sim::Plane& plate,
                                            int col, int row);

nlohmann::json to_json(const CornerEvaluation& e);
std::string format_table(const CornerEvaluation& e);

}  // namespace selfview::detect

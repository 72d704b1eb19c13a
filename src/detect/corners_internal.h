// Private header of the fingertip corner extractor (corners.h), shared by its
// stages, one file each:
//   corners_scan.cpp     scan lines across an edge, gradient peaks (the coarse pass)
//   corners_edge.cpp     edge location by a blurred-step fit to the raw pixels (the fine pass)
//   corners_line.cpp     the straight edge among the peaks (RANSAC) and the robust line fit
//   corners.cpp          one corner: two edges, their intersection, its covariance and gates;
//                        the corner models; extract_corners
//   corners_side.cpp     the side line of a found corner
//   corners_acquire.cpp  acquisition without a prediction
#pragma once

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "selfview/camera.h"
#include "selfview/detect/corners.h"

namespace selfview::detect::corner_detail {

/// Bilinear grey value, or nullopt outside the image.
inline std::optional<float> sample(const cv::Mat& img, double u, double v) {
  if (!(u >= 0.0 && v >= 0.0 && u <= img.cols - 1.001 && v <= img.rows - 1.001)) return std::nullopt;
  const int x = int(u), y = int(v);
  const float a = float(u - x), b = float(v - y);
  const std::uint8_t* r0 = img.ptr<std::uint8_t>(y) + x;
  const std::uint8_t* r1 = img.ptr<std::uint8_t>(y + 1) + x;
  return (1 - b) * ((1 - a) * r0[0] + a * r0[1]) + b * ((1 - a) * r1[0] + a * r1[1]);
}

/// The same for a point known to be inside.
inline float sample_inside(const cv::Mat& img, double u, double v) {
  const int x = int(u), y = int(v);
  const float a = float(u - x), b = float(v - y);
  const std::uint8_t* r0 = img.ptr<std::uint8_t>(y) + x;
  const std::uint8_t* r1 = r0 + img.step[0];
  return (1 - b) * ((1 - a) * r0[0] + a * r0[1]) + b * ((1 - a) * r1[0] + a * r1[1]);
}

/// Undistorted pixel coordinates (straight lines stay straight) and back.
inline Eigen::Vector2d to_ideal(const CameraModel& cam, const Eigen::Vector2d& px) {
  const Eigen::Vector2d xu = undistort_normalised(cam.kdu, pixel_to_normalised(cam, px));
  return {cam.cx + cam.fx * xu.x(), cam.cy + cam.fy * xu.y()};
}
inline std::optional<Eigen::Vector2d> from_ideal(const CameraModel& cam, const Eigen::Vector2d& q) {
  const auto xd = distort_normalised(cam.kdu, {(q.x() - cam.cx) / cam.fx, (q.y() - cam.cy) / cam.fy});
  if (!xd) return std::nullopt;
  return normalised_to_pixel(cam, *xd);
}

struct EdgePoint {
  double s;            // distance from the corner along the edge (px)
  Eigen::Vector2d q;   // ideal (undistorted) pixel coordinates
  double gradient;
  double sigma = 0.0;  // standard deviation of its offset across the edge, from its step fit (px); 0: unknown
};

struct Line {
  Eigen::Vector2d point, dir;  // ideal pixel coordinates, unit direction
  double residual = 0.0;
  int inliers = 0;
  double nearest_s = 0.0;      // the inlier nearest the corner
  double gradient = 0.0;
  double spread2 = 0.0;        // sum of the inliers' squared positions along the line, about `point`
  double point_sigma = 0.0;    // root mean square of the inliers' EdgePoint::sigma (0: unknown)
};

/// The robust line fit's inlier band: residuals within max(kMinInlierPx,
/// kInlierMads x 1.4826 x the median residual).
constexpr double kMinInlierPx = 0.10, kInlierMads = 2.5;
constexpr double kPointSigmaDof = 8.0;

/// A candidate edge point on one scan line.
struct Peak {
  int line;
  EdgePoint p;
  double t;  // offset across the edge on its scan line (px)
  double width = 0.0;  // standard deviation of the gradient profile about the peak (px)
};

// The flanks of an edge profile, checked for a clean step: from
// max(kFlankInnerPx, kFlankWidths x the edge's blur width) for kFlankSpanPx.
constexpr double kFlankInnerPx = 2.5, kFlankSpanPx = 1.0, kFlankWidths = 2.5;
constexpr double kCentroidHalfPx = 2.5;  // the gradient centroid's half-window
/// A scan line's step fit spans the blurred step and its flat shoulders, this far either side of the edge
/// at the nominal blur (blur_scale times it for a blurrier edge).
constexpr double kStepFitHalfPx = 3.5;
// Gradient maxima on one scan line are one step's when the gradient between them stays above this
// fraction of the lower: two steps 3 widths (standard deviations of their blur) apart dip to 0.64.
constexpr double kSamePeakValley = 0.7;
// The coarse pass finds the edge's line near the corner; the fine pass then
// follows that line to the far end.
constexpr double kCoarseSpanPx = 90.0;

/// Where the scan lines go: every `step` near both ends of [near, far] and
/// `middle` times sparser in between. A line fit's offset at the corner (an
/// end) is best determined by points at both ends; the middle mostly shows
/// that the edge is unbroken.
struct ScanPattern {
  double near, far, step, middle = 1.0;
  double next(double s) const {
    const double zone = kEndZone * (far - near);
    return s + (s < near + zone || s >= far - zone ? step : middle * step);
  }
  static constexpr double kEndZone = 0.3;
};

/// How far across the edge a scan line looks at distance s along it: [*lo, *hi] (px).
using ScanWindow = std::function<void(double s, double* lo, double* hi)>;

// --- scan (corners_scan.cpp) -------------------------------------------------
/// Candidate edge points on scan lines across an edge leaving `centre` in
/// direction d (image): on each line, every local maximum of the gradient
/// magnitude above min_gradient within [lo(s), hi(s)] of the line's offset
/// (pixels across the edge, positive along n = perp(d)), each located by the
/// centroid of the gradient magnitude about it. `line` tags each point with
/// its scan line. `kStep` is the sampling step along the scan line (px).
std::vector<Peak> scan_edge(const cv::Mat& img, const CameraModel& cam, const Eigen::Vector2d& centre,
                            const Eigen::Vector2d& d, const ScanPattern& pattern, const CornerOptions& o,
                            double kStep, const ScanWindow& window, int* scanned,
                            double flank_inner = kFlankInnerPx);
/// The strongest peak of each scan line (peaks ordered by scan line).
std::vector<EdgePoint> strongest_per_line(const std::vector<Peak>& peaks);
/// Where the flanks of a clean step begin: beyond the blur, scaled with the
/// edge's typical profile width over the coarse peaks (a blurrier camera, a
/// wider clean zone), at least kFlankInnerPx.
double clean_flank_inner(const std::vector<Peak>& coarse);
/// The median of the peaks' profile widths (0 for none).
double median_width(const std::vector<Peak>& peaks);

// --- edge location (corners_edge.cpp) ----------------------------------------
/// The fine pass along an edge leaving `centre` in direction d (distorted
/// px, unit): like scan_edge, but each scan line is the raw pixel column
/// (an edge within 45 deg of the rows) or row nearest the scan position, so
/// that no interpolation mixes pixels, and each edge crossing is located by
/// fit_step. Window and flank limits are offsets across the edge (t along
/// n = perp(d)), converted to the run. A pixel run met twice is used once.
std::vector<Peak> scan_runs(const cv::Mat& img, const CameraModel& cam, const Eigen::Vector2d& centre,
                            const Eigen::Vector2d& d, const ScanPattern& pattern, const CornerOptions& o,
                            const ScanWindow& window, int* scanned, double flank_inner, double blur_scale = 1.0);
/// An edge's blur, for its fine pass: where the flanks of a clean step begin (clean_flank_inner of the
/// coarse peaks, or kFlankWidths x the blur where that is wider), and how many times the nominal
/// blur's scan distances it needs (1 up to a blur of kFlankInnerPx / kFlankWidths px). The blur is the
/// lower quartile of the widths of step fits (fit_step's w) over the raw pixel runs of the first
/// kBlurProbeLines coarse scan lines, each fitted over +-8 px: the coarse peaks' centroid width, read
/// within +-kCentroidHalfPx, saturates near 1.1 px however blurred the edge is, so a defocused
/// camera's flanks would be judged dirty and its corners lost.
struct EdgeBlur {
  double flank_inner = kFlankInnerPx;
  double blur_scale = 1.0;
};
EdgeBlur edge_blur(const cv::Mat& img, const CameraModel& cam, const Eigen::Vector2d& centre,
                   const Eigen::Vector2d& d, const ScanPattern& coarse_pattern, const CornerOptions& o,
                   const ScanWindow& window, const std::vector<Peak>& coarse);
constexpr int kBlurProbeLines = 8;
/// The probe runs only where the coarse peaks' median centroid width reaches this. Measured on
/// rendered edges (the renderer's PSF and pixel box, PSF sigma -> centroid width / probe fit width):
/// 0.7 -> 1.00 / 0.71, 1.0 -> 1.15 / 0.98, 1.5 -> 1.26 / 1.47 px; so below it the blur is under
/// about 1 px, where blur_scale is 1 anyway, and the tracking pass pays nothing for the probe.
constexpr double kBlurProbeCentroidWidthPx = 1.10;

/// Where an edge's pixels are, for fit_edge_pixels: the raw pixel runs (columns for an edge within
/// 45 deg of the rows, else rows) that cross the edge between `near` and `far` along it from `centre`
/// (distorted px, direction d), each taken within `half` px of the line across it. A run is used only
/// within `reach` px (along the edge) of a scan line whose edge point the line fit kept (`support`,
/// ascending), and only whole: not when one of its pixels is closer than `clear` px to a ray from
/// `centre` along one of `avoid` (the corner's other edges).
struct EdgeBand {
  Eigen::Vector2d centre, d;
  double near = 0.0, far = 0.0, half = 3.5, clear = kFlankInnerPx;
  std::vector<Eigen::Vector2d> avoid;
  std::vector<double> support;
  double reach = 2.0;
};
/// An edge's line from all the pixels of its band (fit_edge_pixels).
struct EdgeFit {
  Eigen::Vector2d point, dir;  // ideal px; point: the used pixels' centroid along the line; dir along d
};
/// The maximum-likelihood line of a straight blurred step, as docs/crb.md's bound assumes it is found.
/// Each band pixel's grey is A_k + H_k Phi(z / w0), z its signed distance from the line (ideal px):
/// the line's offset and angle are shared along the edge, each run's level A_k and step H_k are its
/// own (so shading along the edge, a disc beside it, or a step of the other polarity, a dark disc
/// against the finger, do not move it). The blur width w0 is the edge's, from its scan lines' step
/// fits: a symmetric step's location does not move with a width that is somewhat off. Gauss-Newton
/// from `start`, the (A_k, H_k) solved at every step (variable projection); the runs whose residual
/// at the start is over six times the median run's (a disc rim or a mark in the band) are left out
/// after the first step. Where gamma is not 1 the pixels are first mapped back to linear light (as
/// the step fit does). nullopt with fewer than 6 runs, or if the fit leaves the start line by 1 px
/// or does not converge.
std::optional<EdgeFit> fit_edge_pixels(const cv::Mat& img, const CameraModel& cam, const Line& start,
                                       const EdgeBand& band, double w0, double gamma);

// --- line fit (corners_line.cpp) ---------------------------------------------
/// Variance of a fitted line's offset (along its normal) at `q`, from the
/// inliers' scatter: sigma^2 (1/N + s^2 / sum s_i^2), with s along the line
/// from the inliers' centroid and sigma^2 the residual variance (N - 2 dof),
/// pooled with the inliers' own point_sigma^2 as kPointSigmaDof more degrees
/// of freedom (a point sigma is known no better than the residual of an
/// edge of min_edge_points inliers).
double offset_variance(const Line& l, const Eigen::Vector2d& q);
/// Total least squares line through points, with two passes of robust
/// (median-based) outlier rejection, from a least-median-of-squares start
/// (robust_start) or from all points. nullopt with fewer than min_points inliers.
std::optional<Line> fit_line(const std::vector<EdgePoint>& pts, int min_points, bool robust_start = true);
/// The straight edge among the peaks: RANSAC over pairs of peaks on
/// different scan lines, hypotheses within max_turn of the predicted
/// direction, at most one inlier per scan line; then the peak nearest the
/// best line on each scan line, for the least-squares fit.
std::vector<EdgePoint> straight_edge(const std::vector<Peak>& peaks, const Eigen::Vector2d& predicted_dir,
                                     double tolerance_px, double max_turn_rad);

// --- corner and gates (corners.cpp) ------------------------------------------
struct Attempt {
  bool ok = false;
  std::string reason;
  Eigen::Vector2d px = Eigen::Vector2d::Zero();
  CornerQuality q;
};
/// One extraction of a corner near `centre` with predicted image edge
/// directions `dir` (unit, pixels) and lengths `len_px`.
Attempt attempt(const cv::Mat& img, const CameraModel& cam, const Eigen::Vector2d& centre,
                const Eigen::Vector2d dir[2], const double len_px[2], const std::optional<Eigen::Vector2d>& side,
                double radius, const CornerOptions& o, const ContactPlate* plate = nullptr);
/// Whether every point of the stretch [s0, s1] (px) of the edge from `centre` along `d` (distorted
/// pixels) lies within margin_px of a disc of the plate (by its back-projection onto the plate).
bool over_plate_discs(const CameraModel& cam, const ContactPlate& plate, const Eigen::Vector2d& centre,
                      const Eigen::Vector2d& d, double s0, double s1, double margin_px);
/// Whether, along that stretch, the image off_px either side of `line` (ideal pixels) is darker
/// than the middle of the step the line shows over its 10 px beyond its nearest inlier (median over
/// the stretch): a dark finger over a dark disc, not an occluder's brighter shade.
bool dark_on_both_sides(const cv::Mat& img, const CameraModel& cam, const Line& line, const Eigen::Vector2d& centre,
                        const Eigen::Vector2d& d, double s0, double s1, double off_px);
/// Throws std::invalid_argument unless an 8-bit grey image and a positive, finite gamma.
void check_inputs(const cv::Mat& gray, const CornerOptions& o);
/// Predicted image corner `c` (where the edges' lines meet: edge_line_corner_px, off the sharp
/// corner's projection by `rounding` for rounded fingers, else at it), directions and lengths of a
/// model's edges.
bool predict(const CameraModel& cam, const CornerModel& m, const Eigen::Isometry3d& T, Eigen::Vector2d* c,
             Eigen::Vector2d* rounding, Eigen::Vector2d dir[2], double len_px[2],
             std::optional<Eigen::Vector2d>* side, double* side_len_px = nullptr);

// --- side lines (corners_side.cpp) -------------------------------------------
/// The side edge of a found corner (distorted pixel `corner`), predicted to
/// leave it in image direction `side_dir` (distorted px, unit) for
/// `len_px`: scanned from where the two contact-plane edges `edge_dir` are
/// out of reach of the scan window and its flanks, up to side_far_px or the
/// edge's end; coarse pass about the predicted line over its first
/// kCoarseSpanPx, RANSAC, then a fine pass to the end within +-1.5 px of the
/// first line, and a robust line fit in ideal pixels.
/// Reported visible only with enough inliers, straight, unbroken, reaching
/// back towards the corner and in the predicted direction.
SideLine measure_side(const cv::Mat& img, const CameraModel& cam, const Eigen::Vector2d& corner,
                      const Eigen::Vector2d& side_dir, double len_px, const Eigen::Vector2d edge_dir[2],
                      double start_px, const CornerOptions& o);

}  // namespace selfview::detect::corner_detail

// The side line of a found corner: the box edge that leaves the contact
// plane, measured as a line (corners_internal.h).
#include "corners_internal.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace selfview::detect::corner_detail {

SideLine measure_side(const cv::Mat& img, const CameraModel& cam, const Eigen::Vector2d& corner,
                      const Eigen::Vector2d& side_dir, double len_px, const Eigen::Vector2d edge_dir[2],
                      double start_px, const CornerOptions& o) {
  SideLine out;
  const Eigen::Vector2d d = side_dir, n(-d.y(), d.x());
  const double half = o.side_half_px;
  // Clear of both contact-plane edges: at distance s along the side edge an
  // edge at angle a to it is s sin(a) away (when it leaves on the same side
  // of the corner), which must exceed the window and its flanks.
  double near = std::max({o.near_px, 4.0, start_px});
  for (int k = 0; k < 2; ++k) {
    const double c = std::clamp(edge_dir[k].dot(d), -1.0, 1.0);
    if (c <= 0.0 || c > 0.999) continue;  // (the side edge itself: a corner's own vertical edge)  // leaves backwards: out of the scan lines for s > half
    const double sn = std::sqrt(1.0 - c * c);
    near = std::max(near, (half + kFlankInnerPx + kFlankSpanPx + kCentroidHalfPx) / std::max(sn, 0.05));
  }
  const double far = std::min(o.side_far_px, len_px - 5.0);
  if (!(far - near >= 10.0 * o.side_step_px)) {
    out.reason = "side edge: too short in the image";
    return out;
  }
  auto wide = [&](double, double* lo, double* hi) {
    *lo = -half;
    *hi = half;
  };
  int scanned = 0;
  // The coarse pass finds the line over the stretch next to the corner (kCoarseSpanPx, as for a
  // corner's edges); the fine pass follows it to the far end (the edge must reach the corner anyway).
  const std::vector<Peak> coarse = scan_edge(
      img, cam, corner, d, ScanPattern{near, std::min(far, near + kCoarseSpanPx), 2.0 * o.side_step_px}, o, 1.0,
      wide, &scanned);
  std::vector<EdgePoint> pts = straight_edge(coarse, d, 0.6, 10.0 * M_PI / 180.0);
  const double flank_inner = clean_flank_inner(coarse);
  const auto first = fit_line(pts, 2, false);
  if (!first) {
    out.reason = "side edge: not found";
    return out;
  }
  {
    // Offset across the edge of the first line at the scan line's base point
    // (its ideal image; ideal and distorted offsets differ by < 2% here).
    const Eigen::Vector2d nn(-first->dir.y(), first->dir.x());
    const double sgn = nn.dot(n) >= 0 ? 1.0 : -1.0, cosn = std::max(0.2, std::abs(nn.dot(n)));
    auto narrow = [&](double s, double* lo, double* hi) {
      const double off = sgn * nn.dot(first->point - to_ideal(cam, corner + s * d)) / cosn;
      *lo = std::max(-half, off - 1.5);
      *hi = std::min(half, off + 1.5);
    };
    scanned = 0;
    const ScanPattern fine{near, far, o.side_step_px};
    const std::vector<Peak> close = o.step_fit
                                        ? scan_runs(img, cam, corner, d, fine, o, narrow, &scanned, flank_inner)
                                        : scan_edge(img, cam, corner, d, fine, o, 0.5, narrow, &scanned, flank_inner);
    pts = strongest_per_line(close);
  }
  out.scanned = scanned;
  int in_image = 0;
  for (double s = near; s <= far; s += o.side_step_px) {
    const Eigen::Vector2d b = corner + s * d;
    in_image += cam.in_image(b + (half + 3.0) * n) && cam.in_image(b - (half + 3.0) * n);
  }
  const auto line = fit_line(pts, o.side_min_points);
  if (!line) {
    out.reason = "side edge: too few edge points";
    return out;
  }
  out.inliers = line->inliers;
  out.residual_px = line->residual;
  if (line->residual > o.side_max_residual_px) {
    out.reason = "side edge: not straight (residual " + std::to_string(line->residual) + " px)";
    return out;
  }
  if (line->inliers < o.side_min_coverage * in_image) {
    out.reason = "side edge: broken (" + std::to_string(line->inliers) + " of " + std::to_string(in_image) +
                 " scan lines)";
    return out;
  }
  if (line->nearest_s > near + o.support_px) {
    out.reason = "side edge: does not reach the corner";
    return out;
  }
  if (std::abs(line->dir.dot(d)) < std::cos(o.max_turn_deg * M_PI / 180.0)) {
    out.reason = "side edge: not in the predicted direction";
    return out;
  }
  out.point = line->point;
  out.dir = line->dir.dot(d) >= 0.0 ? line->dir : Eigen::Vector2d(-line->dir);
  const double nl = line->inliers;
  const double sigma2 = line->residual * line->residual * nl / std::max(1.0, nl - 2.0);
  out.offset_var_px2 = sigma2 / nl;
  out.slope_var = sigma2 / std::max(line->spread2, 1e-9);
  out.s_min_px = std::numeric_limits<double>::infinity();
  out.s_max_px = -std::numeric_limits<double>::infinity();
  const Eigen::Vector2d nrm(-out.dir.y(), out.dir.x());
  for (const EdgePoint& p : pts) {
    if (std::abs(nrm.dot(p.q - out.point)) > std::max(kMinInlierPx, 3.0 * line->residual)) continue;
    const double s = out.dir.dot(p.q - out.point);
    out.s_min_px = std::min(out.s_min_px, s);
    out.s_max_px = std::max(out.s_max_px, s);
  }
  out.visible = out.s_max_px > out.s_min_px;
  if (!out.visible) out.reason = "side edge: no extent";
  return out;
}

}  // namespace selfview::detect::corner_detail

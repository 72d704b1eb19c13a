// The corner extractor's scan: gradient peaks on scan lines across an edge (corners_internal.h).
#include "corners_internal.h"

#include <algorithm>
#include <cmath>

namespace selfview::detect::corner_detail {

std::vector<Peak> scan_edge(const cv::Mat& img, const CameraModel& cam, const Eigen::Vector2d& centre,
                            const Eigen::Vector2d& d, const ScanPattern& pattern,
                            const CornerOptions& o, double kStep, const ScanWindow& window, int* scanned,
                            double flank_inner) {
  const double flank_outer = flank_inner + kFlankSpanPx;
  const Eigen::Vector2d n(-d.y(), d.x());
  std::vector<Peak> peaks;
  std::vector<float> prof, grad;
  std::vector<Peak> line_peaks;
  int line = 0;
  for (double s = pattern.near; s <= pattern.far; s = pattern.next(s), ++line) {
    ++*scanned;
    double lo, hi;
    window(s, &lo, &hi);
    if (!(hi - lo >= 2.0)) continue;
    // Room for the centroid window and the flank check beyond it.
    const double a = lo - flank_outer, b = hi + flank_outer;
    const int ns = int((b - a) / kStep) + 1;
    prof.resize(size_t(ns));
    grad.assign(size_t(ns), 0.0f);
    const Eigen::Vector2d base = centre + s * d;
    // The scan line is straight: both ends inside means every sample is.
    const Eigen::Vector2d p0 = base + a * n, p1 = base + (a + (ns - 1) * kStep) * n;
    if (!sample(img, p0.x(), p0.y()) || !sample(img, p1.x(), p1.y())) continue;
    for (int i = 0; i < ns; ++i) {
      const double t = a + i * kStep;
      prof[size_t(i)] = sample_inside(img, base.x() + t * n.x(), base.y() + t * n.y());
    }
    line_peaks.clear();
    for (int i = 1; i + 1 < ns; ++i)
      grad[size_t(i)] = std::abs(prof[size_t(i + 1)] - prof[size_t(i - 1)]) / float(2.0 * kStep);
    const int w = std::max(1, int(kCentroidHalfPx / kStep + 0.5));
    for (int i = 2; i + 2 < ns; ++i) {
      const double t = a + i * kStep;
      const float g = grad[size_t(i)];
      if (t < lo || t > hi || g < o.min_gradient || g < grad[size_t(i - 1)] || g <= grad[size_t(i + 1)]) continue;
      // Centroid of the gradient magnitude over +-2 px about the peak, above
      // the window's floor: unbiased for a symmetric blur.
      const int i0 = std::max(1, i - w), i1 = std::min(ns - 2, i + w);
      // A clean step is flat beyond the blur on both sides; a disc rim, a
      // shadow or texture within the flanks would pull the centroid.
      const int f0 = int(flank_inner / kStep + 0.5), f1 = int(flank_outer / kStep);
      bool clean = true;
      for (int j = f0; j <= f1 && clean; ++j)
        clean = (i - j < 1 || grad[size_t(i - j)] < o.max_flank_ratio * g) &&
                (i + j > ns - 2 || grad[size_t(i + j)] < o.max_flank_ratio * g);
      if (!clean && kStep < 1.0) continue;  // the fine pass only: the coarse one just finds the edge
      float floor_g = g;
      for (int j = i0; j <= i1; ++j) floor_g = std::min(floor_g, grad[size_t(j)]);
      double sw = 0.0, st = 0.0, st2 = 0.0;
      for (int j = i0; j <= i1; ++j) {
        const double wgt = grad[size_t(j)] - floor_g, tj = a + j * kStep;
        sw += wgt;
        st += wgt * tj;
        st2 += wgt * tj * tj;
      }
      if (sw > 0.0) {
        const double tc = st / sw;
        line_peaks.push_back({line, {s, to_ideal(cam, base + tc * n), double(g)}, a + i * kStep,
                              std::sqrt(std::max(0.0, st2 / sw - tc * tc))});
      }
    }
    // A peak with another strong one within 3 px cannot be located cleanly
    // (a disc rim beside the finger's edge): leave this scan line's pair out.
    for (size_t i = 0; i < line_peaks.size(); ++i) {
      bool isolated = true;
      for (size_t j = 0; j < line_peaks.size() && isolated; ++j)
        isolated = j == i || std::abs(line_peaks[j].t - line_peaks[i].t) > 3.0 ||
                   line_peaks[j].p.gradient < 0.3 * line_peaks[i].p.gradient;
      if (isolated) peaks.push_back(line_peaks[i]);
    }
  }
  return peaks;
}

std::vector<EdgePoint> strongest_per_line(const std::vector<Peak>& peaks) {
  std::vector<EdgePoint> out;
  for (size_t i = 0; i < peaks.size();) {
    size_t j = i, arg = i;
    for (; j < peaks.size() && peaks[j].line == peaks[i].line; ++j)
      if (peaks[j].p.gradient > peaks[arg].p.gradient) arg = j;
    out.push_back(peaks[arg].p);
    i = j;
  }
  return out;
}

double median_width(const std::vector<Peak>& peaks) {
  if (peaks.empty()) return 0.0;
  std::vector<double> widths;
  widths.reserve(peaks.size());
  for (const Peak& p : peaks) widths.push_back(p.width);
  std::nth_element(widths.begin(), widths.begin() + long(widths.size() / 2), widths.end());
  return widths[widths.size() / 2];
}

double clean_flank_inner(const std::vector<Peak>& coarse) {
  return std::max(kFlankInnerPx, kFlankWidths * median_width(coarse));
}

}  // namespace selfview::detect::corner_detail

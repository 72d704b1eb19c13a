// The corner extractor's line fit: the straight edge among the peaks and the
// robust total-least-squares line (corners_internal.h).
#include "corners_internal.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include <Eigen/Eigenvalues>

namespace selfview::detect::corner_detail {

namespace {

/// Least-median-of-squares start for fit_line: of the lines through pairs of
/// points half the list apart (and a quarter apart; the points are ordered
/// along the edge), the one with the smallest
/// median distance; its inliers start the fit. A cluster of wrong points (a
/// disc rim beside the edge near the corner) tilts a least-squares start
/// enough for a median band to keep some of them.
std::vector<char> lmeds_start(const std::vector<EdgePoint>& pts) {
  std::vector<char> use(pts.size(), 1);
  const size_t n = pts.size();
  if (n < 6) return use;
  // Each hypothesis is scored on at most 32 points spread along the edge.
  constexpr size_t kScore = 32;
  const size_t score_stride = (n + kScore - 1) / kScore;
  float sx[kScore], sy[kScore], r[kScore];
  size_t m = 0;
  for (size_t j = 0; j < n && m < kScore; j += score_stride, ++m) sx[m] = float(pts[j].q.x()), sy[m] = float(pts[j].q.y());
  float best = std::numeric_limits<float>::infinity();
  Eigen::Vector2d bp = Eigen::Vector2d::Zero(), bn = Eigen::Vector2d::Zero();
  // 12 hypotheses through pairs half the list apart, and 6 a quarter apart.
  for (size_t gap : {n / 2, n / 4}) {
    const size_t count = gap == n / 2 ? 12 : 6, stride = std::max<size_t>(1, (n - gap) / count);
    for (size_t i = 0; i + gap < n; i += stride) {
      const Eigen::Vector2d dq = pts[i + gap].q - pts[i].q;
      if (dq.norm() < 1e-6) continue;
      const float nx = float(-dq.y() / dq.norm()), ny = float(dq.x() / dq.norm());
      const float px = float(pts[i].q.x()), py = float(pts[i].q.y());
      // The median is below the best so far only if more than half the
      // distances are: the selection runs only then.
      size_t below = 0;
      for (size_t j = 0; j < m; ++j) {
        r[j] = std::abs(nx * (sx[j] - px) + ny * (sy[j] - py));
        below += r[j] < best;
      }
      if (below <= m / 2) continue;
      std::nth_element(r, r + m / 2, r + m);
      if (r[m / 2] < best) best = r[m / 2], bp = pts[i].q, bn = Eigen::Vector2d(nx, ny);
    }
  }
  if (!std::isfinite(best)) return use;
  const double thr = std::max(kMinInlierPx, kInlierMads * 1.4826 * best);
  for (size_t j = 0; j < n; ++j) use[j] = std::abs(bn.dot(pts[j].q - bp)) <= thr;
  return use;
}

}  // namespace

double offset_variance(const Line& l, const Eigen::Vector2d& q) {
  const double n = l.inliers;
  // The inliers' scatter about the line (n - 2 degrees of freedom), pooled with their own standard
  // deviation from their step fits as kPointSigmaDof more: a few inliers kept by the median band can
  // scatter less than their noise by chance, and their own sigmas, fitted to the pixels, do not.
  const double nu = kPointSigmaDof, dof = std::max(1.0, n - 2.0);
  const double sigma2 = (l.residual * l.residual * n + nu * l.point_sigma * l.point_sigma) / (dof + nu);
  const double s = l.dir.dot(q - l.point);
  return sigma2 * (1.0 / n + s * s / std::max(l.spread2, 1e-9));
}

std::optional<Line> fit_line(const std::vector<EdgePoint>& pts, int min_points, bool robust_start) {
  std::vector<char> use = robust_start ? lmeds_start(pts) : std::vector<char>(pts.size(), 1);
  Line line;
  for (int pass = 0; pass < 3; ++pass) {
    Eigen::Vector2d c = Eigen::Vector2d::Zero();
    int n = 0;
    for (size_t i = 0; i < pts.size(); ++i)
      if (use[i]) c += pts[i].q, ++n;
    if (n < min_points) return std::nullopt;
    c /= n;
    Eigen::Matrix2d S = Eigen::Matrix2d::Zero();
    for (size_t i = 0; i < pts.size(); ++i)
      if (use[i]) S += (pts[i].q - c) * (pts[i].q - c).transpose();
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(S);
    line.point = c;
    line.dir = es.eigenvectors().col(1);
    const Eigen::Vector2d nrm(-line.dir.y(), line.dir.x());
    std::vector<double> r(pts.size());
    for (size_t i = 0; i < pts.size(); ++i) r[i] = std::abs(nrm.dot(pts[i].q - c));
    if (pass == 2) break;
    std::vector<double> used;
    for (size_t i = 0; i < pts.size(); ++i)
      if (use[i]) used.push_back(r[i]);
    std::nth_element(used.begin(), used.begin() + long(used.size() / 2), used.end());
    const double thr = std::max(kMinInlierPx, kInlierMads * 1.4826 * used[used.size() / 2]);
    for (size_t i = 0; i < pts.size(); ++i) use[i] = r[i] <= thr;
  }
  const Eigen::Vector2d nrm(-line.dir.y(), line.dir.x());
  double ss = 0.0, g = 0.0, sigma2 = 0.0;
  line.nearest_s = std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < pts.size(); ++i) {
    if (!use[i]) continue;
    const double d = nrm.dot(pts[i].q - line.point);
    ss += d * d;
    g += pts[i].gradient;
    sigma2 += pts[i].sigma * pts[i].sigma;
    ++line.inliers;
    line.nearest_s = std::min(line.nearest_s, pts[i].s);
    const double along = line.dir.dot(pts[i].q - line.point);
    line.spread2 += along * along;
  }
  if (line.inliers < min_points) return std::nullopt;
  line.residual = std::sqrt(ss / line.inliers);
  line.gradient = g / line.inliers;
  line.point_sigma = std::sqrt(sigma2 / line.inliers);
  return line;
}

std::vector<EdgePoint> straight_edge(const std::vector<Peak>& peaks, const Eigen::Vector2d& predicted_dir,
                                     double tolerance_px, double max_turn_rad) {
  std::vector<EdgePoint> out;
  if (peaks.size() < 2) return out;
  std::mt19937 rng(12345);  // fixed: extraction is deterministic
  std::uniform_int_distribution<size_t> pick(0, peaks.size() - 1);
  const double cos_max = std::cos(max_turn_rad);
  // A line through a peak of every scan line cannot be beaten, in count or in
  // spread: the search stops there (on a clean edge, after a few tries).
  int lines = 0;
  for (size_t i = 0; i < peaks.size(); ++i) lines += i == 0 || peaks[i].line != peaks[i - 1].line;
  int best_count = 0;
  double best_spread = 0.0;
  Eigen::Vector2d best_p = Eigen::Vector2d::Zero(), best_n = Eigen::Vector2d::Zero();
  for (int it = 0; it < 80 && best_count < lines; ++it) {
    const Peak& a = peaks[pick(rng)];
    const Peak& b = peaks[pick(rng)];
    if (a.line == b.line) continue;
    const Eigen::Vector2d dq = b.p.q - a.p.q;
    if (dq.norm() < 3.0 || std::abs(dq.normalized().dot(predicted_dir)) < cos_max) continue;
    const Eigen::Vector2d nn(-dq.y() / dq.norm(), dq.x() / dq.norm());
    // Count scan lines with a peak on the line.
    int count = 0, last = -1;
    double smin = 1e9, smax = -1e9;
    for (const Peak& p : peaks) {
      if (std::abs(nn.dot(p.p.q - a.p.q)) > tolerance_px || p.line == last) continue;
      last = p.line;  // peaks are ordered by scan line
      ++count;
      smin = std::min(smin, p.p.s);
      smax = std::max(smax, p.p.s);
    }
    if (count > best_count || (count == best_count && smax - smin > best_spread)) {
      best_count = count;
      best_spread = smax - smin;
      best_p = a.p.q;
      best_n = nn;
    }
  }
  if (best_count < 2) return out;
  // The peak nearest the line on each scan line.
  for (size_t i = 0; i < peaks.size();) {
    size_t j = i, arg = i;
    double dmin = 1e9;
    for (; j < peaks.size() && peaks[j].line == peaks[i].line; ++j) {
      const double dist = std::abs(best_n.dot(peaks[j].p.q - best_p));
      if (dist < dmin) dmin = dist, arg = j;
    }
    if (dmin <= tolerance_px) out.push_back(peaks[arg].p);
    i = j;
  }
  return out;
}

}  // namespace selfview::detect::corner_detail

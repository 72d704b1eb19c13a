#include "selfview/eval/crb.h"

#include <algorithm>
#include <cmath>

#include <Eigen/LU>

namespace selfview::eval {

namespace {

constexpr double kGridPx = 1.0 / 200.0;

/// s <- s * box(width), on the grid: a kernel of floor(width / h) full
/// samples and the fraction left split between its two ends (a box narrower
/// than two samples is a no-op).
std::vector<double> convolve_box(const std::vector<double>& s, double width) {
  const double w = width / kGridPx;
  if (w < 2.0) return s;
  const int n = int(std::floor(w));
  std::vector<double> k(size_t(n) + 2, 1.0);
  k.front() = k.back() = 0.5 * (w - n);
  for (double& x : k) x /= w;
  std::vector<double> out(s.size() + k.size() - 1, 0.0);
  for (size_t i = 0; i < s.size(); ++i)
    for (size_t j = 0; j < k.size(); ++j) out[i + j] += s[i] * k[j];
  return out;
}

PointBound from_information(const Eigen::Matrix2d& F) {
  PointBound b;
  // Positive definite with a margin: an information matrix that only just
  // fails to be singular gives no honest bound either.
  const double tr = F.trace();
  if (!(tr > 0.0) || !std::isfinite(tr) || !(F.determinant() > 1e-12 * tr * tr)) return b;
  b.cov_px2 = F.inverse();
  b.cov_px2 = 0.5 * (b.cov_px2 + b.cov_px2.transpose()).eval();
  b.rms_px = std::sqrt(b.cov_px2.trace());
  b.finite = true;
  return b;
}

}  // namespace

namespace {

/// The line-spread function of `blur` as grid weights (sum 1, spacing kGridPx, centred).
std::vector<double> line_spread(const EdgeBlur& blur) {
  const Eigen::Vector2d n = blur.normal.normalized();
  // A Gaussian on the grid (a delta for sigma 0), then the boxes.
  std::vector<double> s;
  const double sigma = std::max(0.0, blur.psf_sigma_px);
  if (sigma < 2.0 * kGridPx) {
    s = {1.0};
  } else {
    const int half = int(std::ceil(6.0 * sigma / kGridPx));
    s.resize(size_t(2 * half + 1));
    double sum = 0.0;
    for (int i = -half; i <= half; ++i) sum += s[size_t(i + half)] = std::exp(-0.5 * std::pow(i * kGridPx / sigma, 2));
    for (double& x : s) x /= sum;
  }
  if (blur.pixel_box) {
    s = convolve_box(s, std::abs(n.x()));
    s = convolve_box(s, std::abs(n.y()));
  }
  if (blur.motion_px > 0.0) s = convolve_box(s, blur.motion_px * std::abs(blur.motion_dir.normalized().dot(n)));
  return s;
}

}  // namespace

double line_spread_energy(const EdgeBlur& blur) {
  const std::vector<double> s = line_spread(blur);
  // s holds grid weights (sum 1): the density is s / h, and J = sum (s / h)^2 h.
  double j = 0.0;
  for (double x : s) j += x * x;
  return j / kGridPx;
}

double level_nuisance_efficiency(const EdgeBlur& blur, double half_px) {
  const std::vector<double> s = line_spread(blur);
  const int ns = int(s.size()), half = int(std::lround(half_px / kGridPx));
  if (!(half > 0)) return 0.0;
  // On the grid over [-half_px, half_px] about the spread's centre: f = s / h (the offset's column,
  // up to the contrast), S its running integral; the moments of {1, S} and their products with f.
  double g11 = 0, g1S = 0, gSS = 0, b1 = 0, bS = 0, ff = 0, S = 0;
  const int centre = (ns - 1) / 2;
  for (int k = std::min(0, centre - half); k <= std::max(ns - 1, centre + half); ++k) {
    const double w = k >= 0 && k < ns ? s[size_t(k)] : 0.0;
    const double f = w / kGridPx, Sm = S + 0.5 * w;  // S at the sample's centre
    S += w;
    if (std::abs(k - centre) > half) continue;
    g11 += kGridPx, g1S += Sm * kGridPx, gSS += Sm * Sm * kGridPx;
    b1 += f * kGridPx, bS += f * Sm * kGridPx, ff += f * f * kGridPx;
  }
  const double det = g11 * gSS - g1S * g1S;
  if (!(ff > 0.0) || !(det > 0.0)) return 0.0;
  const double proj = (gSS * b1 * b1 - 2.0 * g1S * b1 * bS + g11 * bS * bS) / det;
  return std::clamp(1.0 - proj / ff, 0.0, 1.0);
}

double EdgeEvidence::information_per_px() const {
  if (!(noise_var_grey2 > 0.0)) return 0.0;
  return contrast_grey * contrast_grey * spread_energy / noise_var_grey2;
}

double edge_offset_information(const EdgeEvidence& e) {
  const double t0 = std::max(0.0, e.t0_px), t1 = e.t1_px;
  const double k = e.information_per_px();
  if (!(t1 > t0) || !(k > 0.0) || !std::isfinite(k)) return 0.0;
  const double m0 = t1 - t0, m1 = 0.5 * (t1 * t1 - t0 * t0), m2 = (t1 * t1 * t1 - t0 * t0 * t0) / 3.0;
  return k * (m0 - m1 * m1 / m2);  // the edge's turn eliminated
}

PointBound corner_bound(const EdgeEvidence& a, const EdgeEvidence& b) {
  Eigen::Matrix2d F = Eigen::Matrix2d::Zero();
  for (const EdgeEvidence* e : {&a, &b}) {
    const double kw = edge_offset_information(*e);
    if (!(kw > 0.0)) continue;
    const Eigen::Vector2d d = e->dir.normalized();
    const Eigen::Vector2d nrm(-d.y(), d.x());
    F += kw * nrm * nrm.transpose();
  }
  return from_information(F);
}

PointBound disc_centre_bound(const std::vector<RimSample>& rim) {
  Eigen::Matrix2d F = Eigen::Matrix2d::Zero();
  for (const RimSample& r : rim) {
    if (!(r.length_px > 0.0) || !(r.information_per_px > 0.0) || !std::isfinite(r.information_per_px)) continue;
    const Eigen::Vector2d n = r.normal.normalized();
    F += r.information_per_px * r.length_px * n * n.transpose();
  }
  return from_information(F);
}

PointBound circle_centre_bound(double radius_px, double information_per_px) {
  return from_information(Eigen::Matrix2d::Identity() * information_per_px * M_PI * radius_px);
}

}  // namespace selfview::eval

// The corner extractor's edge location: a blurred-step fit to the raw pixel
// runs across an edge, and the line fitted to every pixel along it
// (corners_internal.h).
#include "corners_internal.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

namespace selfview::detect::corner_detail {

namespace {

/// The standard normal CDF and density, tabulated: the edge-profile fits
/// below evaluate them ~50 times per edge point.
class NormalTable {
 public:
  static constexpr double kMax = 6.0, kStep = 1.0 / 64.0;
  NormalTable() {
    const int n = int(2.0 * kMax / kStep) + 2;
    table_.resize(size_t(n));
    for (int i = 0; i < n; ++i) {
      const double z = -kMax + i * kStep;
      table_[size_t(i)] = {0.5 * std::erfc(-z / std::sqrt(2.0)), std::exp(-0.5 * z * z) / std::sqrt(2.0 * M_PI)};
    }
  }
  /// Phi(z) and phi(z), linearly interpolated (error < 1e-5).
  void eval(double z, double* cdf, double* pdf) const {
    if (!(z > -kMax)) { *cdf = 0.0, *pdf = 0.0; return; }
    if (!(z < kMax)) { *cdf = 1.0, *pdf = 0.0; return; }
    const double x = (z + kMax) * (1.0 / kStep);
    const int i = int(x);
    const double a = x - i;
    const Entry &e0 = table_[size_t(i)], &e1 = table_[size_t(i) + 1];
    *cdf = (1 - a) * e0.cdf + a * e1.cdf;
    *pdf = (1 - a) * e0.pdf + a * e1.pdf;
  }
 private:
  struct Entry {
    double cdf, pdf;
  };
  std::vector<Entry> table_;  // the two side by side: one lookup reads both
};

/// Where a blurred step crosses a run of raw pixel values prof[k0..k1]: the
/// least-squares fit of A + H Phi((k - c) / w), from c0, w0. A and H enter
/// linearly and are solved for at each (c, w); Gauss-Newton moves (c, w)
/// along the Jacobian projected off them (variable projection). Fitting the
/// pixels themselves, not interpolated samples, and the blur width with
/// them, leaves the location free of the pixel-phase bias of a windowed
/// centroid (which does not average out along an edge aligned with the
/// pixel grid). With `free_width` false, w stays w0 and only c moves: under
/// heavy noise the eight or so pixels of a run cannot pin both, and the
/// width's steps throw the location off; a symmetric step's location is not
/// biased by a width that is somewhat wrong. False when the fit leaves
/// [c0 - max_shift, c0 + max_shift] (1 px at the nominal blur, wider with it:
/// the gradient peak that gives c0 is flatter) or the width is implausible.
/// `sigma_out`: the standard deviation of c, from the fit's residual variance
/// (m - 4 degrees of freedom, or m - 3 with the width fixed) and its normal
/// equations projected off (A, H).
bool fit_step_once(const float* prof, int k0, int k1, double c0, double w0, double max_shift, bool free_width,
                   double* c_out, double* w_out, double* sigma_out) {
  static const NormalTable table;
  constexpr int kMaxRun = 32;
  const int m = k1 - k0 + 1;
  if (m < 6 || m > kMaxRun) return false;
  double c = c0, w = w0, var_c = 0.0;
  for (int it = 0; it < 8; ++it) {
    const double inv_w = 1.0 / w;
    // One pass of sums. With A and H solved from span{1, E}, the residual r is orthogonal to 1 and E,
    // and the Jacobian's columns are J_c = k F and J_w = k F z (k = -H / w, F the density at each
    // pixel, z its standardised distance from c): their projections off span{1, E}, and the normal
    // equations and gradient of (c, w), follow from these sums alone.
    double sE = 0, sEE = 0, sP = 0, sEP = 0, sPP = 0;
    double sF = 0, sEF = 0, sFz = 0, sEFz = 0, sFF = 0, sFFz = 0, sFFzz = 0, sFP = 0, sFzP = 0;
    for (int j = 0; j < m; ++j) {
      const double z = (k0 + j - c) * inv_w;
      double e, f;
      table.eval(z, &e, &f);
      const double p = prof[k0 + j], fz = f * z;
      sE += e, sEE += e * e, sP += p, sEP += e * p, sPP += p * p;
      sF += f, sEF += e * f, sFz += fz, sEFz += e * fz, sFF += f * f, sFFz += f * fz, sFFzz += fz * fz;
      sFP += f * p, sFzP += fz * p;
    }
    const double s1 = m, det = s1 * sEE - sE * sE;
    if (!(det > 1e-9)) return false;
    const double A = (sEE * sP - sE * sEP) / det, H = (s1 * sEP - sE * sP) / det;
    const double k = -H * inv_w;
    // Coefficients of the projections of F and F z onto 1 and E: (M^T M)^-1 M^T (.).
    const double ac = (sEE * sF - sE * sEF) / det, bc = (s1 * sEF - sE * sF) / det;
    const double aw = (sEE * sFz - sE * sEFz) / det, bw = (s1 * sEFz - sE * sFz) / det;
    const double cc = k * k * (sFF - ac * sF - bc * sEF), cw = k * k * (sFFz - ac * sFz - bc * sEFz);
    const double ww = k * k * (sFFzz - aw * sFz - bw * sEFz);
    const double rc = k * (sFP - A * sF - H * sEF), rw = k * (sFzP - A * sFz - H * sEFz);
    const double rr = std::max(0.0, sPP - A * sP - H * sEP);
    double dc = 0.0, dw = 0.0;
    if (free_width) {
      const double dd = cc * ww - cw * cw;
      if (!(dd > 1e-12 * (cc * ww + 1e-30))) return false;
      dc = (ww * rc - cw * rw) / dd, dw = (cc * rw - cw * rc) / dd;
      var_c = rr / (m - 4) * ww / dd;  // at this iterate; the last step is ~1e-4 px
    } else {
      if (!(cc > 1e-12)) return false;
      dc = rc / cc;
      var_c = rr / (m - 3) / cc;
    }
    c += dc;
    w += dw;
    if (!(std::abs(c - c0) <= max_shift && w > 0.25 && w < 6.0)) return false;
    if (std::abs(dc) < 1e-2 && std::abs(dw) < 5e-2) break;  // Gauss-Newton: the next step would be ~1e-4
  }
  *c_out = c;
  *w_out = w;
  *sigma_out = std::sqrt(var_c);
  return true;
}

/// fit_step_once with the width free, or, where that fails, with it fixed at w0.
bool fit_step(const float* prof, int k0, int k1, double c0, double w0, double max_shift, double* c_out,
              double* w_out, double* sigma_out) {
  return fit_step_once(prof, k0, k1, c0, w0, max_shift, true, c_out, w_out, sigma_out) ||
         fit_step_once(prof, k0, k1, c0, w0, max_shift, false, c_out, w_out, sigma_out);
}

/// 255 (k / 255)^gamma for each 8-bit value k: the pixel in linear light, up
/// to the black level and gain (which the step fit's A and H absorb). Kept
/// per thread for the last gamma asked for.
const float* linearising_table(double gamma) {
  thread_local double table_gamma = 0.0;
  thread_local float table[256];
  if (gamma != table_gamma) {
    for (int k = 0; k < 256; ++k) table[k] = float(255.0 * std::pow(k / 255.0, gamma));
    table_gamma = gamma;
  }
  return table;
}

/// The pixel noise's standard deviation near `centre`, from the pixels within
/// `half` of it (clipped to the image): Immerkaer's mask (1 -2 1; -2 4 -2;
/// 1 -2 1), the difference of two Laplacians, is blind to constant and linear
/// grey, and its response to white noise has a standard deviation of 6 sigma;
/// its median magnitude (0.674 of that for Gaussian noise) is not moved by the
/// few pixels on an edge or a corner. J. Immerkaer, "Fast noise variance
/// estimation", CVIU 64(2), 1996 (there, the mean magnitude over the image).
double patch_noise_grey(const cv::Mat& img, const Eigen::Vector2d& centre, int half) {
  const int cx = int(std::lround(centre.x())), cy = int(std::lround(centre.y()));
  const int x0 = std::max(1, cx - half), x1 = std::min(img.cols - 2, cx + half);
  const int y0 = std::max(1, cy - half), y1 = std::min(img.rows - 2, cy + half);
  if (x1 < x0 || y1 < y0) return 0.0;
  thread_local std::vector<int> resp;
  resp.clear();
  for (int y = y0; y <= y1; ++y) {
    const std::uint8_t *a = img.ptr<std::uint8_t>(y - 1), *b = img.ptr<std::uint8_t>(y), *c = img.ptr<std::uint8_t>(y + 1);
    for (int x = x0; x <= x1; ++x) {
      const int r = (a[x - 1] + a[x + 1] + c[x - 1] + c[x + 1]) - 2 * (a[x] + c[x] + b[x - 1] + b[x + 1]) + 4 * b[x];
      resp.push_back(std::abs(r));
    }
  }
  std::nth_element(resp.begin(), resp.begin() + resp.size() / 2, resp.end());
  return resp[resp.size() / 2] / (0.6745 * 6.0);
}

}  // namespace

std::vector<Peak> scan_runs(const cv::Mat& img, const CameraModel& cam, const Eigen::Vector2d& centre,
                            const Eigen::Vector2d& d, const ScanPattern& pattern, const CornerOptions& o,
                            const ScanWindow& window, int* scanned, double flank_inner, double blur_scale) {
  const bool columns = std::abs(d.x()) >= std::abs(d.y());
  const Eigen::Vector2d n(-d.y(), d.x());
  // Offset across the edge per pixel along the run, signed; its magnitude
  // is the cosine between the run and the edge normal (>= 0.707).
  const double sn = columns ? n.y() : n.x(), cn = std::abs(sn);
  const double flank_outer = flank_inner + kFlankSpanPx;
  // The fit spans the blurred step and its flat shoulders: +-kStepFitHalfPx across an edge of the
  // nominal blur, blur_scale times that across a blurrier one; the isolation distance, the fit's
  // starting width and how far it may move from the gradient peak scale with it too.
  const int half_fit = std::max(3, int(std::lround(kStepFitHalfPx * blur_scale / cn)));
  const int f0 = int(std::ceil(flank_inner / cn)), f1 = std::max(f0, int(std::floor(flank_outer / cn)));
  const int reach = std::max(f1, half_fit) + 1;
  std::vector<Peak> peaks;
  const float* linear = o.gamma != 1.0 ? linearising_table(o.gamma) : nullptr;
  std::vector<float> prof, grad, lin;
  // What the flank test takes as noise: flank_noise_sigmas standard
  // deviations of a central difference ((p[i+1] - p[i-1]) / 2: sigma / sqrt 2).
  // Measured when a flank first fails the ratio test (on a clean, quiet image
  // none does, and nothing is spent on it); negative until then.
  float floor_g = o.flank_noise_sigmas > 0.0 ? -1.0f : 0.0f;
  const auto noise_floor = [&] {
    if (floor_g < 0.0f) floor_g = float(o.flank_noise_sigmas * patch_noise_grey(img, centre, 12) / std::sqrt(2.0));
    return floor_g;
  };
  std::vector<int> cands;
  int line = 0, last_run = std::numeric_limits<int>::min();
  const int run_len = columns ? img.rows : img.cols, across = columns ? img.cols : img.rows;
  for (double s = pattern.near; s <= pattern.far; s = pattern.next(s), ++line) {
    ++*scanned;
    const Eigen::Vector2d base = centre + s * d;
    // The run through the scan position, and the point of the scan's base
    // line on it.
    const int r = int(std::lround(columns ? base.x() : base.y()));
    if (r == last_run || r < 0 || r >= across) continue;
    last_run = r;
    const double lambda = (r - (columns ? base.x() : base.y())) / (columns ? d.x() : d.y());
    const Eigen::Vector2d p = base + lambda * d;
    const double p_run = columns ? p.y() : p.x();
    double lo, hi;
    window(s + lambda, &lo, &hi);
    if (!(hi - lo >= 2.0)) continue;
    const double tlo = std::min(lo / sn, hi / sn), thi = std::max(lo / sn, hi / sn);
    const int k_first = int(std::floor(p_run + tlo)) - reach - 1, k_last = int(std::ceil(p_run + thi)) + reach + 1;
    if (k_first < 0 || k_last >= run_len) continue;
    const int ns = k_last - k_first + 1;
    prof.resize(size_t(ns));
    grad.assign(size_t(ns), 0.0f);
    if (columns) {
      for (int i = 0; i < ns; ++i) prof[size_t(i)] = img.at<std::uint8_t>(k_first + i, r);
    } else {
      const std::uint8_t* row = img.ptr<std::uint8_t>(r);
      for (int i = 0; i < ns; ++i) prof[size_t(i)] = row[k_first + i];
    }
    for (int i = 1; i + 1 < ns; ++i) grad[size_t(i)] = 0.5f * std::abs(prof[size_t(i + 1)] - prof[size_t(i - 1)]);
    // Candidates: local maxima of the gradient inside the window with clean
    // flanks; of those with no other strong one within 3 px (a disc rim
    // beside the edge), the strongest is located by the step fit.
    cands.clear();
    for (int i = 2; i + 2 < ns; ++i) {
      const double tau = k_first + i - p_run;  // along the run from the base line
      const float g = grad[size_t(i)];
      if (tau < tlo || tau > thi || g < o.min_gradient * cn || g < grad[size_t(i - 1)] || g <= grad[size_t(i + 1)])
        continue;
      const float by_ratio = float(o.max_flank_ratio) * g;
      bool clean = true;
      for (int j = f0; j <= f1 && clean; ++j)
        for (const int k : {i - j, i + j})
          if (k >= 1 && k <= ns - 2 && grad[size_t(k)] >= by_ratio) clean = clean && grad[size_t(k)] < noise_floor();
      if (clean) cands.push_back(i);
    }
    // Two maxima with no valley between them below kSamePeakValley of the lower are the top of one
    // step's gradient: a defocused edge's is flat-topped, and noise ripples it into several maxima.
    const auto same_peak = [&](int a, int b) {
      const float floor_v = float(kSamePeakValley) * std::min(grad[size_t(a)], grad[size_t(b)]);
      for (int k = std::min(a, b) + 1; k < std::max(a, b); ++k)
        if (grad[size_t(k)] < floor_v) return false;
      return true;
    };
    int best = -1;
    for (int i : cands) {
      bool isolated = true;
      for (int j : cands)
        isolated = isolated && (j == i || std::abs(j - i) * cn > 3.0 * blur_scale ||
                                grad[size_t(j)] < 0.3f * grad[size_t(i)] || same_peak(i, j));
      if (isolated && (best < 0 || grad[size_t(i)] > grad[size_t(best)])) best = i;
    }
    if (best < 0) continue;
    const int i = best;
    const float g = grad[size_t(i)];
    // Start: the parabola through the gradient peak.
    const double gm = grad[size_t(i - 1)], gp = grad[size_t(i + 1)], den = gm - 2.0 * g + gp;
    const double c0 = i + (den < 0.0 ? 0.5 * (gm - gp) / den : 0.0);
    const int k0 = std::max(0, i - half_fit), k1 = std::min(ns - 1, i + half_fit);
    double c, w, sigma_c;
    const float* fitted = prof.data();
    if (linear) {
      lin.resize(prof.size());
      for (int k = k0; k <= k1; ++k) lin[size_t(k)] = linear[int(prof[size_t(k)])];
      fitted = lin.data();
    }
    if (!fit_step(fitted, k0, k1, c0, 0.8 * blur_scale / cn, blur_scale, &c, &w, &sigma_c)) continue;
    const double tau_c = k_first + c - p_run;
    const Eigen::Vector2d q = p + tau_c * (columns ? Eigen::Vector2d::UnitY() : Eigen::Vector2d::UnitX());
    peaks.push_back({line, {s + lambda, to_ideal(cam, q), double(g) / cn, sigma_c * cn}, tau_c * sn, w * cn});
  }
  return peaks;
}

EdgeBlur edge_blur(const cv::Mat& img, const CameraModel& cam, const Eigen::Vector2d& centre,
                   const Eigen::Vector2d& d, const ScanPattern& coarse_pattern, const CornerOptions& o,
                   const ScanWindow& window, const std::vector<Peak>& coarse) {
  EdgeBlur b;
  // Only an edge whose coarse centroid width says its blur may exceed 1 px needs the probe: below
  // that blur_scale is 1 whatever it finds.
  const double centroid_width = median_width(coarse);
  b.flank_inner = std::max(kFlankInnerPx, kFlankWidths * centroid_width);  // clean_flank_inner
  if (coarse.empty() || centroid_width < kBlurProbeCentroidWidthPx) return b;
  // The probe: scan_runs fitting over +-8 px (blur_scale 8 / 3.5) without the flank test, on the
  // first coarse lines.
  CornerOptions probe = o;
  probe.max_flank_ratio = 1.0;
  const ScanPattern lines{coarse_pattern.near,
                          std::min(coarse_pattern.far, coarse_pattern.near + (kBlurProbeLines - 1) * coarse_pattern.step),
                          coarse_pattern.step};
  int scanned = 0;
  const std::vector<Peak> fits = scan_runs(img, cam, centre, d, lines, probe, window, &scanned,
                                           kFlankInnerPx * 8.0 / 3.5, 8.0 / 3.5);
  if (fits.size() < 3) return b;
  std::vector<double> w;
  w.reserve(fits.size());
  for (const Peak& p : fits) w.push_back(p.width);
  // The lower quartile: a disc rim or the other edge within a run only widens its fit.
  std::nth_element(w.begin(), w.begin() + long(w.size() / 4), w.end());
  const double from_fits = kFlankWidths * w[w.size() / 4];
  b.blur_scale = std::max(1.0, from_fits / kFlankInnerPx);
  b.flank_inner = std::max(b.flank_inner, from_fits);
  return b;
}


namespace {
struct Buffers {
  std::vector<float> t, s, g;
  std::vector<int> first;
  std::vector<std::array<double, 6>> run;  // per run: n00, n01, n11, g0, g1 and its residual sum of squares
  std::vector<int> m;
  std::vector<char> keep;
  std::vector<double> sorted;
  std::vector<std::pair<double, Eigen::Vector2d>> knots;
};
}  // namespace

std::optional<EdgeFit> fit_edge_pixels(const cv::Mat& img, const CameraModel& cam, const Line& start,
                                       const EdgeBand& band, double w0, double gamma) {
  static const NormalTable table;
  const float* linear = gamma != 1.0 ? linearising_table(gamma) : nullptr;
  const Eigen::Vector2d d = band.d;
  const bool columns = std::abs(d.x()) >= std::abs(d.y());
  const int run_len = columns ? img.rows : img.cols, across = columns ? img.cols : img.rows;
  // The start line, oriented along d, about its point level with `centre` (ideal px).
  const Eigen::Vector2d u = start.dir.dot(d) >= 0 ? start.dir : Eigen::Vector2d(-start.dir);
  const Eigen::Vector2d nrm(-u.y(), u.x());
  const Eigen::Vector2d P = start.point + u.dot(to_ideal(cam, band.centre) - start.point) * u;
  // The line's distorted image, every kKnot px along it; between knots it is taken as straight (the
  // lens bends it by far less than a thousandth of a pixel over that length).
  constexpr double kKnot = 4.0;
  // (Thread-local buffers, reached once: in position-independent code every access to a thread_local
  // costs a call.)
  thread_local Buffers buffers;
  auto& knots = buffers.knots;
  knots.clear();
  for (double s = band.near;; s = std::min(band.far, s + kKnot)) {
    if (const auto q = from_ideal(cam, P + s * u)) knots.emplace_back(s, *q);
    if (s >= band.far) break;
  }
  if (knots.size() < 2) return std::nullopt;
  const int hf = int(std::ceil(band.half / std::max(columns ? std::abs(d.x()) : std::abs(d.y()), 0.5)));
  // The band's pixels, run by run: their offset across the start line and position along it (ideal
  // px, from P), their grey; first[k] is where run k's pixels begin.
  std::vector<float>&T = buffers.t, &S = buffers.s, &G = buffers.g;
  std::vector<int>& first = buffers.first;
  T.clear(), S.clear(), G.clear(), first.clear();
  int last = std::numeric_limits<int>::min();
  size_t sup = 0;
  for (size_t kn = 0; kn + 1 < knots.size(); ++kn) {
    const Eigen::Vector2d &a = knots[kn].second, &b = knots[kn + 1].second;
    const double ra = columns ? a.x() : a.y(), rb = columns ? b.x() : b.y();
    if (std::abs(rb - ra) < 1e-9) continue;
    const int lo = int(std::ceil(std::min(ra, rb) - 0.5)), hi = int(std::floor(std::max(ra, rb) - 0.5 + 1.0));
    for (int step = 0; step <= hi - lo; ++step) {
      const int r = ra < rb ? lo + step : hi - step;
      const double f = (r - ra) / (rb - ra);
      if (r == last || f < 0.0 || f > 1.0 || r < 0 || r >= across) continue;
      const double s = knots[kn].first + f * (knots[kn + 1].first - knots[kn].first);
      // The supporting scan lines ascend, and so does s (but for the last run of a knot segment, met
      // again at the next one's start): a search from the previous one's position.
      while (sup > 0 && band.support[sup - 1] >= s - band.reach) --sup;
      while (sup < band.support.size() && band.support[sup] < s - band.reach) ++sup;
      if (sup == band.support.size() || band.support[sup] > s + band.reach) continue;
      last = r;
      const double cross = columns ? a.y() + f * (b.y() - a.y()) : a.x() + f * (b.x() - a.x());
      const int k0 = int(std::lround(cross)) - hf, k1 = int(std::lround(cross)) + hf;
      if (k0 < 0 || k1 >= run_len) continue;
      bool clear = true;
      for (int k = k0; k <= k1 && clear; k += k1 - k0) {  // the run's two ends bound its distances to a ray
        const Eigen::Vector2d rel = (columns ? Eigen::Vector2d(r, k) : Eigen::Vector2d(k, r)) - band.centre;
        for (const Eigen::Vector2d& v : band.avoid) {
          const double dist = v.dot(rel) <= 0.0 ? rel.norm() : std::abs(v.x() * rel.y() - v.y() * rel.x());
          clear = clear && dist >= band.clear;
        }
      }
      if (!clear) continue;
      // Ideal coordinates along the run, interpolated between its end pixels (the lens's curvature over
      // a dozen pixels is far below a thousandth of one).
      const Eigen::Vector2d q0 = to_ideal(cam, columns ? Eigen::Vector2d(r, k0) : Eigen::Vector2d(k0, r)) - P;
      const Eigen::Vector2d q1 = to_ideal(cam, columns ? Eigen::Vector2d(r, k1) : Eigen::Vector2d(k1, r)) - P;
      const Eigen::Vector2d dq = (q1 - q0) / double(k1 - k0);
      const double t0 = nrm.dot(q0), dt = nrm.dot(dq), s0 = u.dot(q0), ds = u.dot(dq);
      const size_t begin = T.size();
      for (int k = k0; k <= k1; ++k) {
        const double t = t0 + (k - k0) * dt;
        if (std::abs(t) > band.half) continue;
        const std::uint8_t v = columns ? img.ptr<std::uint8_t>(k)[r] : img.ptr<std::uint8_t>(r)[k];
        T.push_back(float(t)), S.push_back(float(s0 + (k - k0) * ds)), G.push_back(linear ? linear[v] : float(v));
      }
      if (T.size() - begin >= 4) first.push_back(int(begin));
      else T.resize(begin), S.resize(begin), G.resize(begin);
    }
  }
  const int runs = int(first.size());
  first.push_back(int(T.size()));
  if (runs < 6) return std::nullopt;
  // About the pixels' mean position along the line the offset and the angle are uncorrelated.
  double s_mean = 0.0;
  for (const float s : S) s_mean += s;
  s_mean /= double(S.size());
  for (float& s : S) s = float(s - s_mean);
  double s_max = 1.0;
  for (const float s : S) s_max = std::max(s_max, double(std::abs(s)));

  auto& run = buffers.run;
  auto& run_m = buffers.m;
  auto& keep = buffers.keep;
  run.resize(size_t(runs));
  run_m.resize(size_t(runs));
  keep.assign(size_t(runs), 1);
  const double inv_w = 1.0 / w0;
  double o = 0.0, th = 0.0;
  bool converged = false;
  for (int it = 0; it < 4 && !converged; ++it) {
    for (int k = 0; k < runs; ++k) {
      const int b = first[size_t(k)], m = first[size_t(k) + 1] - b;
      run_m[size_t(k)] = 0;
      if (!keep[size_t(k)]) continue;
      const float *t = &T[size_t(b)], *sp = &S[size_t(b)], *gp = &G[size_t(b)];
      // One pass of sums. With the run's A and H solved from span{1, E}, its residual r is orthogonal
      // to 1 and E, so the projected normal equations and gradient need only these: J = c F (s),
      // c = -H / w, F the density at each pixel.
      double sE = 0, sEE = 0, sP = 0, sEP = 0, sPP = 0;
      double sF = 0, sEF = 0, sFs = 0, sEFs = 0, sFF = 0, sFFs = 0, sFFss = 0, sFP = 0, sFsP = 0;
      for (int j = 0; j < m; ++j) {
        double e, f;
        table.eval((t[j] - o - th * sp[j]) * inv_w, &e, &f);
        const double p = gp[j], sj = sp[j], fs = f * sj;
        sE += e, sEE += e * e, sP += p, sEP += e * p, sPP += p * p;
        sF += f, sEF += e * f, sFs += fs, sEFs += e * fs, sFF += f * f, sFFs += f * fs, sFFss += fs * fs;
        sFP += f * p, sFsP += fs * p;
      }
      const double s1 = m, det = s1 * sEE - sE * sE;
      if (!(det > 1e-6 * s1 * s1)) continue;  // the step is not inside the run
      const double A = (sEE * sP - sE * sEP) / det, H = (s1 * sEP - sE * sP) / det;
      const double c = -H * inv_w;
      // M^-1 [sum J; sum E J] for the two columns (offset: F, angle: F s).
      const double a0 = (sEE * sF - sE * sEF) / det, b0 = (s1 * sEF - sE * sF) / det;
      const double a1 = (sEE * sFs - sE * sEFs) / det, b1 = (s1 * sEFs - sE * sFs) / det;
      run[size_t(k)] = {c * c * (sFF - a0 * sF - b0 * sEF), c * c * (sFFs - a0 * sFs - b0 * sEFs),
                        c * c * (sFFss - a1 * sFs - b1 * sEFs), c * (sFP - A * sF - H * sEF),
                        c * (sFsP - A * sFs - H * sEFs), std::max(0.0, sPP - A * sP - H * sEP)};
      run_m[size_t(k)] = m;
    }
    if (it == 0) {
      // A run whose residual at the start is over six times the median run's (a disc rim or a mark in
      // the band) is left out.
      auto& sorted = buffers.sorted;
      sorted.clear();
      for (int k = 0; k < runs; ++k)
        if (run_m[size_t(k)]) sorted.push_back(run[size_t(k)][5] / run_m[size_t(k)]);
      if (sorted.size() < 6) return std::nullopt;
      std::nth_element(sorted.begin(), sorted.begin() + long(sorted.size() / 2), sorted.end());
      const double limit = 6.0 * sorted[sorted.size() / 2] + 1e-6;
      for (int k = 0; k < runs; ++k)
        if (run_m[size_t(k)] && run[size_t(k)][5] > limit * run_m[size_t(k)]) keep[size_t(k)] = 0;
    }
    // The normal equations in (offset, angle) over the runs kept.
    double n00 = 0, n01 = 0, n11 = 0, g0 = 0, g1 = 0;
    int used = 0;
    for (int k = 0; k < runs; ++k) {
      if (!run_m[size_t(k)] || !keep[size_t(k)]) continue;
      const auto& c = run[size_t(k)];
      n00 += c[0], n01 += c[1], n11 += c[2], g0 += c[3], g1 += c[4], ++used;
    }
    const double det = n00 * n11 - n01 * n01;
    if (used < 6 || !(det > 1e-12 * n00 * n11)) return std::nullopt;
    const double d0 = (n11 * g0 - n01 * g1) / det, d1 = (n00 * g1 - n01 * g0) / det;
    o += d0, th += d1;
    if (!(std::abs(o) < 1.0 && std::abs(th) * s_max < 1.0)) return std::nullopt;
    // Gauss-Newton from a start within a few hundredths of a pixel: after a step this small the next
    // one would be well under a thousandth of a pixel.
    converged = std::abs(d0) < 0.02 && std::abs(d1) * s_max < 0.02;
  }
  if (!converged) return std::nullopt;
  return EdgeFit{P + s_mean * u + o * nrm, (u + th * nrm).normalized()};
}

}  // namespace selfview::detect::corner_detail

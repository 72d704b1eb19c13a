// The corner extractor's edge location: a blurred-step fit to the raw pixel
// runs across an edge (corners_internal.h).
#include "corners_internal.h"

#include <algorithm>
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
    cdf_.resize(size_t(n));
    pdf_.resize(size_t(n));
    for (int i = 0; i < n; ++i) {
      const double z = -kMax + i * kStep;
      cdf_[size_t(i)] = 0.5 * std::erfc(-z / std::sqrt(2.0));
      pdf_[size_t(i)] = std::exp(-0.5 * z * z) / std::sqrt(2.0 * M_PI);
    }
  }
  /// Phi(z) and phi(z), linearly interpolated (error < 1e-5).
  void eval(double z, double* cdf, double* pdf) const {
    if (!(z > -kMax)) { *cdf = 0.0, *pdf = 0.0; return; }
    if (!(z < kMax)) { *cdf = 1.0, *pdf = 0.0; return; }
    const double x = (z + kMax) / kStep;
    const int i = int(x);
    const double a = x - i;
    *cdf = (1 - a) * cdf_[size_t(i)] + a * cdf_[size_t(i + 1)];
    *pdf = (1 - a) * pdf_[size_t(i)] + a * pdf_[size_t(i + 1)];
  }
 private:
  std::vector<double> cdf_, pdf_;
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
  double E[kMaxRun], F[kMaxRun];
  for (int it = 0; it < 8; ++it) {
    const double inv_w = 1.0 / w;
    double s1 = 0, sE = 0, sEE = 0, sP = 0, sEP = 0;
    for (int j = 0; j < m; ++j) {
      table.eval((k0 + j - c) * inv_w, &E[j], &F[j]);
      const double e = E[j], p = prof[k0 + j];
      s1 += 1, sE += e, sEE += e * e, sP += p, sEP += e * p;
    }
    const double det = s1 * sEE - sE * sE;
    if (!(det > 1e-9)) return false;
    const double A = (sEE * sP - sE * sEP) / det, H = (s1 * sEP - sE * sP) / det;
    // Jacobian of the model in c and w, and its projection off span{1, E}.
    double jc[kMaxRun], jw[kMaxRun];
    double s1c = 0, sEc = 0, s1w = 0, sEw = 0;
    for (int j = 0; j < m; ++j) {
      const double z = (k0 + j - c) * inv_w;
      jc[j] = -H * F[j] * inv_w;
      jw[j] = jc[j] * z;
      s1c += jc[j], sEc += E[j] * jc[j], s1w += jw[j], sEw += E[j] * jw[j];
    }
    // Coefficients of the projections onto 1 and E: (M^T M)^-1 M^T j.
    const double ac = (sEE * s1c - sE * sEc) / det, bc = (s1 * sEc - sE * s1c) / det;
    const double aw = (sEE * s1w - sE * sEw) / det, bw = (s1 * sEw - sE * s1w) / det;
    double cc = 0, cw = 0, ww = 0, rc = 0, rw = 0, rr = 0;
    for (int j = 0; j < m; ++j) {
      const double pc = jc[j] - ac - bc * E[j], pw = jw[j] - aw - bw * E[j];
      const double r = prof[k0 + j] - (A + H * E[j]);
      cc += pc * pc, cw += pc * pw, ww += pw * pw, rc += pc * r, rw += pw * r, rr += r * r;
    }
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
  // The fit spans the blurred step and its flat shoulders: +-3.5 px across an edge of the nominal blur,
  // blur_scale times that across a blurrier one; the isolation distance, the fit's starting width and
  // how far it may move from the gradient peak scale with it too.
  const int half_fit = std::max(3, int(std::lround(3.5 * blur_scale / cn)));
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
    int best = -1;
    for (int i : cands) {
      bool isolated = true;
      for (int j : cands)
        isolated = isolated && (j == i || std::abs(j - i) * cn > 3.0 * blur_scale || grad[size_t(j)] < 0.3f * grad[size_t(i)]);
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

}  // namespace selfview::detect::corner_detail

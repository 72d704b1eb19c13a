#include "selfview/detect/corners.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <random>
#include <stdexcept>

#include <opencv2/imgproc.hpp>

#include "selfview/differential.h"

namespace selfview::detect {

std::vector<CornerModel> corner_models(const Scenario& s, const Eigen::Isometry3d& cam_from_gripper) {
  const Fingers& f = s.fingers;
  const double a = 0.5 * f.opening_m, b = a + f.thickness_m, h = 0.5 * f.depth_m;
  const Eigen::Vector3d cam = cam_from_gripper.inverse().translation();
  std::vector<CornerModel> out;
  for (const GripperPoint& g : s.gripper_points) {
    const Eigen::Vector3d& p = g.in_gripper;
    const double ax = std::abs(p.x());
    const bool on_inner = std::abs(ax - a) < 1e-9, on_outer = std::abs(ax - b) < 1e-9;
    if ((!on_inner && !on_outer) || std::abs(std::abs(p.y()) - h) > 1e-9 || std::abs(p.z()) > 1e-9)
      throw std::invalid_argument("corner model: gripper point '" + g.name + "' is not a fingertip corner");
    // The corner's x face: outward normal away from the finger's other x face.
    const double sx = p.x() > 0 ? 1.0 : -1.0;
    const Eigen::Vector3d nx(on_inner ? -sx : sx, 0, 0), ny(0, p.y() > 0 ? 1 : -1, 0), nz(0, 0, 1);
    auto faces_camera = [&](const Eigen::Vector3d& n) { return n.dot(cam - p) > 0.0; };
    // The three box edges at the corner, pointing into the box, with their two faces.
    struct Edge {
      Eigen::Vector3d dir;
      double len;
      bool seen;
      bool in_contact_plane;
    };
    const Edge edges[3] = {
        {-nx, f.thickness_m, faces_camera(ny) || faces_camera(nz), true},
        {-ny, f.depth_m, faces_camera(nx) || faces_camera(nz), true},
        {-nz, f.length_m, faces_camera(nx) || faces_camera(ny), false},
    };
    std::vector<const Edge*> seen;
    for (const Edge& e : edges)
      if (e.seen) seen.push_back(&e);
    CornerModel m;
    if (seen.size() == 3) {  // prefer the two on the contact plane
      m.has_side = true;
      m.side_dir = seen[2]->dir;
      m.side_len_m = seen[2]->len;
      seen.erase(seen.begin() + 2);
    }
    m.name = g.name;
    m.in_gripper = p;
    for (size_t k = 0; k < 2; ++k) {
      if (k < seen.size()) {
        m.edge_dir[k] = seen[k]->dir;
        m.edge_len_m[k] = seen[k]->len;
      } else {
        m.edge_len_m[k] = 0.0;  // hidden: the corner cannot be extracted in this view
      }
    }
    out.push_back(m);
  }
  return out;
}

namespace {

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
};

struct Line {
  Eigen::Vector2d point, dir;  // ideal pixel coordinates, unit direction
  double residual = 0.0;
  int inliers = 0;
  double nearest_s = 0.0;      // the inlier nearest the corner
  double gradient = 0.0;
  double spread2 = 0.0;        // sum of the inliers' squared positions along the line, about `point`
};

/// Variance of a fitted line's offset (along its normal) at `q`, from the
/// inliers' scatter: sigma^2 (1/N + s^2 / sum s_i^2), with s along the line
/// from the inliers' centroid and sigma^2 the residual variance (N - 2 dof).
double offset_variance(const Line& l, const Eigen::Vector2d& q) {
  const double n = l.inliers;
  const double sigma2 = l.residual * l.residual * n / std::max(1.0, n - 2.0);
  const double s = l.dir.dot(q - l.point);
  return sigma2 * (1.0 / n + s * s / std::max(l.spread2, 1e-9));
}

/// Total least squares line through points, with two passes of robust
/// (median-based) outlier rejection.
constexpr double kMinInlierPx = 0.10, kInlierMads = 2.5;  // the robust fit's inlier band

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
      for (size_t j = 0; j < m; ++j) r[j] = std::abs(nx * (sx[j] - px) + ny * (sy[j] - py));
      std::nth_element(r, r + m / 2, r + m);
      if (r[m / 2] < best) best = r[m / 2], bp = pts[i].q, bn = Eigen::Vector2d(nx, ny);
    }
  }
  if (!std::isfinite(best)) return use;
  const double thr = std::max(kMinInlierPx, kInlierMads * 1.4826 * best);
  for (size_t j = 0; j < n; ++j) use[j] = std::abs(bn.dot(pts[j].q - bp)) <= thr;
  return use;
}

std::optional<Line> fit_line(const std::vector<EdgePoint>& pts, int min_points, bool robust_start = true) {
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
  double ss = 0.0, g = 0.0;
  line.nearest_s = std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < pts.size(); ++i) {
    if (!use[i]) continue;
    const double d = nrm.dot(pts[i].q - line.point);
    ss += d * d;
    g += pts[i].gradient;
    ++line.inliers;
    line.nearest_s = std::min(line.nearest_s, pts[i].s);
    const double along = line.dir.dot(pts[i].q - line.point);
    line.spread2 += along * along;
  }
  if (line.inliers < min_points) return std::nullopt;
  line.residual = std::sqrt(ss / line.inliers);
  line.gradient = g / line.inliers;
  return line;
}

/// Candidate edge points on scan lines across an edge leaving `centre` in
/// direction d (image): on each line, every local maximum of the gradient
/// magnitude above min_gradient within [lo(s), hi(s)] of the line's offset
/// (pixels across the edge, positive along n = perp(d)), each located by the
/// centroid of the gradient magnitude about it. `line` tags each point with
/// its scan line.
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

template <typename Window>
std::vector<Peak> scan_edge(const cv::Mat& img, const CameraModel& cam, const Eigen::Vector2d& centre,
                            const Eigen::Vector2d& d, const ScanPattern& pattern,
                            const CornerOptions& o, double kStep, Window window, int* scanned,
                            double flank_inner = kFlankInnerPx) {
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
/// pixel grid). False when the fit leaves [c0 - 1, c0 + 1] or the width is
/// implausible.
bool fit_step(const float* prof, int k0, int k1, double c0, double w0, double* c_out, double* w_out) {
  static const NormalTable table;
  constexpr int kMaxRun = 32;
  const int m = k1 - k0 + 1;
  if (m < 6 || m > kMaxRun) return false;
  double c = c0, w = w0;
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
    double cc = 0, cw = 0, ww = 0, rc = 0, rw = 0;
    for (int j = 0; j < m; ++j) {
      const double pc = jc[j] - ac - bc * E[j], pw = jw[j] - aw - bw * E[j];
      const double r = prof[k0 + j] - (A + H * E[j]);
      cc += pc * pc, cw += pc * pw, ww += pw * pw, rc += pc * r, rw += pw * r;
    }
    const double dd = cc * ww - cw * cw;
    if (!(dd > 1e-12 * (cc * ww + 1e-30))) return false;
    const double dc = (ww * rc - cw * rw) / dd, dw = (cc * rw - cw * rc) / dd;
    c += dc;
    w += dw;
    if (!(std::abs(c - c0) <= 1.0 && w > 0.25 && w < 6.0)) return false;
    if (std::abs(dc) < 1e-2 && std::abs(dw) < 5e-2) break;  // Gauss-Newton: the next step would be ~1e-4
  }
  *c_out = c;
  *w_out = w;
  return true;
}

/// The fine pass along an edge leaving `centre` in direction d (distorted
/// px, unit): like scan_edge, but each scan line is the raw pixel column
/// (an edge within 45 deg of the rows) or row nearest the scan position, so
/// that no interpolation mixes pixels, and each edge crossing is located by
/// fit_step. Window and flank limits are offsets across the edge (t along
/// n = perp(d)), converted to the run. A pixel run met twice is used once.
template <typename Window>
std::vector<Peak> scan_runs(const cv::Mat& img, const CameraModel& cam, const Eigen::Vector2d& centre,
                            const Eigen::Vector2d& d, const ScanPattern& pattern, const CornerOptions& o,
                            Window window, int* scanned, double flank_inner) {
  const bool columns = std::abs(d.x()) >= std::abs(d.y());
  const Eigen::Vector2d n(-d.y(), d.x());
  // Offset across the edge per pixel along the run, signed; its magnitude
  // is the cosine between the run and the edge normal (>= 0.707).
  const double sn = columns ? n.y() : n.x(), cn = std::abs(sn);
  const double flank_outer = flank_inner + kFlankSpanPx;
  // The fit spans the blurred step and its flat shoulders: +-3.5 px across the edge.
  const int half_fit = std::max(3, int(std::lround(3.5 / cn)));
  const int f0 = int(std::ceil(flank_inner / cn)), f1 = std::max(f0, int(std::floor(flank_outer / cn)));
  const int reach = std::max(f1, half_fit) + 1;
  std::vector<Peak> peaks;
  std::vector<float> prof, grad;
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
      bool clean = true;
      for (int j = f0; j <= f1 && clean; ++j)
        clean = (i - j < 1 || grad[size_t(i - j)] < o.max_flank_ratio * g) &&
                (i + j > ns - 2 || grad[size_t(i + j)] < o.max_flank_ratio * g);
      if (clean) cands.push_back(i);
    }
    int best = -1;
    for (int i : cands) {
      bool isolated = true;
      for (int j : cands)
        isolated = isolated && (j == i || std::abs(j - i) * cn > 3.0 || grad[size_t(j)] < 0.3f * grad[size_t(i)]);
      if (isolated && (best < 0 || grad[size_t(i)] > grad[size_t(best)])) best = i;
    }
    if (best < 0) continue;
    const int i = best;
    const float g = grad[size_t(i)];
    // Start: the parabola through the gradient peak.
    const double gm = grad[size_t(i - 1)], gp = grad[size_t(i + 1)], den = gm - 2.0 * g + gp;
    const double c0 = i + (den < 0.0 ? 0.5 * (gm - gp) / den : 0.0);
    const int k0 = std::max(0, i - half_fit), k1 = std::min(ns - 1, i + half_fit);
    double c, w;
    if (!fit_step(prof.data(), k0, k1, c0, 0.8 / cn, &c, &w)) continue;
    const double tau_c = k_first + c - p_run;
    const Eigen::Vector2d q = p + tau_c * (columns ? Eigen::Vector2d::UnitY() : Eigen::Vector2d::UnitX());
    peaks.push_back({line, {s + lambda, to_ideal(cam, q), double(g) / cn}, tau_c * sn, w * cn});
  }
  return peaks;
}

/// The strongest peak of each scan line (peaks ordered by scan line).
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

/// Where the flanks of a clean step begin: beyond the blur, scaled with the
/// edge's typical profile width over the coarse peaks (a blurrier camera, a
/// wider clean zone), at least kFlankInnerPx.
double clean_flank_inner(const std::vector<Peak>& coarse) {
  if (coarse.empty()) return kFlankInnerPx;
  std::vector<double> widths;
  widths.reserve(coarse.size());
  for (const Peak& p : coarse) widths.push_back(p.width);
  std::nth_element(widths.begin(), widths.begin() + long(widths.size() / 2), widths.end());
  return std::max(kFlankInnerPx, kFlankWidths * widths[widths.size() / 2]);
}

/// The straight edge among the peaks: RANSAC over pairs of peaks on
/// different scan lines, hypotheses within max_turn of the predicted
/// direction, at most one inlier per scan line; then the peak nearest the
/// best line on each scan line, for the least-squares fit.
std::vector<EdgePoint> straight_edge(const std::vector<Peak>& peaks, const Eigen::Vector2d& predicted_dir,
                                     double tolerance_px, double max_turn_rad) {
  std::vector<EdgePoint> out;
  if (peaks.size() < 2) return out;
  std::mt19937 rng(12345);  // fixed: extraction is deterministic
  std::uniform_int_distribution<size_t> pick(0, peaks.size() - 1);
  const double cos_max = std::cos(max_turn_rad);
  int best_count = 0;
  double best_spread = 0.0;
  Eigen::Vector2d best_p = Eigen::Vector2d::Zero(), best_n = Eigen::Vector2d::Zero();
  std::vector<double> line_best;
  for (int it = 0; it < 80; ++it) {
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
                double radius, const CornerOptions& o) {
  Attempt at;
  at.q.search_radius_px = radius;
  const double cosang = std::clamp(dir[0].dot(dir[1]), -1.0, 1.0);
  const double tanang = std::tan(std::acos(std::abs(cosang)));
  const double half = radius + 3.0;  // first pass: scan half-width
  Line lines[2];
  for (int k = 0; k < 2; ++k) {
    const Eigen::Vector2d d = dir[k], n(-d.y(), d.x());
    const Eigen::Vector2d other = dir[1 - k];
    // The other edge crosses this edge's scan lines on its side when the angle is acute.
    const double other_side = other.dot(n) >= 0 ? 1.0 : -1.0;
    const bool acute = other.dot(d) > 0.0;
    const double far = std::min(o.far_px, len_px[k] - 2.0);
    // At an acute corner the other edge runs close beside this one: scan only
    // where it is at least 3.5 px away, outside the blur and centroid window.
    double near = acute ? std::max(o.near_px, 3.5 / std::max(tanang, 1e-3)) : o.near_px;
    // Likewise the third box edge, where it leaves the corner at a small
    // angle to this one: its step must stay outside the profile's flanks.
    if (side && side->dot(d) > 0.0) {
      const double t = std::tan(std::acos(std::min(1.0, side->dot(d))));
      const double clear = (kFlankInnerPx + kFlankSpanPx + 0.5) / std::max(t, 1e-3);
      if (clear < 0.5 * (std::min(o.far_px, len_px[k] - 2.0))) near = std::max(near, clear);
    }
    // The intersection amplifies an edge's error by 1/sin(angle): scan
    // proportionally more lines where the edges meet at a small angle.
    const double step = o.step_px * std::max(0.35, std::sqrt(1.0 - cosang * cosang));
    auto wide = [&](double s, double* lo, double* hi) {
      const double limit = acute ? s * tanang - 2.5 : std::numeric_limits<double>::infinity();
      *lo = other_side < 0 ? std::max(-half, -limit) : -half;
      *hi = other_side > 0 ? std::min(half, limit) : half;
    };
    int scanned = 0;
    // Every other scan line is enough for the RANSAC hypothesis.
    const std::vector<Peak> coarse =
        scan_edge(img, cam, centre, d, ScanPattern{near, std::min(far, near + kCoarseSpanPx), 2.0 * step}, o, 1.0,
                  wide, &scanned);
    const ScanPattern fine{near, far, step, o.middle_step_factor};
    std::vector<EdgePoint> pts = straight_edge(coarse, d, 0.6, 10.0 * M_PI / 180.0);
    const double flank_inner = clean_flank_inner(coarse);
    // Second pass: the strongest peak within +-1.5 px of the RANSAC line on
    // each scan line, for the robust least-squares fit below.
    if (const auto first = fit_line(pts, 2, false)) {
      const Eigen::Vector2d nn(-first->dir.y(), first->dir.x());
      const double sgn = nn.dot(n) >= 0 ? 1.0 : -1.0, cosn = std::max(0.2, std::abs(nn.dot(n)));
      const Eigen::Vector2d m = to_ideal(cam, centre);
      auto narrow = [&](double s, double* lo, double* hi) {
        // Offset across the edge, at distance s along it, of the first line.
        const double off = sgn * nn.dot(first->point - (m + s * d)) / cosn;
        double wlo, whi;
        wide(s, &wlo, &whi);
        *lo = std::max(wlo, off - 1.5);
        *hi = std::min(whi, off + 1.5);
      };
      scanned = 0;
      const std::vector<Peak> close =
          o.step_fit ? scan_runs(img, cam, centre, d, fine, o, narrow, &scanned, flank_inner)
               : scan_edge(img, cam, centre, d, fine, o, 0.5, narrow, &scanned, flank_inner);
      pts = strongest_per_line(close);
    }
    at.q.scanned[k] = scanned;
    int in_image = 0;  // scan lines fully inside the image
    for (double s = near; s <= far; s = fine.next(s)) {
      const Eigen::Vector2d b = centre + s * d;
      in_image += cam.in_image(b + (half + 3.0) * n) && cam.in_image(b - (half + 3.0) * n);
    }
    const auto line = fit_line(pts, o.min_edge_points);
    if (!line) {
      at.reason = "edge " + std::to_string(k) + ": too few edge points";
      return at;
    }
    lines[k] = *line;
    at.q.residual_px[k] = line->residual;
    at.q.inliers[k] = line->inliers;
    if (line->residual > o.max_residual_px) {
      at.reason = "edge " + std::to_string(k) + ": not straight (residual " + std::to_string(line->residual) + " px)";
      return at;
    }
    if (line->nearest_s > near + o.support_px - o.near_px) {
      at.reason = "edge " + std::to_string(k) + ": does not reach the corner";
      return at;
    }
    if (line->inliers < o.min_coverage * in_image) {
      at.reason = "edge " + std::to_string(k) + ": broken (" + std::to_string(line->inliers) + " of " +
                  std::to_string(in_image) + " scan lines)";
      return at;
    }
    if (std::abs(line->dir.dot(d)) < std::cos(o.max_turn_deg * M_PI / 180.0)) {
      at.reason = "edge " + std::to_string(k) + ": not in the predicted direction";
      return at;
    }
  }
  for (int k = 0; k < 2; ++k) {
    at.q.edge_point[k] = lines[k].point;
    at.q.edge_dir[k] = lines[k].dir;
  }
  at.q.angle_deg = std::acos(std::min(1.0, std::abs(lines[0].dir.dot(lines[1].dir)))) * 180.0 / M_PI;
  at.q.gradient = 0.5 * (lines[0].gradient + lines[1].gradient);
  if (at.q.angle_deg < o.min_angle_deg) {
    at.reason = "edges too close to parallel";
    return at;
  }
  // Intersection in ideal coordinates: p0 + a d0 = p1 + b d1.
  Eigen::Matrix2d A;
  A << lines[0].dir, -lines[1].dir;
  const Eigen::Vector2d ab = A.partialPivLu().solve(lines[1].point - lines[0].point);
  const Eigen::Vector2d corner_ideal = lines[0].point + ab(0) * lines[0].dir;
  const auto px = from_ideal(cam, corner_ideal);
  if (!px || !cam.in_image(*px)) {
    at.reason = "intersection outside the image";
    return at;
  }
  // Covariance of the intersection: the edges' offset errors e_k along their
  // normals n_k move it by N^-1 e, N = [n_0^T; n_1^T]. (Ideal and distorted
  // pixels differ by well under 1% in scale here; the ideal figure is kept.)
  {
    Eigen::Matrix2d N;
    N << -lines[0].dir.y(), lines[0].dir.x(), -lines[1].dir.y(), lines[1].dir.x();
    const Eigen::Matrix2d Ni = N.inverse();
    const Eigen::Vector2d v(offset_variance(lines[0], corner_ideal), offset_variance(lines[1], corner_ideal));
    at.q.covariance_px2 = Ni * v.asDiagonal() * Ni.transpose();
    at.q.std_px = std::sqrt(Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d>(at.q.covariance_px2).eigenvalues()(1));
    if (!(at.q.std_px <= o.max_std_px)) {
      at.reason = "too uncertain (std " + std::to_string(at.q.std_px) + " px)";
      return at;
    }
  }
  at.q.offset_px = (*px - centre).norm();
  if (at.q.offset_px > radius + 2.0) {
    at.reason = "intersection outside the search region";
    return at;
  }
  at.ok = true;
  at.px = *px;
  return at;
}

/// The side edge of a found corner (distorted pixel `corner`), predicted to
/// leave it in image direction `side_dir` (distorted px, unit) for
/// `len_px`: scanned from where the two contact-plane edges `edge_dir` are
/// out of reach of the scan window and its flanks, up to side_far_px or the
/// edge's end; coarse pass about the predicted line, RANSAC, then a fine pass
/// within +-1.5 px of the first line, and a robust line fit in ideal pixels.
/// Reported visible only with enough inliers, straight, unbroken, reaching
/// back towards the corner and in the predicted direction.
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
  const std::vector<Peak> coarse =
      scan_edge(img, cam, corner, d, ScanPattern{near, far, 2.0 * o.side_step_px}, o, 1.0, wide, &scanned);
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

void check_image(const cv::Mat& gray) {
  if (gray.empty()) throw std::invalid_argument("corners: empty image");
  if (gray.type() != CV_8UC1) throw std::invalid_argument("corners: expected an 8-bit grey image");
}

/// Predicted image directions and lengths of a model's edges.
bool predict(const CameraModel& cam, const CornerModel& m, const Eigen::Isometry3d& T, Eigen::Vector2d* c,
             Eigen::Vector2d dir[2], double len_px[2], std::optional<Eigen::Vector2d>* side,
             double* side_len_px = nullptr) {
  const auto p = project(cam, T * m.in_gripper);
  if (!p) return false;
  *c = *p;
  side->reset();
  if (m.has_side) {
    const auto q = project(cam, T * (m.in_gripper + 0.003 * m.side_dir));
    if (q && (*q - *p).norm() > 1e-6) *side = (*q - *p).normalized();
    if (side_len_px) {
      // Image length of the whole edge (its far end may be behind the camera: then long).
      const auto e = project(cam, T * (m.in_gripper + m.side_len_m * m.side_dir));
      *side_len_px = e ? (*e - *p).norm() : std::numeric_limits<double>::infinity();
    }
  }
  for (int k = 0; k < 2; ++k) {
    if (!(m.edge_len_m[k] > 0.0)) return false;
    const double step = std::min(m.edge_len_m[k], 0.005);
    const auto q = project(cam, T * (m.in_gripper + step * m.edge_dir[k]));
    if (!q) return false;
    const Eigen::Vector2d d = *q - *p;
    if (d.norm() < 1e-6) return false;
    dir[k] = d.normalized();
    len_px[k] = d.norm() * m.edge_len_m[k] / step;
  }
  return true;
}

std::vector<Eigen::Vector2d> candidates(const cv::Mat& img, const Eigen::Vector2d& around, double radius,
                                        int max_count) {
  const int x0 = std::max(0, int(around.x() - radius)), y0 = std::max(0, int(around.y() - radius));
  const int x1 = std::min(img.cols, int(around.x() + radius) + 1), y1 = std::min(img.rows, int(around.y() + radius) + 1);
  std::vector<Eigen::Vector2d> out;
  if (x1 - x0 < 8 || y1 - y0 < 8) return out;
  std::vector<cv::Point2f> pts;
  cv::goodFeaturesToTrack(img(cv::Rect(x0, y0, x1 - x0, y1 - y0)), pts, max_count, 0.02, 4.0, cv::noArray(), 5);
  for (const auto& p : pts) out.emplace_back(p.x + x0, p.y + y0);
  std::sort(out.begin(), out.end(), [&](const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
    return (a - around).squaredNorm() < (b - around).squaredNorm();
  });
  return out;
}

CornerObservation observe(const cv::Mat& img, const CameraModel& cam, const CornerModel& m,
                          const Eigen::Isometry3d& T, const CornerOptions& o) {
  CornerObservation obs;
  obs.name = m.name;
  obs.side.reason = "the corner is not found";
  Eigen::Vector2d c, dir[2];
  double len[2], side_len = 0.0;
  std::optional<Eigen::Vector2d> side;
  if (!predict(cam, m, T, &c, dir, len, &side, &side_len)) {
    obs.reason = "not observable from the predicted pose (edges hidden or behind the camera)";
    return obs;
  }
  Attempt best = attempt(img, cam, c, dir, len, side, o.search_radius_px, o);
  for (size_t w = 0; !best.ok && w < o.widen_px.size(); ++w) {
    for (const Eigen::Vector2d& cand : candidates(img, c, o.widen_px[w], 16)) {
      const Attempt a = attempt(img, cam, cand, dir, len, side, o.search_radius_px, o);
      if (a.ok && (!best.ok || a.q.residual_px[0] + a.q.residual_px[1] < best.q.residual_px[0] + best.q.residual_px[1]))
        best = a;
    }
    if (best.ok) best.q.search_radius_px = o.widen_px[w];
  }
  obs.quality = best.q;
  if (!best.ok) {
    obs.reason = best.reason;
    return obs;
  }
  obs.visible = true;
  obs.px = best.px;
  obs.quality.offset_px = (best.px - c).norm();
  // The box edge that leaves the contact plane: the third edge (has_side),
  // measured from near the corner; or one of the corner's own two edges
  // (outer and back corners), measured beyond the part the corner used
  // (far_px), so that the line and the corner rest on different pixels.
  int own = -1;
  for (int k = 0; k < 2; ++k)
    if (std::abs(m.edge_dir[k].z()) > 0.5) own = k;
  if (!o.side_edges) {
    obs.side.reason = "side edges off";
  } else if (m.has_side && side) {
    obs.side = measure_side(img, cam, best.px, *side, side_len, dir, 0.0, o);
    obs.side.dir_in_gripper = m.side_dir;
  } else if (own >= 0) {
    obs.side = measure_side(img, cam, best.px, dir[own], len[own], dir, o.far_px + o.step_px, o);
    obs.side.dir_in_gripper = m.edge_dir[own];
  } else {
    obs.side.reason = "no side edge in view";
  }
  return obs;
}

/// Rejects, one at a time, the corner a single pose explains worst while it
/// is off by more than max_px, as long as at least 5 remain to judge by.
void gate_by_pose(const CameraModel& cam, const std::vector<CornerModel>& models, const Eigen::Isometry3d& predicted,
                  double max_px, std::vector<CornerObservation>* obs) {
  for (;;) {
    std::vector<Eigen::Vector3d> ref;
    std::vector<Eigen::Vector2d> px;
    std::vector<size_t> idx;
    for (size_t i = 0; i < obs->size(); ++i) {
      if (!(*obs)[i].visible) continue;
      ref.push_back(predicted * models[i].in_gripper);
      px.push_back((*obs)[i].px);
      idx.push_back(i);
    }
    if (ref.size() < 5) return;
    const MotionEstimate e = refine_motion(cam, ref, px);
    if (!e.ok()) return;
    size_t worst = 0;
    double worst_err = -1.0;
    for (size_t k = 0; k < ref.size(); ++k) {
      const auto p = project(cam, e.cam_new_from_cam * ref[k]);
      const double err = p ? (*p - px[k]).norm() : std::numeric_limits<double>::infinity();
      if (err > worst_err) worst_err = err, worst = k;
    }
    if (worst_err <= max_px) return;
    CornerObservation& bad = (*obs)[idx[worst]];
    bad.visible = false;
    bad.reason = "inconsistent with the other corners (" + std::to_string(worst_err) + " px from their pose)";
  }
}

}  // namespace

std::vector<CornerObservation> extract_corners(const cv::Mat& gray, const CameraModel& cam,
                                               const std::vector<CornerModel>& models,
                                               const Eigen::Isometry3d& cam_from_gripper,
                                               const CornerOptions& options) {
  check_image(gray);
  std::vector<CornerObservation> out;
  out.reserve(models.size());
  for (const CornerModel& m : models) out.push_back(observe(gray, cam, m, cam_from_gripper, options));
  if (options.max_pose_residual_px > 0.0) gate_by_pose(cam, models, cam_from_gripper, options.max_pose_residual_px, &out);
  return out;
}

std::vector<CornerObservation> acquire_corners(const cv::Mat& gray, const CameraModel& cam,
                                               const std::vector<CornerModel>& models,
                                               const Eigen::Isometry3d& nominal, const CornerOptions& options) {
  check_image(gray);
  // Corner candidates all over the image; a low quality level, since the
  // crisp corners of an object can dwarf the fingertips' response.
  std::vector<cv::Point2f> raw;
  cv::goodFeaturesToTrack(gray, raw, 600, 0.002, 4.0, cv::noArray(), 5);
  // Each model corner: its best few candidates whose edges fit in the nominal directions.
  struct Pick {
    Eigen::Vector2d px;
    double score;
  };
  std::vector<std::vector<Pick>> picks(models.size());
  for (size_t mi = 0; mi < models.size(); ++mi) {
    Eigen::Vector2d c, dir[2];
    double len[2];
    std::optional<Eigen::Vector2d> side;
    if (!predict(cam, models[mi], nominal, &c, dir, len, &side)) continue;
    for (const cv::Point2f& p : raw) {
      const Attempt a = attempt(gray, cam, Eigen::Vector2d(p.x, p.y), dir, len, side, 3.0, options);
      if (a.ok)
        picks[mi].push_back({a.px, (a.q.residual_px[0] + a.q.residual_px[1]) /
                                       std::sqrt(double(a.q.inliers[0] + a.q.inliers[1]))});
    }
    std::sort(picks[mi].begin(), picks[mi].end(), [](const Pick& x, const Pick& y) { return x.score < y.score; });
    // Candidates a few pixels apart that converged on the same corner count once.
    std::vector<Pick> distinct;
    for (const Pick& pk : picks[mi]) {
      bool dup = false;
      for (const Pick& q : distinct) dup |= (q.px - pk.px).norm() < 1.0;
      if (!dup && distinct.size() < 3) distinct.push_back(pk);
    }
    picks[mi] = distinct;
  }
  // The combination (one pick or none per corner, at least 4) that one camera
  // pose explains best, within 1 px.
  std::vector<size_t> have;
  for (size_t mi = 0; mi < models.size(); ++mi)
    if (!picks[mi].empty()) have.push_back(mi);
  std::optional<Eigen::Isometry3d> pose;
  double best_rms = 1.0;
  size_t best_n = 0;
  if (have.size() >= 4) {
    std::vector<size_t> choice(have.size(), 0);  // 0 = unused, k = pick k-1
    for (;;) {
      std::vector<Eigen::Vector3d> ref;
      std::vector<Eigen::Vector2d> obs;
      for (size_t i = 0; i < have.size(); ++i) {
        if (choice[i] == 0) continue;
        ref.push_back(nominal * models[have[i]].in_gripper);
        obs.push_back(picks[have[i]][choice[i] - 1].px);
      }
      if (ref.size() >= 4 && ref.size() >= best_n) {
        const MotionEstimate e = refine_motion(cam, ref, obs);
        if (e.ok() && (ref.size() > best_n || e.residual_rms_px < best_rms) && e.residual_rms_px < 1.0) {
          double worst = 0.0;
          for (size_t i = 0; i < ref.size(); ++i) {
            const auto px = project(cam, e.cam_new_from_cam * ref[i]);
            worst = std::max(worst, px ? (*px - obs[i]).norm() : 1e9);
          }
          if (worst <= 1.0) {
            best_n = ref.size();
            best_rms = e.residual_rms_px;
            pose = e.cam_new_from_cam * nominal;
          }
        }
      }
      size_t i = 0;  // next combination
      while (i < have.size() && ++choice[i] > picks[have[i]].size()) choice[i++] = 0;
      if (i == have.size()) break;
    }
  }
  if (!pose) {
    std::vector<CornerObservation> none;
    for (const CornerModel& m : models) {
      CornerObservation o;
      o.name = m.name;
      o.reason = "acquisition: no consistent set of at least 4 fingertip corners";
      none.push_back(o);
    }
    return none;
  }
  // With the pose found, extract every corner as in tracking.
  return extract_corners(gray, cam, models, *pose, options);
}

}  // namespace selfview::detect

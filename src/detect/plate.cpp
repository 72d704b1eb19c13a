// Calibration plate detection (see plate.h).
//
// Circles, in four stages:
//  1. candidates: dark connected components of a lightly smoothed image,
//     dark against the local mean (a window of a quarter of the image's
//     shorter side), so uneven light and shadows move the threshold with the
//     board; kept when clear of the image border and elliptical (their
//     pixels agree with the ellipse of their second moments). A component
//     that is not, a disc with a printed mark touching it, is opened with a
//     round kernel of a third of its radius (thin strokes go) and tried again;
//  2. lattice: grown from a seed with two opposite pairs of neighbours, one
//     step at a time along the two lattice directions, then checked and
//     completed with a homography from the plate; of the lattices from a few
//     seeds the one with most members and fewest holes wins;
//  3. sub-pixel centres: coverage-weighted centroids, with a linear board
//     level fitted on the plain board of a ring around each disc (its local
//     background, without the marks in it) and a robust disc level; ink
//     beside the disc (printed marks) and the image border are masked
//     point-symmetrically, so such a disc is measured on its clean part; a
//     disc that a mark touches (its blur reaches the rim) is measured on the
//     clean arcs of its rim instead, a blurred step fitted along rays and an
//     ellipse through them, of the shape the plate's homography gives it
//     there when the arcs leave a wide gap; a disc next to anything else is
//     left out, and so is a plain disc whose coverage is not a blurred
//     ellipse (its moments' area against its sum); a plain disc's centroid
//     is then taken again over its rim band alone, the interior and the
//     board beyond it as exact (rim_band_centroid: their pixels' noise says
//     nothing about where the disc is);
//  4. perspective bias: a centroid is the centre of the imaged disc (an
//     ellipse, further bent by the lens), not the projected disc centre; the
//     offset predicted from the fitted homography is subtracted.
// Then every centre must lie on the plate's robust homography, or on it plus
// a smooth (cubic) residual field of all discs (a sheet that is not flat).
// Every place of the lattice's index box in the image that holds no point is
// reported with the reason it was left out.
// The homography maps plate metres to undistorted normalised coordinates
// when the camera is known, else to pixels.
#include "selfview/detect/plate.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <cstdio>
#include <map>
#include <sstream>
#include <stdexcept>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

namespace selfview::detect {

// --- pattern spec --------------------------------------------------------------

namespace {

std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> parts;
  std::string part;
  std::istringstream in(s);
  while (std::getline(in, part, sep)) parts.push_back(part);
  if (!s.empty() && s.back() == sep) parts.emplace_back();
  return parts;
}

/// A whole-string decimal integer; nothing else accepted.
bool parse_int(const std::string& s, int* out) {
  if (s.empty() || s.size() > 6 ||
      !std::all_of(s.begin(), s.end(), [](char c) { return c >= '0' && c <= '9'; }))
    return false;
  *out = std::stoi(s);
  return true;
}

/// A whole-string finite floating-point number.
bool parse_double(const std::string& s, double* out) {
  if (s.empty() || std::isspace(static_cast<unsigned char>(s.front()))) return false;
  try {
    size_t used = 0;
    *out = std::stod(s, &used);
    return used == s.size() && std::isfinite(*out);
  } catch (const std::exception&) {
    return false;
  }
}

/// Throws std::invalid_argument when the pattern is not one parse() accepts.
void validate(const PlatePattern& p) {
  auto bad = [](const std::string& what) { throw std::invalid_argument("plate pattern: " + what); };
  const bool board = p.kind == PlatePattern::Kind::kChessboard;
  const int min_size = board ? 3 : 2;  // findChessboardCorners needs more than 2 corners a side
  if (p.cols < min_size || p.rows < min_size)
    bad("size " + std::to_string(p.cols) + "x" + std::to_string(p.rows) + " must be at least " +
        std::to_string(min_size) + " each way");
  if (!(std::isfinite(p.pitch_m) && p.pitch_m > 0.0))
    bad(std::string(board ? "square" : "pitch") + " must be positive, got " + std::to_string(p.pitch_m));
  if (!(std::isfinite(p.disc_diameter_m) && p.disc_diameter_m >= 0.0 && p.disc_diameter_m < p.pitch_m))
    bad("disc diameter must be in [0, pitch), got " + std::to_string(p.disc_diameter_m));
  if (board && p.disc_diameter_m != 0.0) bad("a chessboard has no disc diameter");
}

}  // namespace

PlatePattern PlatePattern::parse(const std::string& spec) {
  auto bad = [&](const std::string& what) {
    throw std::invalid_argument("plate pattern \"" + spec + "\": " + what);
  };
  const std::vector<std::string> parts = split(spec, ':');
  PlatePattern p;
  if (parts.empty() || (parts[0] != "circles" && parts[0] != "chessboard"))
    bad("kind \"" + (parts.empty() ? std::string() : parts[0]) + "\" is not circles or chessboard");
  p.kind = parts[0] == "circles" ? Kind::kCircles : Kind::kChessboard;
  const size_t max_parts = p.kind == Kind::kCircles ? 4 : 3;
  if (parts.size() < 3 || parts.size() > max_parts)
    bad(p.kind == Kind::kCircles ? "expected circles:COLSxROWS:PITCH[:DIAMETER]"
                                 : "expected chessboard:COLSxROWS:SQUARE");
  const std::vector<std::string> size = split(parts[1], 'x');
  if (size.size() != 2 || !parse_int(size[0], &p.cols) || !parse_int(size[1], &p.rows))
    bad("size \"" + parts[1] + "\" is not COLSxROWS");
  if (!parse_double(parts[2], &p.pitch_m) || p.pitch_m <= 0.0)
    bad(std::string(p.kind == Kind::kCircles ? "pitch" : "square") + " \"" + parts[2] +
        "\" is not a positive length in metres");
  if (parts.size() == 4 && (!parse_double(parts[3], &p.disc_diameter_m) || p.disc_diameter_m <= 0.0 ||
                            p.disc_diameter_m >= p.pitch_m))
    bad("diameter \"" + parts[3] + "\" is not a length in metres between 0 and the pitch");
  try {
    validate(p);
  } catch (const std::invalid_argument& e) {
    bad(e.what());
  }
  return p;
}

namespace {

// --- geometry helpers -----------------------------------------------------------

using Index = std::array<int, 2>;  ///< lattice (i, j)

double cross2(const Eigen::Vector2d& a, const Eigen::Vector2d& b) { return a.x() * b.y() - a.y() * b.x(); }

/// The homography H applied to a point.
Eigen::Vector2d apply(const Eigen::Matrix3d& H, const Eigen::Vector2d& x) {
  const Eigen::Vector3d y = H * x.homogeneous();
  return y.head<2>() / y.z();
}

/// Where the homography lives: plate metres -> undistorted normalised
/// coordinates when the camera is known, else -> pixels.
class FitSpace {
 public:
  explicit FitSpace(const CameraModel* camera) : cam_(camera) {}

  Eigen::Vector2d from_pixel(const Eigen::Vector2d& px) const {
    return cam_ ? undistort_normalised(cam_->kdu, pixel_to_normalised(*cam_, px)) : px;
  }
  std::optional<Eigen::Vector2d> to_pixel(const Eigen::Vector2d& x) const {
    if (!cam_) return x;
    const auto xd = distort_normalised(cam_->kdu, x);
    if (!xd) return std::nullopt;
    return normalised_to_pixel(*cam_, *xd);
  }
  /// Pixels per unit of the fit space (for tolerances).
  double pixels_per_unit() const { return cam_ ? 0.5 * (cam_->fx + cam_->fy) : 1.0; }

  /// Offset (centroid of the imaged disc - projected disc centre) in pixels of
  /// the disc of radius `r` centred at plate point `X`, for the homography H.
  /// In the fit space the disc's image is the ellipse of the conic
  /// C = H^-T diag(1, 1, -r^2) H^-1 (H taken about X), centre -A^-1 b. With
  /// lens distortion the imaged region is that ellipse bent by the distortion;
  /// its area centroid is integrated over the ellipse (Gauss rule, exact to
  /// far beyond the distortion's curvature over one disc).
  std::optional<Eigen::Vector2d> centroid_offset(const Eigen::Matrix3d& H, const Eigen::Vector2d& X,
                                                 double r) const {
    Eigen::Matrix3d T = Eigen::Matrix3d::Identity();
    T.topRightCorner<2, 1>() = X;
    const Eigen::Matrix3d Hx = H * T;  // disc-centred plate coordinates -> fit space
    const Eigen::Matrix3d Hinv = Hx.inverse();
    const Eigen::Matrix3d C = Hinv.transpose() * Eigen::Vector3d(1.0, 1.0, -r * r).asDiagonal() * Hinv;
    const Eigen::Matrix2d A = C.topLeftCorner<2, 2>();
    const Eigen::Vector2d b = C.topRightCorner<2, 1>();
    const Eigen::Vector2d e = -A.ldlt().solve(b);
    const double k = -b.dot(e) - C(2, 2);                                // (x - e)^T A (x - e) = k on the rim
    const Eigen::Matrix2d M = A / k;                                     // interior: (x - e)^T M (x - e) <= 1
    if (!(M.determinant() > 0.0 && M(0, 0) > 0.0)) return std::nullopt;  // not an ellipse in front
    const Eigen::Vector3d c0 = Hx.col(2);
    const Eigen::Vector2d x0 = c0.head<2>() / c0.z();
    if (!cam_) return Eigen::Vector2d(e - x0);
    const Eigen::Vector2d f(cam_->fx, cam_->fy);
    if (cam_->kdu == 0.0) return Eigen::Vector2d(f.cwiseProduct(e - x0));
    const auto x0d = distort_normalised(cam_->kdu, x0);
    if (!x0d) return std::nullopt;
    // x = e + L u over the unit disc u; polar rule: 3 Gauss nodes in s = rho^2, 8 angles.
    const Eigen::Matrix2d L = M.inverse().llt().matrixL();
    const double gs[3] = {0.5 - 0.5 * std::sqrt(0.6), 0.5, 0.5 + 0.5 * std::sqrt(0.6)};
    const double gw[3] = {5.0 / 18.0, 8.0 / 18.0, 5.0 / 18.0};
    Eigen::Vector2d sum = Eigen::Vector2d::Zero();
    double wsum = 0.0;
    for (int a = 0; a < 3; ++a)
      for (int t = 0; t < 8; ++t) {
        const double rho = std::sqrt(gs[a]), th = M_PI * (t + 0.5) / 4.0;
        const auto xd =
            distort_normalised(cam_->kdu, e + L * Eigen::Vector2d(rho * std::cos(th), rho * std::sin(th)));
        if (!xd) return std::nullopt;
        // Area element of the distorted image: 1 / det(d x_u / d x_d).
        const double r2 = xd->squaredNorm();
        const Eigen::Matrix2d dg =
            (1.0 + cam_->kdu * r2) * Eigen::Matrix2d::Identity() + 2.0 * cam_->kdu * (*xd) * xd->transpose();
        const double w = gw[a] / dg.determinant();
        sum += w * *xd;
        wsum += w;
      }
    return Eigen::Vector2d(f.cwiseProduct(sum / wsum - *x0d));
  }

 private:
  const CameraModel* cam_;
};

/// Plate -> image homography by least squares (LM-refined); with `threshold`
/// > 0 robustly (RANSAC at that reprojection error, then refined on the
/// inliers), `inlier` then flags the points within `threshold` of it.
/// nullopt when degenerate.
std::optional<Eigen::Matrix3d> fit_homography(const std::vector<Eigen::Vector2d>& plate,
                                              const std::vector<Eigen::Vector2d>& image,
                                              double threshold = 0.0, std::vector<bool>* inlier = nullptr) {
  if (plate.size() < 4) return std::nullopt;
  std::vector<cv::Point2d> src, dst;
  for (size_t k = 0; k < plate.size(); ++k) {
    src.emplace_back(plate[k].x(), plate[k].y());
    dst.emplace_back(image[k].x(), image[k].y());
  }
  const cv::Mat Hcv = threshold > 0.0
                          ? cv::findHomography(src, dst, cv::RANSAC, threshold, cv::noArray(), 2000, 0.999)
                          : cv::findHomography(src, dst, 0);
  if (Hcv.empty()) return std::nullopt;
  Eigen::Matrix3d H;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) H(r, c) = Hcv.at<double>(r, c);
  if (inlier) {
    inlier->resize(plate.size());
    for (size_t k = 0; k < plate.size(); ++k)
      (*inlier)[k] = (apply(H, plate[k]) - image[k]).norm() <= threshold;
  }
  return H;
}

// --- stage 1: disc candidates ---------------------------------------------------------

struct Blob {
  Eigen::Vector2d centre = Eigen::Vector2d::Zero();
  Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();  ///< second central moments of its pixels
  double area = 0.0;                              ///< pixels
  double semi_major = 0.0;                        ///< of its moment ellipse, pixels
};

/// The blob of a filled binary region (a CV_8U mask, ROI at `origin`) if it
/// is elliptical: its pixels agree with the ellipse of its second moments
/// (intersection over union), and it is at most 4:1.
std::optional<Blob> elliptical_blob(const cv::Mat& mask, const cv::Point& origin) {
  const cv::Moments m = cv::moments(mask, true);
  if (!(m.m00 > 0.0)) return std::nullopt;
  Blob b;
  b.area = m.m00;
  b.centre = {origin.x + m.m10 / m.m00, origin.y + m.m01 / m.m00};
  b.cov << m.mu20, m.mu11, m.mu11, m.mu02;
  b.cov /= m.m00;
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(b.cov);
  const double l0 = es.eigenvalues()(0), l1 = es.eigenvalues()(1);
  if (!(l0 > 0.0) || l1 > 16.0 * l0) return std::nullopt;  // a line, or longer than 4:1
  b.semi_major = 2.0 * std::sqrt(l1);
  const Eigen::Matrix2d inv = b.cov.inverse();
  int inside = 0, both = 0;
  for (int v = 0; v < mask.rows; ++v) {
    const std::uint8_t* row = mask.ptr<std::uint8_t>(v);
    for (int u = 0; u < mask.cols; ++u) {
      const Eigen::Vector2d d(origin.x + u - b.centre.x(), origin.y + v - b.centre.y());
      const bool in_ellipse = d.dot(inv * d) <= 4.0;
      inside += in_ellipse;
      both += in_ellipse && row[u];
    }
  }
  const double iou = double(both) / double(b.area + inside - both);
  if (iou < 0.92 - 1.0 / std::sqrt(b.area / M_PI)) return std::nullopt;  // rim pixels disagree by ~0.6 / radius
  return b;
}

/// A disc with printed marks or another dark thing touching it, as one
/// component of the dark mask: opened with a round kernel of a third of its
/// radius (thin strokes go, the disc stays), its largest remaining part if
/// that is elliptical.
std::optional<Blob> disc_without_strokes(const cv::Mat& component, const cv::Point& origin, double area) {
  const int k = std::max(3, 2 * int(std::lround(std::sqrt(area / M_PI) / 6.0)) + 1);
  cv::Mat opened, labels, stats, centroids;
  cv::morphologyEx(component, opened, cv::MORPH_OPEN, cv::getStructuringElement(cv::MORPH_ELLIPSE, {k, k}));
  const int n = cv::connectedComponentsWithStats(opened, labels, stats, centroids, 8, CV_32S);
  int best = 0;
  for (int i = 1; i < n; ++i)
    if (best == 0 || stats.at<int>(i, cv::CC_STAT_AREA) > stats.at<int>(best, cv::CC_STAT_AREA)) best = i;
  if (best == 0) return std::nullopt;
  // The opening rounds the disc's outline a little; its moments stay the disc's.
  return elliptical_blob(labels == best, origin);
}

/// Dark, elliptical connected components clear of the image border. Dark
/// is local: darker than 0.6 of the mean over a window of a quarter of the
/// image's shorter side (many disc pitches of a plate in view), so uneven
/// light, shadows and auto-exposure move the threshold with the board.
std::vector<Blob> find_dark_blobs(const cv::Mat& gray, int min_area, int max_area) {
  cv::Mat smooth, mean, level, dark, labels, stats, centroids;
  cv::GaussianBlur(gray, smooth, cv::Size(5, 5), 1.0);
  const int window = 2 * std::max(7, std::min(gray.cols, gray.rows) / 8) + 1;
  cv::blur(smooth, mean, cv::Size(window, window), cv::Point(-1, -1), cv::BORDER_REPLICATE);
  mean.convertTo(level, CV_8U, 0.6);
  cv::compare(smooth, level, dark, cv::CMP_LT);
  const int n = cv::connectedComponentsWithStats(dark, labels, stats, centroids, 8, CV_32S);
  // Second moments of every component, in one pass over the labels.
  std::vector<Eigen::Vector3d> m2(static_cast<size_t>(n), Eigen::Vector3d::Zero());
  for (int v = 0; v < labels.rows; ++v) {
    const int* l = labels.ptr<int>(v);
    for (int u = 0; u < labels.cols; ++u) {
      if (l[u] == 0) continue;
      const double du = u - centroids.at<double>(l[u], 0), dv = v - centroids.at<double>(l[u], 1);
      m2[size_t(l[u])] += Eigen::Vector3d(du * du, du * dv, dv * dv);
    }
  }
  std::vector<Blob> blobs;
  for (int k = 1; k < n; ++k) {
    const int x = stats.at<int>(k, cv::CC_STAT_LEFT), y = stats.at<int>(k, cv::CC_STAT_TOP);
    const int w = stats.at<int>(k, cv::CC_STAT_WIDTH), h = stats.at<int>(k, cv::CC_STAT_HEIGHT);
    const int area = stats.at<int>(k, cv::CC_STAT_AREA);
    if (area < min_area || area > max_area) continue;
    if (x < 1 || y < 1 || x + w > gray.cols - 1 || y + h > gray.rows - 1) continue;  // cut by the border
    Blob b;
    b.area = area;
    b.centre = {centroids.at<double>(k, 0), centroids.at<double>(k, 1)};
    const Eigen::Vector3d& m = m2[size_t(k)];
    b.cov << m(0), m(1), m(1), m(2);
    b.cov /= area;
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(b.cov);
    const double l0 = es.eigenvalues()(0), l1 = es.eigenvalues()(1);
    bool elliptical = l0 > 0.0 && l1 <= 16.0 * l0;  // not a line, not longer than 4:1
    b.semi_major = 2.0 * std::sqrt(std::max(l1, 0.0));
    // A filled ellipse of these moments has semi-axes 2 sqrt(lambda): compare
    // it pixel by pixel with the component (intersection over union).
    if (elliptical) {
      const Eigen::Matrix2d inv = b.cov.inverse();
      int inside = 0, both = 0;
      for (int v = y; v < y + h; ++v) {
        const int* l = labels.ptr<int>(v);
        for (int u = x; u < x + w; ++u) {
          const Eigen::Vector2d d(u - b.centre.x(), v - b.centre.y());
          const bool in_ellipse = d.dot(inv * d) <= 4.0;
          inside += in_ellipse;
          both += in_ellipse && l[u] == k;
        }
      }
      const double iou = double(both) / double(area + inside - both);
      const double radius = std::sqrt(area / M_PI);
      elliptical = iou >= 0.92 - 1.0 / radius;  // rim pixels disagree by about 0.6 / radius
    }
    if (elliptical) {
      blobs.push_back(b);
      continue;
    }
    // Not elliptical: perhaps a disc with a mark touching it.
    const cv::Rect box(x, y, w, h);
    if (const auto d = disc_without_strokes(labels(box) == k, box.tl(), area))
      if (d->area >= min_area) blobs.push_back(*d);
  }
  return blobs;
}

// --- stage 2: the lattice --------------------------------------------------------------

bool compatible_area(double a, double b) { return a < 2.0 * b && b < 2.0 * a; }

/// The free blob nearest to `at` within `radius` whose area is compatible with `area`, or -1.
int nearest_free(const std::vector<Blob>& blobs, const std::vector<char>& taken, const Eigen::Vector2d& at,
                 double radius, double area) {
  int best = -1;
  double best_d = radius;
  for (size_t k = 0; k < blobs.size(); ++k) {
    if (taken[k] || !compatible_area(blobs[k].area, area)) continue;
    const double d = (blobs[k].centre - at).norm();
    if (d < best_d) best_d = d, best = int(k);
  }
  return best;
}

/// The two lattice steps at blob `k`: the two shortest opposite pairs, in
/// distinct directions, among its 8 nearest compatible neighbours (an
/// 8-neighbourhood of the lattice, or fewer where blobs are missing; a
/// foreign blob nearby does not spoil it).
std::optional<std::array<Eigen::Vector2d, 2>> seed_steps(const std::vector<Blob>& blobs, size_t k) {
  std::vector<Eigen::Vector2d> near;
  for (size_t m = 0; m < blobs.size(); ++m)
    if (m != k && compatible_area(blobs[m].area, blobs[k].area))
      near.push_back(blobs[m].centre - blobs[k].centre);
  const size_t n = std::min<size_t>(8, near.size());
  std::partial_sort(
      near.begin(), near.begin() + long(n), near.end(),
      [](const Eigen::Vector2d& a, const Eigen::Vector2d& b) { return a.squaredNorm() < b.squaredNorm(); });
  std::vector<Eigen::Vector2d> steps;  // half the difference of each opposite pair
  for (size_t a = 0; a < n; ++a)
    for (size_t b = a + 1; b < n; ++b)
      if ((near[a] + near[b]).norm() < 0.25 * std::max(near[a].norm(), near[b].norm()))
        steps.push_back(0.5 * (near[a] - near[b]));
  std::sort(steps.begin(), steps.end(), [](const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
    return a.squaredNorm() < b.squaredNorm();
  });
  for (size_t b = 1; b < steps.size(); ++b)
    if (std::abs(cross2(steps[0], steps[b])) > 0.5 * steps[0].norm() * steps[b].norm())  // over 30 deg apart
      return std::array<Eigen::Vector2d, 2>{steps[0], steps[b]};
  return std::nullopt;
}

/// Grows a lattice from `seed` step by step: the next disc along a lattice
/// direction is predicted by extending the last measured step there (so the
/// steps follow the perspective), and taken if a compatible blob is within
/// 30 % of a step.
std::map<Index, int> grow_lattice(const std::vector<Blob>& blobs, size_t seed,
                                  const std::array<Eigen::Vector2d, 2>& steps) {
  std::map<Index, int> lattice;
  std::map<Index, std::array<Eigen::Vector2d, 2>> step;
  std::vector<char> taken(blobs.size(), 0);
  std::vector<Index> queue{{0, 0}};
  lattice[{0, 0}] = int(seed);
  step[{0, 0}] = steps;
  taken[seed] = 1;
  for (size_t q = 0; q < queue.size(); ++q) {
    const Index at = queue[q];
    const Blob& here = blobs[size_t(lattice[at])];
    for (int axis = 0; axis < 2; ++axis)
      for (int sign : {-1, 1}) {
        Index next = at;
        next[size_t(axis)] += sign;
        if (lattice.count(next)) continue;
        const Eigen::Vector2d s = double(sign) * step[at][size_t(axis)];
        const int k = nearest_free(blobs, taken, here.centre + s, 0.3 * s.norm(), here.area);
        if (k < 0) continue;
        lattice[next] = k;
        taken[size_t(k)] = 1;
        std::array<Eigen::Vector2d, 2> st = step[at];
        st[size_t(axis)] = double(sign) * (blobs[size_t(k)].centre - here.centre);
        step[next] = st;
        queue.push_back(next);
      }
  }
  return lattice;
}

struct Span {
  Index lo{0, 0}, hi{-1, -1};
  void add(const Index& x) {
    for (size_t a = 0; a < 2; ++a) {
      if (hi[a] < lo[a]) lo[a] = hi[a] = x[a];
      lo[a] = std::min(lo[a], x[a]);
      hi[a] = std::max(hi[a], x[a]);
    }
  }
  int size(size_t a) const { return hi[a] - lo[a] + 1; }
  /// Fits on a cols x rows plate in either orientation.
  bool fits(const PlatePattern& p) const {
    return (size(0) <= p.cols && size(1) <= p.rows) || (size(0) <= p.rows && size(1) <= p.cols);
  }
};

Span span_of(const std::map<Index, int>& lattice) {
  Span s;
  for (const auto& [index, blob] : lattice) s.add(index);
  return s;
}

Eigen::Vector2d plate_point(const Index& x, double pitch) { return pitch * Eigen::Vector2d(x[0], x[1]); }

/// The plate's larger extent, metres (a scale for polynomials in plate coordinates).
double pitch_span(const PlatePattern& p) { return p.pitch_m * std::max(1, std::max(p.cols, p.rows) - 1); }

/// The shortest image distance between lattice neighbours, pixels.
double lattice_step_px(const std::map<Index, int>& lattice, const std::vector<Blob>& blobs) {
  double step = std::numeric_limits<double>::infinity();
  for (const auto& [index, k] : lattice)
    for (size_t axis = 0; axis < 2; ++axis) {
      Index next = index;
      ++next[axis];
      const auto it = lattice.find(next);
      if (it != lattice.end())
        step = std::min(step, (blobs[size_t(it->second)].centre - blobs[size_t(k)].centre).norm());
    }
  return step;
}

/// How far a blob may lie from its lattice prediction: blob centroids are
/// good to a pixel, and without the camera the homography also misses the
/// lens distortion, a small fraction of a step.
double lattice_tolerance_px(double step_px) { return std::max(3.0, 0.1 * step_px); }

/// Checks the grown lattice with a robust homography (dropping points off it)
/// and completes it: every index the plate can still hold whose predicted
/// image has a compatible blob within `tolerance_px` joins. Repeats until
/// nothing changes; returns the last homography (nullopt if none fits).
std::optional<Eigen::Matrix3d> complete_lattice(const std::vector<Blob>& blobs, const PlatePattern& pattern,
                                                const FitSpace& space, double tolerance_px,
                                                std::map<Index, int>* lattice) {
  const double tol = tolerance_px / space.pixels_per_unit();
  std::optional<Eigen::Matrix3d> H;
  for (int pass = 0; pass < 20 && lattice->size() >= 4; ++pass) {
    std::vector<Eigen::Vector2d> plate, image;
    std::vector<Index> order;
    std::vector<char> taken(blobs.size(), 0);
    for (const auto& [index, blob] : *lattice) {
      order.push_back(index);
      plate.push_back(plate_point(index, pattern.pitch_m));
      image.push_back(space.from_pixel(blobs[size_t(blob)].centre));
      taken[size_t(blob)] = 1;
    }
    std::vector<bool> inlier;
    H = fit_homography(plate, image, tol, &inlier);
    if (!H) return std::nullopt;
    bool changed = false;
    for (size_t k = 0; k < order.size(); ++k)
      if (!inlier[k]) {
        taken[size_t(lattice->at(order[k]))] = 0;
        lattice->erase(order[k]);
        changed = true;
      }
    std::vector<double> areas;
    for (const auto& [index, blob] : *lattice) areas.push_back(blobs[size_t(blob)].area);
    if (areas.empty()) return std::nullopt;
    std::nth_element(areas.begin(), areas.begin() + long(areas.size() / 2), areas.end());
    const double area = areas[areas.size() / 2];
    Span span = span_of(*lattice);
    const int reach = std::max(pattern.cols, pattern.rows) - 1;
    for (int j = span.hi[1] - reach; j <= span.lo[1] + reach; ++j)
      for (int i = span.hi[0] - reach; i <= span.lo[0] + reach; ++i) {
        const Index x{i, j};
        if (lattice->count(x)) continue;
        Span grown = span;
        grown.add(x);
        if (!grown.fits(pattern)) continue;
        const auto px = space.to_pixel(apply(*H, plate_point(x, pattern.pitch_m)));
        if (!px) continue;
        const int k = nearest_free(blobs, taken, *px, tolerance_px, area);
        if (k < 0) continue;
        (*lattice)[x] = k;
        taken[size_t(k)] = 1;
        span = grown;
        changed = true;
      }
    if (!changed) break;
  }
  return H;
}

/// Members minus empty places: indices in the lattice's index box whose
/// predicted centre is in the image but that hold no member. Blobs in the
/// middle of the cells make, with the discs, a denser lattice half empty,
/// which so loses against the plate's.
int lattice_score(const std::map<Index, int>& lattice, const Eigen::Matrix3d& H, const PlatePattern& pattern,
                  const FitSpace& space, const cv::Size& image) {
  const Span span = span_of(lattice);
  int score = 0;
  for (int j = span.lo[1]; j <= span.hi[1]; ++j)
    for (int i = span.lo[0]; i <= span.hi[0]; ++i) {
      if (lattice.count({i, j})) {
        ++score;
        continue;
      }
      const auto px = space.to_pixel(apply(H, plate_point({i, j}, pattern.pitch_m)));
      score -=
          px && px->x() >= 0.0 && px->y() >= 0.0 && px->x() <= image.width - 1 && px->y() <= image.height - 1;
    }
  return score;
}

/// The best consistent lattice (by lattice_score) among those grown from a
/// few seeds, those nearest the middle of the candidates first.
std::map<Index, int> find_lattice(const std::vector<Blob>& blobs, const PlatePattern& pattern,
                                  const FitSpace& space, const cv::Size& image) {
  Eigen::Vector2d mid = Eigen::Vector2d::Zero();
  for (const Blob& b : blobs) mid += b.centre;
  mid /= double(blobs.size());
  std::vector<size_t> order(blobs.size());
  for (size_t k = 0; k < order.size(); ++k) order[k] = k;
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) {
    return (blobs[a].centre - mid).squaredNorm() < (blobs[b].centre - mid).squaredNorm();
  });
  std::map<Index, int> best;
  int best_score = std::numeric_limits<int>::min();
  int tried = 0;
  for (size_t k : order) {
    const auto steps = seed_steps(blobs, k);
    if (!steps) continue;
    std::map<Index, int> lattice = grow_lattice(blobs, k, *steps);
    const auto H =
        complete_lattice(blobs, pattern, space,
                         lattice_tolerance_px(std::min((*steps)[0].norm(), (*steps)[1].norm())), &lattice);
    if (H && span_of(lattice).fits(pattern)) {
      const int score = lattice_score(lattice, *H, pattern, space, image);
      if (score > best_score) best_score = score, best = std::move(lattice);
    }
    if (++tried == 5 || best_score == pattern.cols * pattern.rows) break;  // the whole plate
  }
  return best;
}

// --- stage 3: sub-pixel centres ---------------------------------------------------------


struct Centroid {
  Eigen::Vector2d px = Eigen::Vector2d::Zero();
  double area = 0.0;    ///< sum of the coverage, pixels (scaled up for what was left out)
  bool masked = false;  ///< measured on its clean part only (something beside it)
  /// Measured on an arc of its rim (marks hide the rest): the rim points,
  /// for a second fit with the shape the plate's homography gives the disc.
  std::vector<Eigen::Vector2d> partial_rim;
};

/// The window of a coverage centroid: how far it reaches beyond the blob's
/// rim, and the width of the board ring just outside it (pixels).
struct Window {
  double margin, ring;
};

/// An ellipse centred at the origin as the quadratic form x^T Q x <= 1.
struct EllipseForm {
  double a = 0.0, b = 0.0, c = 0.0;  ///< Q = [a b; b c]
  EllipseForm(const Eigen::Matrix2d& R, const Eigen::Vector2d& semi_axes) {
    const Eigen::Matrix2d Q = R * semi_axes.cwiseInverse().cwiseAbs2().asDiagonal() * R.transpose();
    a = Q(0, 0), b = Q(0, 1), c = Q(1, 1);
  }
  double operator()(double dx, double dy) const { return a * dx * dx + 2.0 * b * dx * dy + c * dy * dy; }
  /// The integer u with (u - cx, v - cy) inside, clipped to [0, width): false when none.
  bool row_span(double cx, double cy, int v, int width, int* u0, int* u1) const {
    const double dy = v - cy, h = b * dy, disc = h * h - a * (c * dy * dy - 1.0);
    if (disc < 0.0) return false;
    const double s = std::sqrt(disc);
    *u0 = std::max(0, int(std::ceil(cx + (-h - s) / a)));
    *u1 = std::min(width - 1, int(std::floor(cx + (-h + s) / a)));
    return *u0 <= *u1;
  }
};

/// The perimeter of an ellipse of semi-axes a and b (Ramanujan's first
/// approximation: exact for a circle, within 0.4 % up to 4:1).
double ellipse_perimeter(double a, double b) {
  return M_PI * (3.0 * (a + b) - std::sqrt((3.0 * a + b) * (a + 3.0 * b)));
}

/// The grey at (x, y), bilinear; (x, y) at least a pixel inside the image's right and bottom edges.
double bilinear(const cv::Mat& gray, double x, double y) {
  const int u = int(std::floor(x)), v = int(std::floor(y));
  const double a = x - u, b = y - v;
  const std::uint8_t* r0 = gray.ptr<std::uint8_t>(v) + u;
  const std::uint8_t* r1 = gray.ptr<std::uint8_t>(v + 1) + u;
  return (1 - b) * ((1 - a) * r0[0] + a * r0[1]) + b * ((1 - a) * r1[0] + a * r1[1]);
}

/// Points of a dark disc's rim, where marks leave it clean: along rays from
/// the blob's centre c0 through its moment ellipse (R, semi), the rim is
/// where a blurred step fits the coverage (B - I) / (B - D) across it (the
/// board level B from `B_at`, the disc's D, the blur `blur_px`): started
/// where the coverage integrated across the rim puts a sharp step, then by
/// least squares, each sample weighted by how much the step's place moves
/// it (the ray's maximum-likelihood estimate, unbiased for any blur
/// symmetric about the rim). A ray is skipped where it leaves the image or
/// passes within reach of a foreign pixel (nonzero in `foreign`, a CV_8U
/// patch whose top-left pixel is `origin`). `max_gap_rad`: the widest angle
/// about c0 with no rim point.
struct RimPoints {
  std::vector<Eigen::Vector2d> points;
  double max_gap_rad = 2.0 * M_PI;
  /// A ray left the image: the border cuts the disc, so its rim is not whole.
  bool cut = false;
};
constexpr int kRimRays = 96;

template <typename BoardLevel>
RimPoints rim_points(const cv::Mat& gray, const Eigen::Vector2d& c0, const Eigen::Matrix2d& R,
                     const Eigen::Vector2d& semi, const BoardLevel& B_at, double D, double blur_px,
                     const cv::Mat& foreign, const cv::Point& origin) {
  constexpr double kStep = 0.5;  // along the ray, pixels
  const double sg = std::max(0.5, blur_px);
  const double reach = std::min(std::max(3.0, 3.0 * sg + 1.5), 0.6 * semi.minCoeff());
  const int n = int(std::floor(2.0 * reach / kStep)) + 1;
  std::vector<double> cover(size_t(n), 0.0);
  RimPoints out;
  std::vector<double> angles;
  for (int k = 0; k < kRimRays; ++k) {
    const double th = 2.0 * M_PI * k / kRimRays;
    const Eigen::Vector2d p = R * Eigen::Vector2d(semi(0) * std::cos(th), semi(1) * std::sin(th));
    const double r = p.norm();
    const Eigen::Vector2d u = p / r;
    bool clean = true;
    double area = 0.0;
    for (int i = 0; i < n && clean; ++i) {
      const Eigen::Vector2d q = c0 + (r - reach + i * kStep) * u;
      const int x = int(std::floor(q.x())), y = int(std::floor(q.y()));
      if (x < 0 || y < 0 || x + 1 >= gray.cols || y + 1 >= gray.rows) {
        clean = false;
        out.cut = true;
        break;
      }
      const int a = x - origin.x, b = y - origin.y;
      if (a < 0 || b < 0 || a + 1 >= foreign.cols || b + 1 >= foreign.rows || foreign.at<std::uint8_t>(b, a) ||
          foreign.at<std::uint8_t>(b, a + 1) || foreign.at<std::uint8_t>(b + 1, a) ||
          foreign.at<std::uint8_t>(b + 1, a + 1)) {
        clean = false;
        break;
      }
      const double B = B_at(q.x() - c0.x(), q.y() - c0.y());
      cover[size_t(i)] = (B - bilinear(gray, q.x(), q.y())) / (B - D);
      area += cover[size_t(i)] * kStep;
    }
    if (!clean) continue;
    // Each sample stands for [t - step/2, t + step/2]; t from r - reach.
    double t0 = -0.5 * kStep + area;  // from r - reach
    for (int it = 0; it < 4; ++it) {
      double num = 0.0, den = 0.0;
      for (int i = 0; i < n; ++i) {
        const double z = (t0 - i * kStep) / sg;
        const double m = 0.5 * std::erfc(-z * M_SQRT1_2), dm = std::exp(-0.5 * z * z) / (sg * std::sqrt(2.0 * M_PI));
        num += dm * (cover[size_t(i)] - m), den += dm * dm;
      }
      const double step = std::clamp(num / den, -1.0, 1.0);
      t0 += step;
      if (std::abs(step) < 1e-4) break;
    }
    out.points.push_back(c0 + (r - reach + t0) * u);
    angles.push_back(std::atan2(u.y(), u.x()));
  }
  if (!angles.empty()) {
    std::sort(angles.begin(), angles.end());
    out.max_gap_rad = angles.front() + 2.0 * M_PI - angles.back();
    for (size_t i = 1; i < angles.size(); ++i) out.max_gap_rad = std::max(out.max_gap_rad, angles[i] - angles[i - 1]);
  }
  return out;
}

/// The centre of the ellipse fitted to rim points (cv::fitEllipseDirect), and its area.
std::optional<std::pair<Eigen::Vector2d, double>> rim_ellipse(const std::vector<Eigen::Vector2d>& points) {
  if (points.size() < 6) return std::nullopt;
  std::vector<cv::Point2f> pts;
  pts.reserve(points.size());
  for (const Eigen::Vector2d& p : points) pts.emplace_back(float(p.x()), float(p.y()));
  const cv::RotatedRect el = cv::fitEllipseDirect(pts);
  const Eigen::Vector2d c(el.center.x, el.center.y);
  if (!c.allFinite() || !(el.size.width > 0.0f) || !(el.size.height > 0.0f)) return std::nullopt;
  return std::make_pair(c, M_PI * 0.25 * double(el.size.width) * double(el.size.height));
}

/// The centre of rim points on an ellipse of known shape: `shape` maps the
/// unit circle onto the ellipse about its centre (up to scale), so in
/// q = shape^-1 (p - near) the rim is a circle, fitted by least squares
/// (x^2 + y^2 + D x + E y + F = 0). Three unknowns, where a free ellipse has
/// five: an arc of the rim pins the centre.
std::optional<Eigen::Vector2d> shaped_rim_centre(const std::vector<Eigen::Vector2d>& points,
                                                 const Eigen::Matrix2d& shape, const Eigen::Vector2d& near) {
  const Eigen::FullPivLU<Eigen::Matrix2d> lu(shape);
  if (points.size() < 6 || !lu.isInvertible()) return std::nullopt;
  const Eigen::Matrix2d inv = lu.inverse();
  Eigen::Matrix3d N = Eigen::Matrix3d::Zero();
  Eigen::Vector3d rhs = Eigen::Vector3d::Zero();
  for (const Eigen::Vector2d& p : points) {
    const Eigen::Vector2d q = inv * (p - near);
    const Eigen::Vector3d a(q.x(), q.y(), 1.0);
    N += a * a.transpose();
    rhs -= q.squaredNorm() * a;
  }
  const Eigen::Vector3d sol = N.ldlt().solve(rhs);
  if (!sol.allFinite()) return std::nullopt;
  return Eigen::Vector2d(near + shape * Eigen::Vector2d(-0.5 * sol(0), -0.5 * sol(1)));
}

/// The centroid of a plain disc's coverage with its interior and the board
/// beyond the rim taken as exact. With rho the pixel's normalised radius in
/// the ellipse (centre c, axes R, semi; 1 on the rim) and d = (rho - 1) b
/// (b the shorter semi-axis: d is the distance from the rim along the
/// shorter axis, and at least that along any other), the weight is 1 deeper
/// than h + ramp inside, 0 further than that outside, the pixel's coverage
/// within h of the rim (h = 2 blur sigmas + 0.5 px), and smooth steps
/// between. The coverage centroid counts every pixel's noise at its distance
/// from the centre, the interior's and the board's too, though they carry
/// nothing about where the disc is; here only the rim band's noise enters:
/// on a blurred circle of radius R that is about b J / (pi R) times the
/// noise's variance over the contrast's square, against the bound's
/// 1 / (pi R) per J (docs/crb.md; b the band's width). The weights are
/// point-symmetric about c, so the centre of a centrally symmetric disc is a
/// fixed point, and a disc shifted by s from c moves the weights' first
/// moment about c by their sum times s: one step lands on it, to first
/// order. The interior's rows are summed in closed form. Also takes the
/// disc's level as exact where the light is uneven across it: the coverage
/// of its interior with one disc level D is not 1 on both sides. nullopt
/// where the band reaches beyond `reach_px` of the rim (the window's margin)
/// or does not settle.
std::optional<Eigen::Vector2d> rim_band_centroid(const cv::Mat& gray, Eigen::Vector2d c, const Eigen::Matrix2d& R,
                                                 const Eigen::Vector2d& semi, const Eigen::Vector3d& board,
                                                 const Eigen::Vector2d& c0, double D, double blur_sigma,
                                                 double reach_px) {
  constexpr double kRamp = 1.0;
  const double h = 2.0 * blur_sigma + 0.5, b = semi.minCoeff(), a = semi.maxCoeff();
  const double band_rho = (h + kRamp) / b;  // the band's half-width in rho
  if (!(band_rho * a <= reach_px) || !(band_rho < 0.8)) return std::nullopt;
  const EllipseForm in_blob(R, semi), in_deep(R, semi * (1.0 - band_rho)), in_reach(R, semi * (1.0 + band_rho));
  const auto smooth = [](double t) { t = std::clamp(t, 0.0, 1.0); return t * t * (3.0 - 2.0 * t); };
  const int ri = int(std::ceil(a * (1.0 + band_rho))) + 1;
  for (int iter = 0; iter < 10; ++iter) {
    Eigen::Vector2d g = Eigen::Vector2d::Zero();
    double mass = 0.0;
    for (int v = int(c.y()) - ri; v <= int(c.y()) + ri + 1; ++v) {
      int u0, u1;
      if (v < 0 || v >= gray.rows || !in_reach.row_span(c.x(), c.y(), v, gray.cols, &u0, &u1)) continue;
      const std::uint8_t* row = gray.ptr<std::uint8_t>(v);
      const double dv = v - c.y(), Bv = board(0) + board(2) * (v - c0.y());
      // The deep interior's span of this row (weight 1): its sums in closed form.
      int d0 = u1 + 1, d1 = u1;
      if (in_deep.row_span(c.x(), c.y(), v, gray.cols, &d0, &d1)) {
        const double n = d1 - d0 + 1;
        g += Eigen::Vector2d(n * (0.5 * (d0 + d1) - c.x()), n * dv);
        mass += n;
      } else {
        d0 = u1 + 1, d1 = u1;
      }
      const auto pixel = [&](int u) {
        const double du = u - c.x();
        const double d = (std::sqrt(in_blob(du, dv)) - 1.0) * b;  // + outside
        const double inner = smooth((-h - d) / kRamp), outer = smooth((h + kRamp - d) / kRamp);
        const double B = Bv + board(1) * (u - c0.x());
        const double cover = std::clamp((B - row[u]) / (B - D), 0.0, 1.0);
        const double w = inner + (1.0 - inner) * outer * cover;
        g += w * Eigen::Vector2d(du, dv);
        mass += w;
      };
      for (int u = u0; u < std::min(d0, u1 + 1); ++u) pixel(u);
      for (int u = std::max(d1 + 1, u0); u <= u1; ++u) pixel(u);
    }
    if (!(mass > 0.0)) return std::nullopt;
    const Eigen::Vector2d step = g / mass;
    c += step;
    if (!(step.norm() < 0.5 * reach_px)) return std::nullopt;
    if (step.norm() < 1e-3) return c;  // the next step would be ~1e-4 px
  }
  return std::nullopt;
}

/// Coverage-weighted centroid of a dark disc: coverage (B - I) / (B - D),
/// clipped to [0, 1], over an elliptical window `w.margin` larger than the
/// blob, re-centred until the centroid settles. The board level B is fitted
/// (linear in u, v: vignetting, shading, uneven light) on a ring just outside
/// the window (where it is in the image), the disc level D is the median of
/// the disc's inner half. `room` bounds the ring's outer semi-axis (pixels)
/// to keep it clear of other blobs.
///
/// Something else beside the disc (a printed mark, a finger): its pixels,
/// off the board plane in the ring or off the board level beyond the rim in
/// the window, are grown by 2 px and left out together with their mirror
/// images through the current centre. An ellipse is point-symmetric about
/// its centre, so the centroid of what is left is still the disc's: the disc
/// is measured on its clean, symmetric part. Where a mark touches the rim
/// (its blur reaches the rim's own pixels, which that test cannot see), or
/// the masks leave too little of the disc, the disc is measured on its rim
/// instead (rim_points): an ellipse through the rim's clean arcs, refitted
/// later with the shape the plate's homography gives it when the arcs leave
/// a wide gap (Centroid::partial_rim).
///
/// nullopt, with the reason in `why`, when the window leaves the image, the
/// ring is mostly not plain board, too little of the disc or of its rim is
/// clean, or the contrast or the coverage's area is implausible.
std::optional<Centroid> coverage_centroid(const cv::Mat& gray, const Blob& blob, const Window& w,
                                          double room, std::string* why) {
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(blob.cov);
  const Eigen::Matrix2d R = es.eigenvectors();
  const Eigen::Vector2d semi = 2.0 * es.eigenvalues().cwiseSqrt();
  const Eigen::Vector2d inner = semi.array() + w.margin, ring_in = inner.array() + 1.0;
  const double width = std::min(w.ring, room - ring_in.maxCoeff());
  if (width < 2.0) {
    *why = "another dark blob is too close";
    return std::nullopt;
  }
  const Eigen::Vector2d ring_out = ring_in.array() + width;
  const EllipseForm in_window(R, inner), in_ring(R, ring_in), out_ring(R, ring_out), in_half(R, 0.5 * semi),
      in_blob(R, semi);

  // Board and disc levels around the blob's centre.
  const Eigen::Vector2d c0 = blob.centre;
  const int r = int(std::ceil(ring_out.maxCoeff()));
  std::vector<Eigen::Vector3d> ring;  // du, dv, grey
  std::vector<double> disc_grey;
  ring.reserve(size_t(M_PI * ring_out.prod()) + 16);
  Eigen::Matrix3d N0 = Eigen::Matrix3d::Zero();
  Eigen::Vector3d rhs0 = Eigen::Vector3d::Zero();
  for (int v = std::max(0, int(c0.y()) - r); v <= std::min(gray.rows - 1, int(c0.y()) + r + 1); ++v) {
    int u0, u1;
    if (!out_ring.row_span(c0.x(), c0.y(), v, gray.cols, &u0, &u1)) continue;
    const std::uint8_t* row = gray.ptr<std::uint8_t>(v);
    for (int u = u0; u <= u1; ++u) {
      const double du = u - c0.x(), dv = v - c0.y(), g = row[u];
      if (in_ring(du, dv) > 1.0) {
        const Eigen::Vector3d a(1.0, du, dv);
        N0 += a * a.transpose();
        rhs0 += g * a;
        ring.emplace_back(du, dv, g);
      } else if (in_half(du, dv) <= 1.0) {
        disc_grey.push_back(g);
      }
    }
  }
  // At least 40 % of the ring in the image, and the disc's middle seen.
  const double ring_area = M_PI * (ring_out.prod() - ring_in.prod());
  if (double(ring.size()) < 0.4 * ring_area || disc_grey.size() < 4) {
    *why = "too little board around it in the image";
    return std::nullopt;
  }
  // The disc level D: the median of the disc's inner half.
  std::nth_element(disc_grey.begin(), disc_grey.begin() + long(disc_grey.size() / 2), disc_grey.end());
  const double D = disc_grey[disc_grey.size() / 2];
  // The board level B: linear in u, v, on the ring's plain board.
  auto fit = [&](const std::vector<char>& skip) {
    Eigen::Matrix3d N = Eigen::Matrix3d::Zero();
    Eigen::Vector3d rhs = Eigen::Vector3d::Zero();
    for (size_t i = 0; i < ring.size(); ++i) {
      if (skip[i]) continue;
      const Eigen::Vector3d a(1.0, ring[i].x(), ring[i].y());
      N += a * a.transpose();
      rhs += ring[i].z() * a;
    }
    return Eigen::Vector3d(N.ldlt().solve(rhs));
  };
  Eigen::Vector3d board = N0.ldlt().solve(rhs0);
  auto B_at = [&](double du, double dv) { return board(0) + board(1) * du + board(2) * dv; };
  std::vector<char> off(ring.size(), 0);
  size_t off_board = 0;
  auto classify = [&] {
    off_board = 0;
    const double contrast = board(0) - D;
    for (size_t i = 0; i < ring.size(); ++i) {
      const Eigen::Vector3d& p = ring[i];
      off[i] = std::abs(p.z() - B_at(p.x(), p.y())) > 0.25 * contrast;
      off_board += off[i];
    }
  };
  classify();
  const bool clean = off_board <= ring.size() / 100;
  // The patch around c0 that the masks below are drawn on.
  const int side = 2 * r + 3;
  const cv::Point origin(int(c0.x()) - r - 1, int(c0.y()) - r - 1);
  auto patch_at = [&](const Eigen::Vector3d& p) {
    return cv::Point(int(std::lround(c0.x() + p.x())) - origin.x, int(std::lround(c0.y() + p.y())) - origin.y);
  };
  if (!clean) {
    // Marks in the ring pull a least-squares fit towards their ink, by a
    // quarter of the contrast and more where they surround the disc (digits
    // on both sides, a line under it), and then the plain board reads as
    // off it. So the fit is repeated without the ring pixels darker than it
    // by a quarter of the contrast, grown by 2 px (a stroke's blurred
    // flanks), until that set settles; then both sides are classified.
    std::vector<char> skip(ring.size(), 0);
    const cv::Mat grow = cv::getStructuringElement(cv::MORPH_ELLIPSE, {5, 5});
    cv::Mat dark(side, side, CV_8U);
    for (int iter = 0; iter < 6; ++iter) {
      const double contrast = board(0) - D;
      dark.setTo(0);
      for (size_t i = 0; i < ring.size(); ++i)
        if (B_at(ring[i].x(), ring[i].y()) - ring[i].z() > 0.25 * contrast) dark.at<std::uint8_t>(patch_at(ring[i])) = 255;
      cv::dilate(dark, dark, grow);
      std::vector<char> next(ring.size());
      size_t kept = 0;
      for (size_t i = 0; i < ring.size(); ++i) {
        next[i] = dark.at<std::uint8_t>(patch_at(ring[i])) != 0;
        kept += !next[i];
      }
      if (next == skip || double(kept) < 0.4 * ring_area) break;
      skip = std::move(next);
      board = fit(skip);
    }
    classify();
    if (double(ring.size() - off_board) < 0.4 * ring_area) {
      *why = "its board ring is mostly covered (a mark, a finger or the image border)";
      return std::nullopt;
    }
  }
  const double contrast = board(0) - D;
  if (!(contrast > 10.0)) {
    *why = "too little contrast against the board";
    return std::nullopt;
  }

  // The rim's blur: the width of its 10-90 % coverage band (about 2.6 PSF
  // sigmas), the median over 16 sectors of the window (marks widen a few).
  auto rim_band_px = [&] {
    std::array<int, 16> count{};
    const Eigen::Matrix2d to_unit = semi.cwiseInverse().asDiagonal() * R.transpose();
    const int rw = int(std::ceil(inner.maxCoeff()));
    for (int v = std::max(0, int(c0.y()) - rw); v <= std::min(gray.rows - 1, int(c0.y()) + rw + 1); ++v) {
      int u0, u1;
      if (!in_window.row_span(c0.x(), c0.y(), v, gray.cols, &u0, &u1)) continue;
      const std::uint8_t* row = gray.ptr<std::uint8_t>(v);
      for (int u = u0; u <= u1; ++u) {
        const double du = u - c0.x(), dv = v - c0.y(), B = B_at(du, dv);
        const double cover = (B - row[u]) / (B - D);
        if (cover <= 0.1 || cover >= 0.9) continue;
        const Eigen::Vector2d q = to_unit * Eigen::Vector2d(du, dv);
        ++count[size_t(std::clamp(int((std::atan2(q.y(), q.x()) + M_PI) / (2.0 * M_PI) * 16.0), 0, 15))];
      }
    }
    std::nth_element(count.begin(), count.begin() + 8, count.end());
    return 16.0 * count[8] / ellipse_perimeter(semi(0), semi(1));
  };
  // The disc from the clean arcs of its rim (`ink`: the foreign pixels, grown for their blur). At
  // least a third of the rays, with no gap wider than 200 degrees: an ellipse of known shape through
  // the rest still pins the centre (the fit with the homography's shape, in detect_circles).
  auto from_rim = [&](const cv::Mat& ink) -> std::optional<Centroid> {
    const RimPoints rim = rim_points(gray, c0, R, semi, B_at, D, rim_band_px() / 2.563, ink, origin);
    if (rim.cut) {
      *why = "the image border cuts it";
      return std::nullopt;
    }
    if (int(rim.points.size()) < kRimRays / 3 || rim.max_gap_rad > 200.0 * M_PI / 180.0) {
      *why = "marks hide too much of its rim";
      return std::nullopt;
    }
    const auto el = rim_ellipse(rim.points);
    if (!el || !((el->first - c0).norm() < 0.5 * semi.minCoeff()) || !(el->second > 0.5 * M_PI * semi.prod()) ||
        !(el->second < 2.0 * M_PI * semi.prod())) {
      *why = "its clean rim fits no ellipse near the blob";
      return std::nullopt;
    }
    Centroid out;
    out.px = el->first;
    out.area = el->second;
    out.masked = true;
    if (rim.max_gap_rad > 90.0 * M_PI / 180.0) out.partial_rim = rim.points;
    return out;
  };

  // The foreign pixels (with room for their blur) on a patch around c0, as
  // a smooth weight F in [0, 1]; pixels outside the image are foreign too.
  const int ri = int(std::ceil(inner.maxCoeff()));
  const bool cut = c0.x() - ri - 2 < 0 || c0.y() - ri - 2 < 0 || c0.x() + ri + 2 > gray.cols - 1 ||
                   c0.y() + ri + 2 > gray.rows - 1;
  // A clean ring can still hide a mark nearer the rim, inside the window,
  // and the coverage would count its ink. Along a ray out of the disc the
  // coverage falls through the rim and stays down on the board; ink beside
  // the disc raises it again. So a disc whose window has rays where it rises
  // by a quarter of the contrast (and 4 sigmas of the ring's noise) after
  // falling is measured as one with a mark beside it, below. (Tested along
  // rays, not against the blob's ellipse: a gamma curve shrinks the blob.)
  bool window_marked = false;
  if (clean && !cut) {
    double noise2 = 0.0;
    for (const Eigen::Vector3d& p : ring) noise2 += std::pow(p.z() - B_at(p.x(), p.y()), 2);
    const double rise = std::max(0.25, 4.0 * std::sqrt(noise2 / double(ring.size())) / contrast);
    const Eigen::Matrix2d to_px = R * semi.asDiagonal();
    int marked_rays = 0;
    for (int k = 0; k < 32 && marked_rays < 2; ++k) {
      const double th = 2.0 * M_PI * k / 32.0;
      const Eigen::Vector2d p = to_px * Eigen::Vector2d(std::cos(th), std::sin(th));
      const double r = p.norm(), r_end = r + w.margin;
      const Eigen::Vector2d u = p / r;
      double lowest = 0.5;  // from where the coverage has fallen through half, outside the disc's own noise
      for (double t = 0.75 * r; t <= r_end; t += 1.0) {
        const Eigen::Vector2d q = c0 + t * u;
        if (!(q.x() >= 0.0 && q.y() >= 0.0 && q.x() < gray.cols - 1 && q.y() < gray.rows - 1)) break;
        const double c = (B_at(q.x() - c0.x(), q.y() - c0.y()) - bilinear(gray, q.x(), q.y())) / contrast;
        lowest = std::min(lowest, c);
        if (lowest < 0.5 && c - lowest > rise) {
          ++marked_rays;
          break;
        }
      }
    }
    window_marked = marked_rays >= 2;
  }
  cv::Mat foreign, ink;
  if (!clean || cut || window_marked) {
    // Only ink is masked: what is off the board in the ring must somewhere be
    // half as dark as the disc (a printed stroke's core); a finger or a
    // surface of about the board's brightness is not. (A stroke narrower
    // than the blur reads lighter than its ink: a 1.5 px stroke under a PSF
    // of 0.9 px peaks at about 0.6 of the disc's contrast.)
    double darkest = 0.0;
    for (size_t i = 0; i < ring.size(); ++i)
      if (off[i]) darkest = std::max(darkest, (B_at(ring[i].x(), ring[i].y()) - ring[i].z()) / contrast);
    // Something lying across the disc (a finger) joins it: along a ray out
    // of the disc towards it the coverage never falls to half, where beside
    // a mark, even one that touches the rim, the board shows between them.
    // Such a disc's rim is not whole: it is left out. A finger a pixel or two
    // beside the rim blurs into it too, but the board still shows between
    // them as a dip: the coverage falls below the finger's own level beyond
    // it, by 0.05 or four sigmas of the ring's noise (whichever is more). That disc's rim is
    // whole; it is measured on its clean arcs (the finger is in the ink mask
    // below, and touches the rim).
    {
      double noise2 = 0.0;
      size_t plain = 0;
      for (size_t i = 0; i < ring.size(); ++i)
        if (!off[i]) noise2 += std::pow(ring[i].z() - B_at(ring[i].x(), ring[i].y()), 2), ++plain;
      const double dip = std::max(0.05, 4.0 * std::sqrt(noise2 / double(std::max<size_t>(plain, 1))) / contrast);
      const Eigen::Matrix2d to_px = R * semi.asDiagonal();
      for (int k = 0; k < 32; ++k) {
        const double th = 2.0 * M_PI * k / 32.0;
        const Eigen::Vector2d p = to_px * Eigen::Vector2d(std::cos(th), std::sin(th));
        const double r = p.norm();
        double lowest = 1.0, beyond = 1.0;
        bool inside = true;
        for (double t = 0.5 * r; t <= r + w.margin + 2.0; t += 0.5) {
          const Eigen::Vector2d q = c0 + t * (p / r);
          if (!(q.x() >= 0.0 && q.y() >= 0.0 && q.x() < gray.cols - 1 && q.y() < gray.rows - 1)) {
            inside = false;
            break;
          }
          const double B = B_at(q.x() - c0.x(), q.y() - c0.y());
          const double cover = (B - bilinear(gray, q.x(), q.y())) / (B - D);
          if (t <= r + w.margin) {
            lowest = std::min(lowest, cover);
            if (lowest < 0.5) break;
          } else {
            beyond = std::min(beyond, cover);  // the finger's own level, the last 2 px of the ray
          }
        }
        if (inside && lowest >= 0.5 && !(beyond - lowest > dip)) {
          *why = "something lies across it";
          return std::nullopt;
        }
      }
    }
    if (off_board > 0 && darkest < 0.5) {
      *why = "something beside it is not plain board";
      return std::nullopt;
    }
    const double band_px = rim_band_px();
    const EllipseForm in_rim(R, semi.array() + std::max(1.5, 0.6 * band_px)),
        in_touch(R, semi.array() + std::max(2.0, 0.8 * band_px));
    cv::Mat mask = cv::Mat::zeros(side, side, CV_8U);
    bool touches = false;
    for (size_t i = 0; i < ring.size(); ++i)
      if (off[i]) {
        if (ring[i].z() > B_at(ring[i].x(), ring[i].y())) {
          *why = "something brighter than the board is beside it";
          return std::nullopt;
        }
        mask.at<std::uint8_t>(patch_at(ring[i])) = 255;
      }
    for (int b = 0; b < side; ++b) {
      const int v = origin.y + b;
      for (int a = 0; a < side; ++a) {
        const int u = origin.x + a;
        if (u < 0 || v < 0 || u >= gray.cols || v >= gray.rows) {
          mask.at<std::uint8_t>(b, a) = 255;
          continue;
        }
        const double du = u - c0.x(), dv = v - c0.y();
        if (in_rim(du, dv) <= 1.0 || in_window(du, dv) > 1.0) continue;
        if (std::abs(gray.at<std::uint8_t>(v, u) - B_at(du, dv)) > 0.25 * contrast) {
          touches |= in_touch(du, dv) <= 1.0;
          mask.at<std::uint8_t>(b, a) = 255;
        }
      }
    }
    cv::dilate(mask, mask, cv::getStructuringElement(cv::MORPH_ELLIPSE, {5, 5}), cv::Point(-1, -1), 1,
               cv::BORDER_CONSTANT, cv::Scalar(255));
    ink = mask;
    if (touches) return from_rim(ink);
    mask.convertTo(foreign, CV_32F, 1.0 / 255.0);
    cv::GaussianBlur(foreign, foreign, cv::Size(5, 5), 1.0, 1.0, cv::BORDER_REPLICATE);
    // Away from the foreign pixels the ring must be plain board: a faint
    // edge there (a finger of about the board's brightness, a hard shadow)
    // would bias the disc without being masked.
    // "Off" is 0.12 of the contrast, or 3.5 sigmas of the pixels' noise if
    // that is more: at a read noise of 8 grey, 0.12 of a plate's contrast is
    // about 2.2 sigmas, and noise alone passes it in more than 1 pixel in 33.
    // The noise: the median absolute deviation of the plain ring from its
    // board level (0.6745 sigma for Gaussian noise).
    std::vector<double> dev;
    for (size_t i = 0; i < ring.size(); ++i)
      if (foreign.at<float>(patch_at(ring[i])) <= 0.01f) dev.push_back(std::abs(ring[i].z() - B_at(ring[i].x(), ring[i].y())));
    double sigma = 0.0;
    if (!dev.empty()) {
      std::vector<double> sorted = dev;
      std::nth_element(sorted.begin(), sorted.begin() + long(sorted.size() / 2), sorted.end());
      sigma = sorted[sorted.size() / 2] / 0.6745;
    }
    const double off_level = std::max(0.12 * contrast, 3.5 * sigma);
    size_t uneven = 0;
    const size_t plain = dev.size();
    for (double d : dev) uneven += d > off_level;
    if (uneven > plain / 33) {
      *why = "the board around it is uneven (a finger or a shadow's edge?)";
      return std::nullopt;
    }
  }
  // The weight of pixel (u, v) about centre c: (1 - F(p)) (1 - F(2c - p)),
  // F bilinear, so the weight is point-symmetric about c.
  auto F = [&](double x, double y) {
    x -= origin.x, y -= origin.y;
    if (!(x >= 0.0 && y >= 0.0 && x <= side - 1.001 && y <= side - 1.001)) return 1.0;
    const int a = int(x), b = int(y);
    const double fx = x - a, fy = y - b;
    const float* r0 = foreign.ptr<float>(b);
    const float* r1 = foreign.ptr<float>(b + 1);
    return (1 - fy) * ((1 - fx) * r0[a] + fx * r0[a + 1]) + fy * ((1 - fx) * r1[a] + fx * r1[a + 1]);
  };
  auto weight = [&](int u, int v, const Eigen::Vector2d& c) {
    if (foreign.empty()) return 1.0;
    return (1.0 - F(u, v)) * (1.0 - F(2.0 * c.x() - u, 2.0 * c.y() - v));
  };

  Eigen::Vector2d c = c0;
  Centroid out;
  double kept_fraction = 1.0;
  Eigen::Matrix2d moment = Eigen::Matrix2d::Zero();  // the coverage's second moment about c0 (plain case)
  double band_px = 0.0, mid_band_px = 0.0;           // its rim bands' pixels (plain case)
  for (int iter = 0; iter < 8; ++iter) {
    Eigen::Vector2d sum = Eigen::Vector2d::Zero();
    double wsum = 0.0, disc_px = 0.0, disc_kept = 0.0, m_uu = 0.0, m_uv = 0.0, m_vv = 0.0;
    int band = 0;      // pixels of the rim's 10-90 % band (plain case)
    int mid_band = 0;  // and of its 25-75 % band, which noise hardly reaches
    for (int v = int(c.y()) - ri; v <= int(c.y()) + ri + 1; ++v) {
      int u0, u1;
      const bool inside_rows = v >= 0 && v < gray.rows;
      if (!in_window.row_span(c.x(), c.y(), v, inside_rows ? gray.cols : 1 << 20, &u0, &u1)) continue;
      if (!inside_rows) {  // counted as the disc's, never seen
        for (int u = u0; u <= u1; ++u) disc_px += in_blob(u - c.x(), v - c.y()) <= 1.0;
        continue;
      }
      const std::uint8_t* row = gray.ptr<std::uint8_t>(v);
      if (foreign.empty()) {  // the plain case, as fast as it can be
        const double dv = v - c0.y(), Bv = board(0) + board(2) * dv;
        for (int u = u0; u <= u1; ++u) {
          const double B = Bv + board(1) * (u - c0.x());
          const double cover = std::clamp((B - row[u]) / (B - D), 0.0, 1.0);
          sum += cover * Eigen::Vector2d(u, v);
          wsum += cover;
          const double du = u - c0.x();
          m_uu += cover * du * du, m_uv += cover * du * dv, m_vv += cover * dv * dv;
          band += cover > 0.1 && cover < 0.9;
          mid_band += cover > 0.25 && cover < 0.75;
        }
        continue;
      }
      for (int u = u0; u <= u1; ++u) {
        const bool inside = in_blob(u - c.x(), v - c.y()) <= 1.0;
        disc_px += inside;
        const double wt = weight(u, v, c);
        if (wt <= 0.0) continue;
        disc_kept += inside * wt;
        const double du = u - c0.x(), dv = v - c0.y(), B = B_at(du, dv);
        const double cover = wt * std::clamp((B - row[u]) / (B - D), 0.0, 1.0);
        sum += cover * Eigen::Vector2d(u, v);
        wsum += cover;
      }
    }
    kept_fraction = foreign.empty() ? 1.0 : disc_px > 0.0 ? disc_kept / disc_px : 0.0;
    if (wsum <= 0.0 || kept_fraction < 0.5) {
      if (!ink.empty()) return from_rim(ink);
      *why = "too little of it is clear of marks or fingers";
      return std::nullopt;
    }
    const Eigen::Vector2d next = sum / wsum;
    out.area = wsum / kept_fraction;
    moment << m_uu, m_uv, m_uv, m_vv;
    moment /= wsum;
    band_px = band;
    mid_band_px = mid_band;
    const double moved = (next - c).norm();
    c = next;
    if ((c - c0).norm() > w.margin) {
      *why = "its centroid wandered off the blob";
      return std::nullopt;
    }
    if (moved < 1e-3) break;
  }
  if (foreign.empty()) {
    // A disc's coverage is its ellipse blurred: the ellipse's second moments
    // (a^2 / 4, b^2 / 4 along its axes) plus the blur's variance s^2 (s from
    // the width of the rim's 10-90 % band, its pixels over the rim's length:
    // 2.563 s for a Gaussian). The area they give, 4 pi sqrt(det(M - s^2 I)),
    // must agree with the coverage's sum: a test of the shape that holds for
    // a small blurred disc and under a gamma curve alike, where the
    // thresholded blob's area does not.
    const Eigen::Vector2d m = c - c0;
    const double s2 = std::pow(band_px / ellipse_perimeter(semi(0), semi(1)) / 2.563, 2);
    const double det = (moment - m * m.transpose() - s2 * Eigen::Matrix2d::Identity()).determinant();
    const double shape_area = det > 0.0 ? 4.0 * M_PI * std::sqrt(det) : 0.0;
    if (!(out.area > 0.8 * shape_area && out.area < 1.25 * shape_area)) {
      *why = "its coverage is not a blurred ellipse's (area " + std::to_string(out.area) + " px, its moments' " +
             std::to_string(shape_area) + " px)";
      return std::nullopt;
    }
    // The blur from the 25-75 % band (1.349 sigmas of a Gaussian edge): at a read noise of 8 grey the
    // board's and the disc's own pixels fall in the 10-90 % band too.
    const double blur = mid_band_px / ellipse_perimeter(semi(0), semi(1)) / 1.349;
    // The ellipse itself from the coverage's moments less the blur's (a^2 / 4 along each axis): the
    // thresholded blob's is off by a fraction of the blur, and the band would have to allow for it.
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> shape(moment - m * m.transpose() - s2 * Eigen::Matrix2d::Identity());
    if (shape.eigenvalues().minCoeff() > 0.0) {
      const Eigen::Vector2d axes = 2.0 * shape.eigenvalues().cwiseSqrt();
      // Within the window's margin: where the blur makes the band wider (a defocused disc), the
      // coverage centroid stands (the band gains little there).
      if (const auto rim = rim_band_centroid(gray, c, shape.eigenvectors(), axes, board, c0, D, blur, w.margin))
        c = *rim;
    }
  } else {
    // Measured on its clean part: the coverage's area must agree with the blob's (threshold and blur aside).
    const double blob_area = M_PI * semi.prod();
    if (out.area < 0.7 * blob_area || out.area > 1.5 * blob_area) {
      *why = "its dark area does not match the blob's";
      return std::nullopt;
    }
  }
  out.px = c;
  out.masked = !foreign.empty();
  return out;
}

/// The centroid with the widest window that fits: a generous margin for the
/// blur first; then, for discs near the image border or next to something
/// else, tighter ones (still about 3.5 PSF sigmas of a sharp lens beyond the
/// rim). `why`: the widest window's reason when none fits.
std::optional<Centroid> disc_centroid(const cv::Mat& gray, const Blob& blob, double room, std::string* why) {
  const Window windows[] = {{5.0, std::clamp(0.3 * blob.semi_major, 4.0, 12.0)}, {3.5, 4.0}, {2.5, 3.0}};
  std::string first;
  for (const Window& w : windows) {
    if (const auto c = coverage_centroid(gray, blob, w, room, why)) return c;
    if (first.empty()) first = *why;
  }
  *why = first;
  return std::nullopt;
}

// --- index frame ---------------------------------------------------------------------------

/// Re-indexes the points by the lattice symmetry (one of the 8 of the square
/// grid) that makes the index frame right-handed in the image (v down) with
/// +i as close to "right" as possible, then shifts the smallest i and j to 0
/// and sorts row-major.
void normalise_indices(std::vector<PlatePoint>* points, std::vector<PlateDiscLeftOut>* left_out = nullptr) {
  // Mean image directions of +i and +j: the linear part of an affine fit.
  Eigen::Vector2d mi = Eigen::Vector2d::Zero(), mp = Eigen::Vector2d::Zero();
  for (const PlatePoint& p : *points) mi += p.index.cast<double>(), mp += p.px;
  mi /= double(points->size());
  mp /= double(points->size());
  Eigen::Matrix2d S_ii = Eigen::Matrix2d::Zero(), S_pi = Eigen::Matrix2d::Zero();
  for (const PlatePoint& p : *points) {
    const Eigen::Vector2d di = p.index.cast<double>() - mi;
    S_ii += di * di.transpose();
    S_pi += (p.px - mp) * di.transpose();
  }
  const Eigen::Matrix2d E = S_pi * S_ii.inverse();  // columns: image step of +i, +j

  Eigen::Matrix2i best = Eigen::Matrix2i::Identity();
  double best_score = -std::numeric_limits<double>::infinity();
  for (int mirror = 0; mirror < 2; ++mirror)
    for (int turn = 0; turn < 4; ++turn) {
      Eigen::Matrix2i S;  // new index = S * old
      const int c = turn == 0 ? 1 : turn == 2 ? -1 : 0, s = turn == 1 ? 1 : turn == 3 ? -1 : 0;
      S << c, -s, s, c;
      if (mirror) S.col(1) *= -1;
      const Eigen::Matrix2d En = E * S.cast<double>().transpose();  // S orthogonal: S^-1 = S^T
      if (En.determinant() <= 0.0) continue;                        // not right-handed with v down
      const double score = En(0, 0) / En.col(0).norm();
      if (score > best_score) best_score = score, best = S;
    }
  Eigen::Vector2i lo(std::numeric_limits<int>::max(), std::numeric_limits<int>::max());
  for (PlatePoint& p : *points) {
    p.index = best * p.index;
    lo = lo.cwiseMin(p.index);
  }
  for (PlatePoint& p : *points) p.index -= lo;
  std::sort(points->begin(), points->end(), [](const PlatePoint& a, const PlatePoint& b) {
    return a.index.y() != b.index.y() ? a.index.y() < b.index.y() : a.index.x() < b.index.x();
  });
  if (!left_out) return;
  for (PlateDiscLeftOut& l : *left_out) l.index = best * l.index - lo;
  std::sort(left_out->begin(), left_out->end(), [](const PlateDiscLeftOut& a, const PlateDiscLeftOut& b) {
    return a.index.y() != b.index.y() ? a.index.y() < b.index.y() : a.index.x() < b.index.x();
  });
}

// --- the detectors ------------------------------------------------------------------------

PlateDetection rejected(const std::string& why) {
  PlateDetection d;
  d.rejected = why;
  return d;
}

struct Disc {
  Index index;
  Centroid c;
};

/// A disc measured on an arc of its rim (Centroid::partial_rim) gets its
/// centre again from an ellipse of the shape the plate's homography gives a
/// disc there: the image of a small circle about plate point X is, to first
/// order, the circle mapped by the homography's derivative at X (in pixels,
/// through the lens). The homography is fitted to the discs measured whole
/// (to all, if fewer than 8 are).
void refit_partial_rims(std::vector<Disc>* discs, const PlatePattern& pattern, const FitSpace& space,
                        double lattice_tol_px) {
  if (std::all_of(discs->begin(), discs->end(), [](const Disc& d) { return d.c.partial_rim.empty(); })) return;
  std::vector<Eigen::Vector2d> plate, image;
  for (int whole = 1; whole >= 0 && plate.size() < 8; --whole) {
    plate.clear(), image.clear();
    for (const Disc& d : *discs)
      if (!whole || d.c.partial_rim.empty()) {
        plate.push_back(plate_point(d.index, pattern.pitch_m));
        image.push_back(space.from_pixel(d.c.px));
      }
  }
  if (plate.size() < 4) return;
  const auto H = fit_homography(plate, image, lattice_tol_px / space.pixels_per_unit());
  if (!H) return;
  const double h = 0.25 * pattern.pitch_m;
  for (Disc& d : *discs) {
    if (d.c.partial_rim.empty()) continue;
    const Eigen::Vector2d X = plate_point(d.index, pattern.pitch_m);
    const auto xp = space.to_pixel(apply(*H, X + Eigen::Vector2d(h, 0.0)));
    const auto xm = space.to_pixel(apply(*H, X - Eigen::Vector2d(h, 0.0)));
    const auto yp = space.to_pixel(apply(*H, X + Eigen::Vector2d(0.0, h)));
    const auto ym = space.to_pixel(apply(*H, X - Eigen::Vector2d(0.0, h)));
    if (!xp || !xm || !yp || !ym) continue;
    Eigen::Matrix2d shape;
    shape << *xp - *xm, *yp - *ym;
    if (const auto c = shaped_rim_centre(d.c.partial_rim, shape / (2.0 * h), d.c.px)) d.c.px = *c;
  }
}

PlateDetection detect_circles(const cv::Mat& gray, const PlatePattern& pattern,
                              const PlateDetectOptions& options, const CameraModel* camera) {
  const FitSpace space(camera);
  const int max_area = int(gray.total() / size_t(options.min_points));
  const std::vector<Blob> blobs = find_dark_blobs(gray, options.min_disc_area_px, max_area);
  const std::string need = ", need at least " + std::to_string(options.min_points);
  const std::string found =
      "found " + std::to_string(blobs.size()) + (blobs.size() == 1 ? " disc" : " discs");
  if (int(blobs.size()) < options.min_points) return rejected(found + need);
  const std::map<Index, int> lattice = find_lattice(blobs, pattern, space, gray.size());
  if (int(lattice.size()) < options.min_points)
    return rejected(found + ", but only " + std::to_string(lattice.size()) + " form a lattice" + need);

  // Sub-pixel centres, each ring kept clear of the other blobs.
  std::vector<Disc> discs;
  std::map<Index, std::string> why_out;  // lattice places left out, and why
  for (const auto& [index, k] : lattice) {
    const Blob& b = blobs[size_t(k)];
    double room = std::numeric_limits<double>::infinity();
    for (size_t m = 0; m < blobs.size(); ++m)
      if (m != size_t(k) && blobs[m].area > 0.25 * b.area)  // smaller dark things (marks) are masked
        room = std::min(room, (blobs[m].centre - b.centre).norm() - blobs[m].semi_major - 3.0);
    std::string why;
    if (const auto c = disc_centroid(gray, b, room, &why)) discs.push_back({index, *c});
    else why_out[index] = "no sub-pixel centre: " + why;
  }
  if (int(discs.size()) < options.min_points)
    return rejected("only " + std::to_string(discs.size()) + " discs have sub-pixel centres" + need);
  const double lattice_tol_px = lattice_tolerance_px(lattice_step_px(lattice, blobs));
  refit_partial_rims(&discs, pattern, space, lattice_tol_px);
  std::vector<Eigen::Vector2d> plate, px, image;
  for (const Disc& d : discs) {
    plate.push_back(plate_point(d.index, pattern.pitch_m));
    px.push_back(d.c.px);
    image.push_back(space.from_pixel(d.c.px));
  }

  if (options.correct_perspective_bias) {
    // The homography of the uncorrected centres predicts the offsets well
    // enough: refitting it to the corrected centres and predicting again
    // changes the paper scenario's errors by less than 1e-4 px.
    const auto H = fit_homography(plate, image, lattice_tol_px / space.pixels_per_unit());
    if (!H) return rejected("the disc centres fit no homography");
    // The disc radius: given, or from the imaged areas (area = pi r^2 |det d px / d plate|).
    double radius = 0.5 * pattern.disc_diameter_m;
    if (radius == 0.0) {
      std::vector<double> r2;
      const double h = 1e-3 * pattern.pitch_m;
      for (size_t k = 0; k < discs.size(); ++k) {
        const auto p0 = space.to_pixel(apply(*H, plate[k]));
        const auto pu = space.to_pixel(apply(*H, plate[k] + Eigen::Vector2d(h, 0.0)));
        const auto pv = space.to_pixel(apply(*H, plate[k] + Eigen::Vector2d(0.0, h)));
        if (p0 && pu && pv)
          r2.push_back(discs[k].c.area * h * h / (M_PI * std::abs(cross2(*pu - *p0, *pv - *p0))));
      }
      if (r2.empty()) return rejected("could not estimate the disc diameter");
      std::nth_element(r2.begin(), r2.begin() + long(r2.size() / 2), r2.end());
      radius = std::sqrt(r2[r2.size() / 2]);
    }
    for (size_t k = 0; k < discs.size(); ++k)
      if (const auto offset = space.centroid_offset(*H, plate[k], radius)) {
        px[k] -= *offset;
        image[k] = space.from_pixel(px[k]);
      }
  }

  // Final check: every centre on one robust plate homography, or, for a
  // sheet that is not flat, on the homography of its lattice neighbours
  // (two steps around; a bend of a millimetre moves the discs pixels off the
  // plate's one homography, but hardly off a local one).
  const double tolerance_px = camera ? options.max_residual_px : lattice_tol_px;
  const double tol = tolerance_px / space.pixels_per_unit();
  std::vector<bool> inlier;
  const auto H = fit_homography(plate, image, tol, &inlier);
  if (!H) return rejected("the disc centres fit no homography");
  // The residuals from the plate's homography, a smooth field on a bent
  // sheet (a millimetre of bend moves discs pixels off the one homography):
  // a second chance for each outlier against a cubic in the plate
  // coordinates fitted robustly to all residuals (with at least 20 discs).
  using Vec10 = Eigen::Matrix<double, 10, 1>;
  const double span_m = pitch_span(pattern);
  auto cubic = [&](const Eigen::Vector2d& X) {
    const double x = X.x() / span_m, y = X.y() / span_m;
    Vec10 a;
    a << 1.0, x, y, x * x, x * y, y * y, x * x * x, x * x * y, x * y * y, y * y * y;
    return a;
  };
  std::vector<Eigen::Vector2d> residual(discs.size());
  for (size_t k = 0; k < discs.size(); ++k) residual[k] = image[k] - apply(*H, plate[k]);
  std::vector<Eigen::Vector2d> field(discs.size(), Eigen::Vector2d::Zero());
  if (discs.size() >= 20 && std::count(inlier.begin(), inlier.end(), false) > 0) {
    std::vector<bool> use(discs.size(), true);
    for (int pass = 0; pass < 3; ++pass) {
      Eigen::Matrix<double, 10, 10> N = Eigen::Matrix<double, 10, 10>::Zero();
      Eigen::Matrix<double, 10, 2> rhs = Eigen::Matrix<double, 10, 2>::Zero();
      for (size_t m = 0; m < discs.size(); ++m)
        if (use[m]) {
          const Vec10 a = cubic(plate[m]);
          N += a * a.transpose();
          rhs += a * residual[m].transpose();
        }
      const Eigen::Matrix<double, 10, 2> coef = N.ldlt().solve(rhs);
      if (!coef.allFinite()) break;
      for (size_t m = 0; m < discs.size(); ++m) {
        field[m] = coef.transpose() * cubic(plate[m]);
        use[m] = (residual[m] - field[m]).norm() <= 3.0 * tol;
      }
    }
  }
  for (size_t k = 0; k < discs.size(); ++k) {
    if (inlier[k]) continue;
    const double off_px = (residual[k] - field[k]).norm() * space.pixels_per_unit();
    if (off_px <= tolerance_px) inlier[k] = true;
    else {
      char buf[96];
      std::snprintf(buf, sizeof buf, "its centre is %.2f px off the plate's homography", off_px);
      why_out[discs[k].index] = buf;
    }
  }
  PlateDetection out;
  for (size_t k = 0; k < discs.size(); ++k) {
    if (!inlier[k]) continue;
    PlatePoint p;
    p.index = Eigen::Vector2i(discs[k].index[0], discs[k].index[1]);
    p.px = px[k];
    out.points.push_back(p);
  }
  if (int(out.points.size()) < options.min_points)
    return rejected("only " + std::to_string(out.points.size()) + " disc centres fit the plate's homography" +
                    need);
  // Every other place of the lattice's index box that is in the image.
  const Span span = span_of(lattice);
  for (int j = span.lo[1]; j <= span.hi[1]; ++j)
    for (int i = span.lo[0]; i <= span.hi[0]; ++i) {
      const Index x{i, j};
      const auto at = space.to_pixel(apply(*H, plate_point(x, pattern.pitch_m)));
      if (!at || at->x() < 0.0 || at->y() < 0.0 || at->x() > gray.cols - 1 || at->y() > gray.rows - 1) continue;
      const auto it = why_out.find(x);
      if (it == why_out.end() && lattice.count(x)) continue;  // a point
      PlateDiscLeftOut l;
      l.index = Eigen::Vector2i(i, j);
      l.px = *at;
      l.reason = it != why_out.end() ? it->second : "no elliptical dark blob at the predicted place";
      out.left_out.push_back(l);
    }
  normalise_indices(&out.points, &out.left_out);
  return out;
}

PlateDetection detect_chessboard(const cv::Mat& gray, const PlatePattern& pattern) {
  std::vector<cv::Point2f> corners;
  const cv::Size size(pattern.cols, pattern.rows);
  // The fast check gives up quickly on images without a board.
  const int flags = cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE | cv::CALIB_CB_FAST_CHECK;
  if (!cv::findChessboardCorners(gray, size, corners, flags))
    return rejected("chessboard with " + std::to_string(pattern.cols) + "x" + std::to_string(pattern.rows) +
                    " inner corners not found");
  // Search window: a quarter of the shortest corner spacing, within [2, 10] pixels.
  double spacing = std::numeric_limits<double>::infinity();
  for (int r = 0; r < pattern.rows; ++r)
    for (int c = 0; c + 1 < pattern.cols; ++c)
      spacing = std::min(spacing, double(cv::norm(corners[size_t(r * pattern.cols + c + 1)] -
                                                  corners[size_t(r * pattern.cols + c)])));
  const int half = std::clamp(int(spacing / 4.0), 2, 10);
  cv::cornerSubPix(gray, corners, cv::Size(half, half), cv::Size(-1, -1),
                   cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 50, 1e-3));
  PlateDetection out;
  for (size_t k = 0; k < corners.size(); ++k) {
    PlatePoint p;
    p.index = Eigen::Vector2i(int(k) % pattern.cols, int(k) / pattern.cols);
    p.px = Eigen::Vector2d(corners[k].x, corners[k].y);
    out.points.push_back(p);
  }
  normalise_indices(&out.points);
  return out;
}

}  // namespace

PlateDetection detect_plate(const cv::Mat& gray, const PlatePattern& pattern,
                            const PlateDetectOptions& options, const CameraModel* camera) {
  if (gray.empty()) throw std::invalid_argument("detect_plate: the image is empty");
  if (gray.type() != CV_8UC1)
    throw std::invalid_argument("detect_plate: the image must be CV_8UC1, got " +
                                cv::typeToString(gray.type()));
  validate(pattern);
  if (options.min_points < 4)
    throw std::invalid_argument("detect_plate: min_points must be at least 4, got " +
                                std::to_string(options.min_points));
  if (camera) camera->validate();
  return pattern.kind == PlatePattern::Kind::kCircles ? detect_circles(gray, pattern, options, camera)
                                                      : detect_chessboard(gray, pattern);
}

}  // namespace selfview::detect

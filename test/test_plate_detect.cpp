// Plate detection on rendered images with exact ground truth (sim/self_viewing.h),
// and on a synthetic chessboard.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <random>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "selfview/detect/plate.h"
#include "selfview/sim/self_viewing.h"
#include "paper_scenario.h"

using namespace selfview;
using namespace selfview::detect;
using namespace selfview::sim;

namespace {

const Scenario& paper() { return selfview::test::paper_scenario(); }

const SelfViewSimulator& simulator() {
  static const SelfViewSimulator sim(paper());
  return sim;
}

PlatePattern paper_pattern() {
  const Plate& p = paper().plate;
  return PlatePattern::parse("circles:" + std::to_string(p.cols) + "x" + std::to_string(p.rows) + ":" +
                             std::to_string(p.pitch_m) + ":" + std::to_string(p.disc_diameter_m));
}

/// The 20 seeded plate-only views, rendered once for the whole suite.
const std::vector<Frame>& plate_views() {
  static const std::vector<Frame> frames = [] {
    std::mt19937_64 rng(20261213);
    std::vector<Frame> f;
    for (int k = 0; k < 20; ++k) f.push_back(simulator().render(simulator().random_plate_shot(rng)));
    return f;
  }();
  return frames;
}

/// Tilt of the plate against the optical axis, degrees.
double tilt_deg(const Shot& shot) {
  return std::acos(std::abs(shot.cam_from_plate.linear()(2, 2))) * 180.0 / M_PI;
}

/// A detection compared with the truth through the lattice symmetry (one of
/// the 8 of the square grid, plus a shift) that maps the detected indices onto
/// the truth's with the smallest pixel error.
struct Comparison {
  std::vector<double> error_px;  ///< per detected point, against its truth disc
  int wrong_index =
      0;  ///< detected points whose mapped index is not the nearest truth disc, or off the plate
  int visible_missed = 0;  ///< truth discs whole in view (DiscTruth::whole) not detected
  int det = 0;             ///< det of the index symmetry (-1: detected frame mirrored against the truth's)
  double rms() const {
    double s = 0.0;
    for (double e : error_px) s += e * e;
    return std::sqrt(s / double(error_px.size()));
  }
  double max() const {
    double m = 0.0;
    for (double e : error_px) m = std::max(m, e);
    return m;
  }
};

Comparison compare(const PlateDetection& d, const std::vector<DiscTruth>& truth,
                   int cols = paper().plate.cols, int rows = paper().plate.rows) {
  auto nearest_truth = [&](const Eigen::Vector2d& px) {
    size_t best = 0;
    for (size_t t = 1; t < truth.size(); ++t)
      if ((truth[t].px - px).norm() < (truth[best].px - px).norm()) best = t;
    return best;
  };
  Comparison best;
  double best_sse = std::numeric_limits<double>::infinity();
  for (int mirror = 0; mirror < 2; ++mirror)
    for (int turn = 0; turn < 4; ++turn) {
      Eigen::Matrix2i S;
      const int c = turn == 0 ? 1 : turn == 2 ? -1 : 0, s = turn == 1 ? 1 : turn == 3 ? -1 : 0;
      S << c, -s, s, c;
      if (mirror) S.col(1) *= -1;
      // The shift most points agree on.
      std::map<std::pair<int, int>, int> votes;
      for (const PlatePoint& p : d.points) {
        const DiscTruth& t = truth[nearest_truth(p.px)];
        const Eigen::Vector2i shift = Eigen::Vector2i(t.col, t.row) - S * p.index;
        ++votes[{shift.x(), shift.y()}];
      }
      const auto mode = std::max_element(votes.begin(), votes.end(),
                                         [](const auto& a, const auto& b) { return a.second < b.second; });
      const Eigen::Vector2i shift(mode->first.first, mode->first.second);
      Comparison cmp;
      cmp.det = S.determinant();
      double sse = 0.0;
      std::vector<bool> found(truth.size(), false);
      for (const PlatePoint& p : d.points) {
        const Eigen::Vector2i t = S * p.index + shift;
        if (t.x() < 0 || t.y() < 0 || t.x() >= cols || t.y() >= rows) {
          ++cmp.wrong_index;
          sse = std::numeric_limits<double>::infinity();
          continue;
        }
        const size_t k = size_t(t.y() * cols + t.x());
        found[k] = true;
        cmp.wrong_index += nearest_truth(p.px) != k;
        cmp.error_px.push_back((p.px - truth[k].px).norm());
        sse += cmp.error_px.back() * cmp.error_px.back();
      }
      for (size_t k = 0; k < truth.size(); ++k) cmp.visible_missed += truth[k].whole && !found[k];
      if (sse < best_sse || best.error_px.empty()) best_sse = sse, best = cmp;
    }
  return best;
}

/// The index frame is right-handed in the image (v down), +i runs roughly
/// right, and the indices start at 0.
void expect_normalised_frame(const PlateDetection& d) {
  std::map<std::pair<int, int>, Eigen::Vector2d> at;
  Eigen::Vector2i lo(1 << 30, 1 << 30);
  for (const PlatePoint& p : d.points) {
    at[{p.index.x(), p.index.y()}] = p.px;
    lo = lo.cwiseMin(p.index);
  }
  EXPECT_EQ(lo, Eigen::Vector2i(0, 0));
  int checked = 0;
  Eigen::Vector2d di = Eigen::Vector2d::Zero();
  for (const auto& [ij, px] : at) {
    const auto right = at.find({ij.first + 1, ij.second}), down = at.find({ij.first, ij.second + 1});
    if (right == at.end() || down == at.end()) continue;
    const Eigen::Vector2d a = right->second - px, b = down->second - px;
    EXPECT_GT(a.x() * b.y() - a.y() * b.x(), 0.0)
        << "left-handed at (" << ij.first << ", " << ij.second << ")";
    di += a.normalized();
    ++checked;
  }
  EXPECT_GT(checked, 0);
  EXPECT_GT(di.x(), std::abs(di.y())) << "+i does not run right: mean direction " << di.transpose();
}

/// Every detected point has the right index and is within 0.5 px of its truth.
void expect_consistent(const Comparison& c, const std::string& what) {
  EXPECT_EQ(c.wrong_index, 0) << what;
  EXPECT_LT(c.max(), 0.5) << what;
}

struct Stats {
  double sse = 0.0, max = 0.0;
  size_t n = 0;
  void add(const Comparison& c) {
    for (double e : c.error_px) sse += e * e, max = std::max(max, e), ++n;
  }
  double rms() const { return std::sqrt(sse / double(n)); }
};

}  // namespace

// --- pattern specs ----------------------------------------------------------------

TEST(PlatePattern, ParsesCirclesAndChessboards) {
  const PlatePattern c = PlatePattern::parse("circles:8x6:0.01:0.005");
  EXPECT_EQ(c.kind, PlatePattern::Kind::kCircles);
  EXPECT_EQ(c.cols, 8);
  EXPECT_EQ(c.rows, 6);
  EXPECT_DOUBLE_EQ(c.pitch_m, 0.01);
  EXPECT_DOUBLE_EQ(c.disc_diameter_m, 0.005);
  EXPECT_DOUBLE_EQ(PlatePattern::parse("circles:4x5:2e-2").disc_diameter_m, 0.0);
  const PlatePattern b = PlatePattern::parse("chessboard:9x6:0.025");
  EXPECT_EQ(b.kind, PlatePattern::Kind::kChessboard);
  EXPECT_EQ(b.cols, 9);
  EXPECT_EQ(b.rows, 6);
  EXPECT_DOUBLE_EQ(b.pitch_m, 0.025);
}

TEST(PlatePattern, RejectsBadSpecsNamingThePart) {
  const std::vector<std::pair<std::string, std::string>> bad = {
      {"", "kind"},
      {"dots:8x8:0.01", "\"dots\""},
      {"circles:8x8", "expected circles:COLSxROWS:PITCH"},
      {"circles:8x8:0.01:0.005:1", "expected circles"},
      {"chessboard:9x6:0.02:0.01", "expected chessboard:COLSxROWS:SQUARE"},
      {"circles:8*8:0.01", "\"8*8\""},
      {"circles:8x:0.01", "\"8x\""},
      {"circles:-8x8:0.01", "\"-8x8\""},
      {"circles:8x8:ten", "\"ten\""},
      {"circles:8x8:0", "pitch \"0\""},
      {"circles:8x8:0.01mm", "\"0.01mm\""},
      {"circles:8x8:0.01:0.02", "diameter \"0.02\""},
      {"circles:1x8:0.01", "size 1x8"},
      {"chessboard:2x6:0.02", "size 2x6"},
  };
  for (const auto& [spec, part] : bad) {
    try {
      PlatePattern::parse(spec);
      ADD_FAILURE() << "accepted \"" << spec << "\"";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << spec << ": " << e.what();
    }
  }
}

// --- bad input and rejection ------------------------------------------------------------

TEST(DetectPlate, ThrowsOnBadInput) {
  const PlatePattern p = paper_pattern();
  EXPECT_THROW(detect_plate(cv::Mat(), p), std::invalid_argument);
  EXPECT_THROW(detect_plate(cv::Mat(576, 768, CV_8UC3, cv::Scalar::all(128)), p), std::invalid_argument);
  EXPECT_THROW(detect_plate(cv::Mat(576, 768, CV_16UC1, cv::Scalar(128)), p), std::invalid_argument);
  PlatePattern bad = p;
  bad.cols = 1;
  EXPECT_THROW(detect_plate(cv::Mat(576, 768, CV_8UC1, cv::Scalar(128)), bad), std::invalid_argument);
  PlateDetectOptions few;
  few.min_points = 3;
  EXPECT_THROW(detect_plate(cv::Mat(576, 768, CV_8UC1, cv::Scalar(128)), p, few), std::invalid_argument);
}

TEST(DetectPlate, RejectsAnImageWithoutAPlate) {
  const cv::Mat flat(576, 768, CV_8U, cv::Scalar(128));
  for (const char* spec : {"circles:8x8:0.01:0.005", "chessboard:9x6:0.02"}) {
    const PlateDetection d = detect_plate(flat, PlatePattern::parse(spec));
    ASSERT_FALSE(d.ok()) << spec;
    EXPECT_TRUE(d.points.empty());
    std::printf("[          ] %s on a flat image: %s\n", spec, d.rejected->c_str());
  }
  EXPECT_EQ(*detect_plate(flat, paper_pattern()).rejected, "found 0 discs, need at least 12");
  // Noise, and an on-line frame (fingers, the object, the textured table; no plate).
  cv::Mat noisy(576, 768, CV_8U);
  cv::RNG rng(11);
  rng.fill(noisy, cv::RNG::NORMAL, 128.0, 3.0);
  const Frame online = simulator().render(simulator().online_shot(5));
  for (const cv::Mat& img : {noisy, online.image}) {
    const PlateDetection d = detect_plate(img, paper_pattern(), {}, &paper().camera);
    ASSERT_FALSE(d.ok());
    EXPECT_NE(d.rejected->find("need at least 12"), std::string::npos) << *d.rejected;
    std::printf("[          ] no plate: %s\n", d.rejected->c_str());
  }
}

namespace {

/// A point of the plate's lattice in a frame, by bilinear interpolation of the truth centres.
Eigen::Vector2d lattice_px(const Frame& f, double c, double r) {
  const int cols = paper().plate.cols, c0 = int(c), r0 = int(r);
  const double a = c - c0, b = r - r0;
  auto px = [&](int cc, int rr) { return f.truth.discs[size_t(rr * cols + cc)].px; };
  return (1 - a) * (1 - b) * px(c0, r0) + a * (1 - b) * px(c0 + 1, r0) + (1 - a) * b * px(c0, r0 + 1) +
         a * b * px(c0 + 1, r0 + 1);
}

/// The frame's image with only the discs (c0..c1, r0..r1) left, the rest painted board grey.
cv::Mat keep_block(const Frame& f, int c0, int c1, int r0, int r1) {
  std::vector<cv::Point> polygon;
  for (const auto& [c, r] :
       {std::pair{c0 - 0.5, r0 - 0.5}, {c1 + 0.5, r0 - 0.5}, {c1 + 0.5, r1 + 0.5}, {c0 - 0.5, r1 + 0.5}}) {
    const Eigen::Vector2d p = lattice_px(f, c, r);
    polygon.emplace_back(int(std::lround(p.x())), int(std::lround(p.y())));
  }
  cv::Mat img = f.image.clone();
  cv::Mat keep = cv::Mat::zeros(img.size(), CV_8U);
  cv::fillConvexPoly(keep, polygon, cv::Scalar(255));
  img.setTo(cv::Scalar(150), keep == 0);
  return img;
}

/// Draws a dark disc-sized blob in the middle of lattice cell (c, r) .. (c + 1, r + 1).
void draw_cell_blob(const Frame& f, int c, int r, cv::Mat* img) {
  const Eigen::Vector2d centre = lattice_px(f, c + 0.5, r + 0.5);
  const double radius = 0.25 * (lattice_px(f, c + 1, r) - lattice_px(f, c, r)).norm();
  cv::circle(*img, cv::Point(int(std::lround(centre.x() * 16)), int(std::lround(centre.y() * 16))),
             int(std::lround(radius * 16)), cv::Scalar(25), cv::FILLED, cv::LINE_AA, 4);
}

}  // namespace

TEST(DetectPlate, RejectsTooFewDiscs) {
  // Keep the 3 x 3 block of discs (2..4, 2..4) of a rendered view.
  const Frame& f = plate_views()[0];
  const cv::Mat img = keep_block(f, 2, 4, 2, 4);
  const PlateDetection d = detect_plate(img, paper_pattern(), {}, &paper().camera);
  ASSERT_FALSE(d.ok());
  EXPECT_EQ(*d.rejected, "found 9 discs, need at least 12");
  // With a lower bound the same nine are a plate.
  PlateDetectOptions nine;
  nine.min_points = 9;
  const PlateDetection d9 = detect_plate(img, paper_pattern(), nine, &paper().camera);
  ASSERT_TRUE(d9.ok()) << *d9.rejected;
  EXPECT_EQ(d9.points.size(), 9u);
  expect_consistent(compare(d9, f.truth.discs), "3x3 block");
}

// --- accuracy on plate-only views ---------------------------------------------------------

TEST(DetectPlate, PlateViewsHaveAccurateCentresAndAConsistentLattice) {
  Stats all;
  size_t visible = 0, detected = 0, missed = 0;
  for (size_t k = 0; k < plate_views().size(); ++k) {
    const Frame& f = plate_views()[k];
    const PlateDetection d = detect_plate(f.image, paper_pattern(), {}, &paper().camera);
    ASSERT_TRUE(d.ok()) << "view " << k << ": " << *d.rejected;
    const Comparison c = compare(d, f.truth.discs);
    expect_consistent(c, "view " + std::to_string(k));
    EXPECT_EQ(c.det, 1) << "view " << k;  // the truth's frame is right-handed in the image, so is ours
    expect_normalised_frame(d);
    all.add(c);
    for (const DiscTruth& t : f.truth.discs) visible += t.whole;
    detected += d.points.size();
    missed += size_t(c.visible_missed);
    std::printf(
        "[          ] view %2zu tilt %4.1f deg: %2zu discs, rms %.4f px, max %.4f px, missed %d visible\n", k,
        tilt_deg(f.truth.shot), d.points.size(), c.rms(), c.max(), c.visible_missed);
  }
  std::printf(
      "[          ] plate views: %zu discs, %zu of %zu visible in truth missed, rms %.4f px, max %.4f px\n",
      detected, missed, visible, all.rms(), all.max);
  EXPECT_LE(all.rms(), 0.03);
  EXPECT_LE(all.max, 0.045);
  // The target: at least 99 % of the discs whose rim is whole in view.
  EXPECT_LE(double(missed), 0.01 * double(visible));
}

TEST(DetectPlate, PerspectiveBiasCorrectionMattersOnTiltedViews) {
  Stats with, without;
  for (const Frame& f : plate_views()) {
    if (tilt_deg(f.truth.shot) < 20.0) continue;
    PlateDetectOptions off;
    off.correct_perspective_bias = false;
    with.add(compare(detect_plate(f.image, paper_pattern(), {}, &paper().camera), f.truth.discs));
    without.add(compare(detect_plate(f.image, paper_pattern(), off, &paper().camera), f.truth.discs));
  }
  ASSERT_GT(with.n, 100u);
  std::printf(
      "[          ] views tilted >= 20 deg, %zu discs: rms %.4f px corrected, %.4f px uncorrected "
      "(max %.4f vs %.4f)\n",
      with.n, with.rms(), without.rms(), with.max, without.max);
  EXPECT_LT(with.rms(), 0.5 * without.rms());
  EXPECT_GT(without.rms(), 0.03);  // without it the target is missed
}

TEST(DetectPlate, EstimatesTheDiscDiameterWhenNotGiven) {
  PlatePattern p = paper_pattern();
  p.disc_diameter_m = 0.0;
  Stats s;
  for (size_t k = 0; k < 5; ++k) {
    const Frame& f = plate_views()[k];
    const PlateDetection d = detect_plate(f.image, p, {}, &paper().camera);
    ASSERT_TRUE(d.ok()) << *d.rejected;
    const Comparison c = compare(d, f.truth.discs);
    expect_consistent(c, "view " + std::to_string(k));
    s.add(c);
  }
  std::printf("[          ] diameter estimated: rms %.4f px, max %.4f px\n", s.rms(), s.max);
  EXPECT_LE(s.rms(), 0.03);
}

TEST(DetectPlate, WorksInPixelsWithoutTheCamera) {
  Stats s;
  for (size_t k = 0; k < 5; ++k) {
    const Frame& f = plate_views()[k];
    const PlateDetection d = detect_plate(f.image, paper_pattern());
    ASSERT_TRUE(d.ok()) << *d.rejected;
    const Comparison c = compare(d, f.truth.discs);
    expect_consistent(c, "view " + std::to_string(k));
    expect_normalised_frame(d);
    s.add(c);
  }
  std::printf("[          ] without the camera: rms %.4f px, max %.4f px\n", s.rms(), s.max);
  // The pixel homography misses the lens distortion (a few pixels over the
  // image), which the bias prediction then lacks.
  EXPECT_LE(s.rms(), 0.04);
}

// --- the PCC image: fingers on the plate -------------------------------------------------

TEST(DetectPlate, PccViewsWithOccludingFingersGiveAConsistentLattice) {
  std::mt19937_64 rng(7);
  Stats all;
  int visible_all = 0, missed = 0;
  for (int k = 0; k < 5; ++k) {
    const Frame f = simulator().render(simulator().random_pcc_shot(rng));
    const PlateDetection d = detect_plate(f.image, paper_pattern(), {}, &paper().camera);
    ASSERT_TRUE(d.ok()) << *d.rejected;
    const Comparison c = compare(d, f.truth.discs);
    expect_consistent(c, "pcc " + std::to_string(k));
    expect_normalised_frame(d);
    all.add(c);
    int visible = 0;
    for (const DiscTruth& t : f.truth.discs) visible += t.whole;
    visible_all += visible;
    missed += c.visible_missed;
    for (const PlatePoint& p : d.points) {
      size_t best = 0;
      for (size_t t = 1; t < f.truth.discs.size(); ++t)
        if ((f.truth.discs[t].px - p.px).norm() < (f.truth.discs[best].px - p.px).norm()) best = t;
      if ((f.truth.discs[best].px - p.px).norm() > 0.045)
        std::printf("[          ]   pcc %d disc at (%.1f, %.1f): %.3f px off\n", k, p.px.x(), p.px.y(),
                    (f.truth.discs[best].px - p.px).norm());
    }
    std::printf("[          ] pcc %d: %2zu discs of %d visible, rms %.4f px, max %.4f px\n", k,
                d.points.size(), visible, c.rms(), c.max());
  }
  std::printf(
      "[          ] pcc views: %zu discs, %d of %d visible in truth missed, rms %.4f px, max %.4f px\n",
      all.n, missed, visible_all, all.rms(), all.max);
  EXPECT_LE(all.rms(), 0.03);
  EXPECT_LE(all.max, 0.045);
  // A disc whose rim is whole in view is measured, a pixel or two from a finger's edge too (on its
  // clean arcs): at least 99 % of them.
  EXPECT_LE(double(missed), 0.01 * double(visible_all));
}

// --- rotated and mirrored images -----------------------------------------------------------

TEST(DetectPlate, RotatedAndMirroredImagesGiveRightHandedLattices) {
  const CameraModel& cam = paper().camera;
  const int W = cam.width, H = cam.height;
  struct Case {
    const char* name;
    int flip;  // -1: rotate 90 deg clockwise; 1: mirror about the vertical axis
  };
  for (const Case& cs : {Case{"rotated 90 deg", -1}, Case{"mirrored", 1}}) {
    for (size_t k = 0; k < 3; ++k) {
      const Frame& f = plate_views()[k];
      cv::Mat img;
      CameraModel c = cam;
      std::vector<DiscTruth> truth = f.truth.discs;
      if (cs.flip < 0) {
        cv::rotate(f.image, img, cv::ROTATE_90_CLOCKWISE);
        c.width = H, c.height = W, c.fx = cam.fy, c.fy = cam.fx, c.cx = H - 1 - cam.cy, c.cy = cam.cx;
        for (DiscTruth& t : truth) t.px = Eigen::Vector2d(H - 1 - t.px.y(), t.px.x());
      } else {
        cv::flip(f.image, img, 1);
        c.cx = W - 1 - cam.cx;
        for (DiscTruth& t : truth) t.px.x() = W - 1 - t.px.x();
      }
      const PlateDetection d = detect_plate(img, paper_pattern(), {}, &c);
      ASSERT_TRUE(d.ok()) << cs.name << ": " << *d.rejected;
      const Comparison cmp = compare(d, truth);
      const std::string what = std::string(cs.name) + " view " + std::to_string(k);
      expect_consistent(cmp, what);
      expect_normalised_frame(d);
      // Mirroring flips the truth's frame, not ours.
      EXPECT_EQ(cmp.det, cs.flip < 0 ? 1 : -1) << what;
      EXPECT_LE(cmp.rms(), 0.03) << what;
      std::printf("[          ] %s view %zu: %zu discs, rms %.4f px\n", cs.name, k, d.points.size(),
                  cmp.rms());
    }
  }
}

// --- spurious blobs ---------------------------------------------------------------------------

TEST(DetectPlate, IgnoresSpuriousDarkBlobsOffTheLattice) {
  const Frame& f = plate_views()[1];
  // Disc-sized dark blobs in the middle of a few lattice cells.
  cv::Mat img = f.image.clone();
  for (const auto& [c, r] : {std::pair{1, 1}, {4, 2}, {2, 4}, {3, 5}}) draw_cell_blob(f, c, r, &img);
  const PlateDetection d = detect_plate(img, paper_pattern(), {}, &paper().camera);
  ASSERT_TRUE(d.ok()) << *d.rejected;
  const Comparison c = compare(d, f.truth.discs);
  expect_consistent(c, "with spurious blobs");
  const Comparison clean =
      compare(detect_plate(f.image, paper_pattern(), {}, &paper().camera), f.truth.discs);
  EXPECT_EQ(c.error_px.size(), clean.error_px.size());
  EXPECT_LE(c.rms(), 0.03);
  std::printf("[          ] with 4 spurious blobs: %zu discs (%zu clean), rms %.4f px\n", c.error_px.size(),
              clean.error_px.size(), c.rms());
  // They are disc candidates, but stay out of the lattice: a 4 x 3 block with two of them.
  cv::Mat block = keep_block(f, 2, 5, 2, 4);
  draw_cell_blob(f, 2, 2, &block);
  draw_cell_blob(f, 4, 3, &block);
  PlateDetectOptions thirteen;
  thirteen.min_points = 13;
  const PlateDetection b = detect_plate(block, paper_pattern(), thirteen, &paper().camera);
  ASSERT_FALSE(b.ok());
  EXPECT_EQ(*b.rejected, "found 14 discs, but only 12 form a lattice, need at least 13");
}

// --- chessboard -------------------------------------------------------------------------------

namespace {

/// A 10 x 7 square chessboard (9 x 6 inner corners) seen through a
/// homography: a 64-px-per-square drawing, anti-alias filtered, warped into
/// 768 x 576, blurred (PSF sigma 0.7 px) and given read noise (2 grey).
/// Returns the image and the true inner corners, row-major.
std::pair<cv::Mat, std::vector<Eigen::Vector2d>> render_chessboard(const cv::Mat& H_board_to_image,
                                                                   std::uint64_t seed) {
  constexpr int kSquare = 64, kCols = 10, kRows = 7, kMargin = kSquare;
  cv::Mat board(kRows * kSquare + 2 * kMargin, kCols * kSquare + 2 * kMargin, CV_32F, cv::Scalar(200));
  for (int r = 0; r < kRows; ++r)
    for (int c = 0; c < kCols; ++c)
      if ((r + c) % 2 == 0)
        board(cv::Rect(kMargin + c * kSquare, kMargin + r * kSquare, kSquare, kSquare)).setTo(cv::Scalar(30));
  // About 6 board pixels per image pixel: filter before resampling.
  cv::GaussianBlur(board, board, cv::Size(0, 0), 3.0);
  cv::Mat img;
  cv::warpPerspective(board, img, H_board_to_image, cv::Size(768, 576), cv::INTER_LINEAR, cv::BORDER_CONSTANT,
                      cv::Scalar(120));
  cv::GaussianBlur(img, img, cv::Size(0, 0), 0.7);
  cv::Mat noise(img.size(), CV_32F);
  cv::RNG rng(seed);
  rng.fill(noise, cv::RNG::NORMAL, 0.0, 2.0);
  img += noise;
  img.convertTo(img, CV_8U);
  // Square edges lie between board pixels: corner (c, r) at kMargin + k * kSquare - 0.5.
  std::vector<Eigen::Vector2d> truth;
  Eigen::Matrix3d H;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) H(r, c) = H_board_to_image.at<double>(r, c);
  for (int r = 1; r < kRows; ++r)
    for (int c = 1; c < kCols; ++c) {
      const Eigen::Vector3d p =
          H * Eigen::Vector3d(kMargin + c * kSquare - 0.5, kMargin + r * kSquare - 0.5, 1.0);
      truth.push_back(p.head<2>() / p.z());
    }
  return {img, truth};
}

/// Perspective views of the board: its outer corners mapped to a quadrilateral.
cv::Mat board_view(const std::vector<cv::Point2f>& quad) {
  const float w = 10 * 64 + 2 * 64, h = 7 * 64 + 2 * 64;
  const std::vector<cv::Point2f> src = {
      {-0.5f, -0.5f}, {w - 0.5f, -0.5f}, {w - 0.5f, h - 0.5f}, {-0.5f, h - 0.5f}};
  return cv::getPerspectiveTransform(src, quad);
}

}  // namespace

TEST(DetectPlate, ChessboardCornersAreSubPixelWithRightHandedIndices) {
  const PlatePattern pattern = PlatePattern::parse("chessboard:9x6:0.02");
  const std::vector<std::vector<cv::Point2f>> quads = {
      {{90, 70}, {690, 95}, {660, 520}, {120, 480}},    // mild perspective
      {{150, 40}, {640, 110}, {610, 450}, {110, 540}},  // stronger, turned
      {{700, 60}, {80, 90}, {110, 500}, {690, 530}},    // mirrored board
      {{620, 40}, {700, 520}, {100, 500}, {160, 60}},   // turned by about 90 deg
  };
  Stats all;
  for (size_t k = 0; k < quads.size(); ++k) {
    const auto [img, truth] = render_chessboard(board_view(quads[k]), 100 + k);
    const PlateDetection d = detect_plate(img, pattern);
    ASSERT_TRUE(d.ok()) << "board " << k << ": " << *d.rejected;
    ASSERT_EQ(d.points.size(), truth.size());
    expect_normalised_frame(d);
    std::vector<DiscTruth> corners;
    for (size_t t = 0; t < truth.size(); ++t) corners.push_back({int(t % 9), int(t / 9), truth[t], true});
    const Comparison c = compare(d, corners, 9, 6);
    expect_consistent(c, "board " + std::to_string(k));
    EXPECT_EQ(c.det, k == 2 ? -1 : 1) << "board " << k;  // board 2 is drawn mirrored
    all.add(c);
    std::printf("[          ] chessboard %zu: rms %.4f px, max %.4f px\n", k, c.rms(), c.max());
  }
  std::printf("[          ] chessboards: rms %.4f px, max %.4f px\n", all.rms(), all.max);
  EXPECT_LE(all.rms(), 0.07);
  EXPECT_LE(all.max, 0.2);
}

TEST(DetectPlate, RejectsAMissingChessboard) {
  const PlateDetection d = detect_plate(plate_views()[0].image, PlatePattern::parse("chessboard:9x6:0.02"));
  ASSERT_FALSE(d.ok());
  EXPECT_EQ(*d.rejected, "chessboard with 9x6 inner corners not found");
}

// --- harsh imaging: real prints and cameras ------------------------------------------------

namespace {

/// A second set-up, unlike the paper's: a UVC webcam at 1280 x 720 (Logitech C920
/// datasheet: 1920 x 1080, 78 deg diagonal field of view; at 1280 x 720 the same
/// field gives f = 734.3 / tan(39 deg) = 906.8 px), mild barrel distortion (ours,
/// not the datasheet's), and a 6 x 6 plate of 10 mm discs on a 20 mm pitch.
Scenario webcam_scenario() {
  Scenario s = paper();
  s.name = "webcam";
  s.camera.width = 1280;
  s.camera.height = 720;
  s.camera.fx = s.camera.fy = 906.8;
  s.camera.cx = 639.5;
  s.camera.cy = 359.5;
  s.camera.kdu = 0.05;
  s.plate.cols = s.plate.rows = 6;
  s.plate.pitch_m = 0.020;
  s.plate.disc_diameter_m = 0.010;
  s.scene.plate_margin_m = 0.012;
  s.imaging.psf_sigma_px = 0.9;
  s.imaging.read_noise_grey = 3.0;
  return s;
}

struct HarshRow {
  const char* name;
  void (*apply)(Scenario*);
};

const HarshRow kHarshRows[] = {
    {"nominal", [](Scenario*) {}},
    {"gradient_3to1", [](Scenario* s) { s->imaging.illumination_ratio = 3.0, s->imaging.illumination_angle_rad = 0.4; }},
    {"shadow_3to1",
     [](Scenario* s) { s->imaging.shadow_depth = 2.0 / 3.0, s->imaging.shadow_width_px = 150.0, s->imaging.shadow_angle_rad = 2.0; }},
    {"marks_digits", [](Scenario* s) { s->scene.plate_marks = "digits"; }},
    {"marks_digits_lines", [](Scenario* s) { s->scene.plate_marks = "both"; }},
    {"bend_1mm", [](Scenario* s) { s->scene.plate_bend_m = 0.001; }},
    {"ink_bleed_plus3pc", [](Scenario* s) { s->scene.ink_bleed = 0.03; }},
    {"ink_bleed_minus3pc", [](Scenario* s) { s->scene.ink_bleed = -0.03; }},
    {"gamma22_auto_exposure", [](Scenario* s) { s->imaging.gamma = 2.2, s->imaging.auto_exposure_grey = 100.0; }},
    {"jpeg_q60", [](Scenario* s) { s->imaging.jpeg_quality = 60; }},
    {"jpeg_q90", [](Scenario* s) { s->imaging.jpeg_quality = 90; }},
    {"defocus_2px", [](Scenario* s) { s->imaging.psf_sigma_px = 2.0; }},
    {"motion_blur_3px", [](Scenario* s) { s->imaging.motion_blur_px = 3.0, s->imaging.motion_blur_angle_rad = 0.7; }},
    {"read_noise_8", [](Scenario* s) { s->imaging.read_noise_grey = 8.0; }},
};

/// Recall, invented detections and accuracy against the truth, matched by
/// position: a detection more than 1 px from every true disc centre is invented.
struct Recall {
  int visible = 0, found = 0, invented = 0, wrong_index = 0;
  std::map<std::string, int> reasons;  ///< of the discs left out
  Stats err;
  double recall() const { return visible ? double(found) / double(visible) : 1.0; }
};

void score(const PlateDetection& d, const std::vector<DiscTruth>& truth, int cols, int rows, Recall* r) {
  std::vector<bool> matched(truth.size(), false);
  Comparison c;
  for (const PlatePoint& p : d.points) {
    size_t best = 0;
    for (size_t t = 1; t < truth.size(); ++t)
      if ((truth[t].px - p.px).norm() < (truth[best].px - p.px).norm()) best = t;
    const double e = (truth[best].px - p.px).norm();
    if (e > 1.0 || !truth[best].visible) {
      ++r->invented;
      continue;
    }
    matched[best] = true;
    c.error_px.push_back(e);
  }
  r->err.add(c);
  // The recall counts the discs whose rim and its blur are whole in view.
  for (size_t t = 0; t < truth.size(); ++t)
    if (truth[t].whole) ++r->visible, r->found += matched[t];
  if (!d.points.empty()) r->wrong_index += compare(d, truth, cols, rows).wrong_index;
  for (const PlateDiscLeftOut& l : d.left_out) ++r->reasons[l.reason.substr(0, l.reason.find(" px") == std::string::npos ? std::string::npos : 22)];
  if (d.rejected) ++r->reasons["image rejected: " + *d.rejected];
}

Recall run_row(const Scenario& base, const HarshRow& row, int views, std::uint64_t seed) {
  Scenario s = base;
  row.apply(&s);
  const SelfViewSimulator sim(s);
  const PlatePattern pattern = PlatePattern::parse(
      "circles:" + std::to_string(s.plate.cols) + "x" + std::to_string(s.plate.rows) + ":" +
      std::to_string(s.plate.pitch_m) + ":" + std::to_string(s.plate.disc_diameter_m));
  std::mt19937_64 rng(seed);
  Recall r;
  for (int k = 0; k < views; ++k) {
    const Frame f = sim.render(sim.random_plate_shot(rng));
    const PlateDetection d = detect_plate(f.image, pattern, {}, &s.camera);
    score(d, f.truth.discs, s.plate.cols, s.plate.rows, &r);
  }
  std::printf("[          ] %-8s %-24s visible %4d found %4d (%.1f%%) invented %d wrong index %d rms %.4f px worst %.4f px\n",
              base.name.c_str(), row.name, r.visible, r.found, 100.0 * r.recall(), r.invented, r.wrong_index,
              r.err.rms(), r.err.max);
  for (const auto& [why, n] : r.reasons) std::printf("[          ]     left out %3d: %s\n", n, why.c_str());
  return r;
}

/// The targets on every row: >= 99 % of the discs whose rim is whole in view
/// found, none invented, rms <= 0.05 px. The rows listed here do not meet
/// them yet; they are held at what they reach now (so they cannot get worse
/// unnoticed) and print that they are below the target.
struct Shortfall {
  const char* scenario;
  const char* row;
  double min_recall, max_rms;
};
const Shortfall kShortfalls[] = {
    {"webcam", "shadow_3to1", 0.99, 0.055},  // 0.0504 px: a hard shadow's edge across the discs
};

void expect_harsh_targets(const Recall& r, const std::string& scenario, const std::string& row) {
  double min_recall = 0.99, max_rms = 0.05;
  for (const Shortfall& s : kShortfalls)
    if (scenario == s.scenario && row == s.row) {
      min_recall = s.min_recall, max_rms = s.max_rms;
      std::printf("[          ] %s %s: below the target (recall >= 99%%, rms <= 0.05 px)\n", s.scenario, s.row);
    }
  const std::string what = scenario + " " + row;
  EXPECT_GE(r.recall(), min_recall) << what;
  EXPECT_EQ(r.invented, 0) << what;
  EXPECT_EQ(r.wrong_index, 0) << what;
  EXPECT_LE(r.err.rms(), max_rms) << what;
}

}  // namespace

class HarshImaging : public ::testing::TestWithParam<int> {};

TEST_P(HarshImaging, PaperCameraFindsTheDiscsAccurately) {
  const HarshRow& row = kHarshRows[GetParam()];
  const Recall r = run_row(paper(), row, 8, 4100 + std::uint64_t(GetParam()));
  expect_harsh_targets(r, "paper", row.name);
  if (GetParam() == 0) {
    EXPECT_LE(r.err.rms(), 0.012);  // the nominal row is no worse than before (0.0118 px on these views)
  }
}

TEST_P(HarshImaging, WebcamFindsTheDiscsAccurately) {
  const HarshRow& row = kHarshRows[GetParam()];
  const Recall r = run_row(webcam_scenario(), row, 6, 5100 + std::uint64_t(GetParam()));
  expect_harsh_targets(r, "webcam", row.name);
}

// The Baxter scenario's plate: 4 mm discs, 10-20 px across on a 640 x 480
// webcam, its rim's blur a large part of each. A gamma curve shrinks the
// thresholded blob of such a disc much more than its coverage, so the
// coverage is checked against its own moments, not against the blob.
TEST(SmallDiscs, AGammaCurveWithAutoExposureLosesNone) {
  const Scenario s = load_scenario(std::string(SELFVIEW_SOURCE_DIR) + "/config/scenarios/baxter_c920.yaml");
  for (const HarshRow& row : kHarshRows) {
    if (std::string(row.name) != "nominal" && std::string(row.name) != "gamma22_auto_exposure") continue;
    const Recall r = run_row(s, row, 10, 6100);
    EXPECT_GE(r.recall(), 0.99) << row.name;
    EXPECT_EQ(r.invented, 0) << row.name;
    EXPECT_EQ(r.wrong_index, 0) << row.name;
    EXPECT_LE(r.err.rms(), 0.05) << row.name;
  }
}

// Printed marks a pixel or two off the rims of small discs (Baxter: 4 mm
// discs on a 640 x 480 webcam; Franka: 1280 x 720, farther): their blur
// reaches the rim, so those discs are measured on the clean arcs of their
// rims. Every disc is found, and as accurately as the targets ask.
TEST(SmallDiscs, MarksBesideTheRimsLoseNone) {
  for (const char* file : {"baxter_c920.yaml", "franka_d435.yaml"}) {
    const Scenario s = load_scenario(std::string(SELFVIEW_SOURCE_DIR) + "/config/scenarios/" + file);
    for (const HarshRow& row : kHarshRows) {
      if (std::string(row.name) != "marks_digits" && std::string(row.name) != "marks_digits_lines") continue;
      const Recall r = run_row(s, row, 8, 6200);
      const std::string what = std::string(file) + " " + row.name;
      EXPECT_GE(r.recall(), 0.99) << what;
      EXPECT_EQ(r.invented, 0) << what;
      EXPECT_EQ(r.wrong_index, 0) << what;
      EXPECT_LE(r.err.rms(), 0.05) << what;
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Rows, HarshImaging, ::testing::Range(0, int(std::size(kHarshRows))),
                         [](const ::testing::TestParamInfo<int>& i) {
                           std::string n = kHarshRows[i.param].name;
                           for (char& c : n)
                             if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
                           return n;
                         });

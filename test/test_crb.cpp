// The Cramér-Rao bounds of eval/crb.h: the line-spread energy against its
// closed forms, the corner and disc bounds against their closed forms, and
// both bounds against the scatter of the maximum-likelihood estimator (an
// exact-model Gauss-Newton fit) on synthetic blurred edges with Gaussian noise,
// over seeded trials: an efficient estimator's rms meets the bound.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include <Eigen/Dense>
#include <opencv2/core.hpp>

#include "selfview/detect/plate.h"
#include "selfview/eval/crb.h"

namespace se = selfview::eval;

namespace {

double Phi(double x) { return 0.5 * std::erfc(-x / std::sqrt(2.0)); }
double phi(double x) { return std::exp(-0.5 * x * x) / std::sqrt(2.0 * M_PI); }

/// A blurred step b + c Phi(d / sigma), d the signed distance of a pixel
/// centre from an edge; point-sampled (the bound with pixel_box = false).
struct Photometry {
  double b = 40.0, c = 60.0, sigma = 0.8, noise_sd = 2.0;
};

/// The pixels of one edge leaving the corner: t in [t0, t1] along it and
/// within 4 sigma + 1 of it (chosen from the truth, not from the noise).
std::vector<Eigen::Vector2d> edge_pixels(const Eigen::Vector2d& corner, const Eigen::Vector2d& dir, double t0,
                                         double t1, double sigma) {
  const Eigen::Vector2d n(-dir.y(), dir.x());
  const double half = 4.0 * sigma + 1.0;
  std::vector<Eigen::Vector2d> px;
  const double R = t1 + half + 2.0;
  for (int v = int(std::floor(corner.y() - R)); v <= int(std::ceil(corner.y() + R)); ++v)
    for (int u = int(std::floor(corner.x() - R)); u <= int(std::ceil(corner.x() + R)); ++u) {
      const Eigen::Vector2d x(u, v), r = x - corner;
      const double t = r.dot(dir), d = r.dot(n);
      if (t >= t0 && t <= t1 && std::abs(d) <= half) px.push_back(x);
    }
  return px;
}

/// ML fit of a line (a point on it at the corner's foot and its angle) to
/// noisy samples of the blurred step: Gauss-Newton from the truth (the noise
/// is small), on offset rho (along the true normal) and angle.
void fit_line(const std::vector<Eigen::Vector2d>& px, const std::vector<double>& grey, const Photometry& ph,
              const Eigen::Vector2d& corner, double angle, double* rho_out, double* angle_out) {
  double rho = 0.0, a = angle;
  for (int it = 0; it < 12; ++it) {
    const Eigen::Vector2d dir(std::cos(a), std::sin(a)), n(-dir.y(), dir.x());
    const Eigen::Vector2d n0(-std::sin(angle), std::cos(angle));
    const Eigen::Vector2d foot = corner + rho * n0;  // the line passes through foot with direction dir
    Eigen::Matrix2d H = Eigen::Matrix2d::Zero();
    Eigen::Vector2d g = Eigen::Vector2d::Zero();
    for (size_t i = 0; i < px.size(); ++i) {
      const Eigen::Vector2d r = px[i] - foot;
      const double d = r.dot(n);
      const double model = ph.b + ph.c * Phi(d / ph.sigma);
      const double dm_dd = ph.c * phi(d / ph.sigma) / ph.sigma;
      // d = (x - corner - rho n0) . n(a): dd/drho = -n0 . n, dd/da = -(x - foot) . dir
      const Eigen::Vector2d Jrow(dm_dd * -n0.dot(n), dm_dd * -r.dot(dir));
      H += Jrow * Jrow.transpose();
      g += Jrow * (grey[i] - model);
    }
    const Eigen::Vector2d step = H.ldlt().solve(g);
    rho += step.x(), a += step.y();
    if (step.norm() < 1e-10) break;
  }
  *rho_out = rho, *angle_out = a;
}

/// The corner of two fitted lines.
Eigen::Vector2d intersect(const Eigen::Vector2d& p1, double a1, const Eigen::Vector2d& p2, double a2) {
  const Eigen::Vector2d d1(std::cos(a1), std::sin(a1)), d2(std::cos(a2), std::sin(a2));
  Eigen::Matrix2d A;
  A << d1, -d2;
  const Eigen::Vector2d st = A.partialPivLu().solve(p2 - p1);
  return p1 + st.x() * d1;
}

struct Scatter {
  Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
  double rms = 0.0;
};

/// The ML corner's scatter over `trials` seeded images of a corner with edges
/// at angles a1, a2 (from the corner), each over [t0, t1].
Scatter corner_scatter(double a1, double a2, double t0, double t1, const Photometry& ph, int trials,
                       std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> sub(0.0, 1.0);
  std::normal_distribution<double> noise(0.0, ph.noise_sd);
  Scatter s;
  for (int k = 0; k < trials; ++k) {
    const Eigen::Vector2d corner(50.0 + sub(rng), 50.0 + sub(rng));
    Eigen::Vector2d foot[2];
    double fitted[2];
    const double angles[2] = {a1, a2};
    for (int e = 0; e < 2; ++e) {
      const Eigen::Vector2d dir(std::cos(angles[e]), std::sin(angles[e])), n(-dir.y(), dir.x());
      // The dark side on the left of the edge for one, the right for the other: the sign of c does not matter.
      const auto px = edge_pixels(corner, dir, t0, t1, ph.sigma);
      std::vector<double> grey(px.size());
      for (size_t i = 0; i < px.size(); ++i)
        grey[i] = ph.b + ph.c * Phi((px[i] - corner).dot(n) / ph.sigma) + noise(rng);
      double rho = 0.0;
      fit_line(px, grey, ph, corner, angles[e], &rho, &fitted[e]);
      foot[e] = corner + rho * n;
    }
    const Eigen::Vector2d err = intersect(foot[0], fitted[0], foot[1], fitted[1]) - corner;
    s.cov += err * err.transpose();
  }
  s.cov /= trials;
  s.rms = std::sqrt(s.cov.trace());
  return s;
}

se::EdgeEvidence evidence(double angle, double t0, double t1, const Photometry& ph) {
  se::EdgeEvidence e;
  e.dir = Eigen::Vector2d(std::cos(angle), std::sin(angle));
  e.t0_px = t0, e.t1_px = t1;
  e.contrast_grey = ph.c;
  e.noise_var_grey2 = ph.noise_sd * ph.noise_sd;
  se::EdgeBlur blur;
  blur.psf_sigma_px = ph.sigma;
  blur.normal = Eigen::Vector2d(-e.dir.y(), e.dir.x());
  blur.pixel_box = false;
  e.spread_energy = se::line_spread_energy(blur);
  return e;
}

}  // namespace

TEST(LineSpreadEnergy, MatchesItsClosedForms) {
  se::EdgeBlur g;
  g.psf_sigma_px = 0.8;
  g.pixel_box = false;
  EXPECT_NEAR(se::line_spread_energy(g), 1.0 / (2.0 * std::sqrt(M_PI) * 0.8), 1e-4);
  // The pixel's box alone: across an axis-aligned edge a unit box (J = 1); across a diagonal one two
  // boxes of width 1/sqrt 2, a triangle of half-width 1/sqrt 2 and height sqrt 2 (J = 2 sqrt 2 / 3).
  se::EdgeBlur box;
  EXPECT_NEAR(se::line_spread_energy(box), 1.0, 1e-3);
  box.normal = Eigen::Vector2d(1.0, 1.0);
  EXPECT_NEAR(se::line_spread_energy(box), 2.0 * std::sqrt(2.0) / 3.0, 2e-3);
  // A motion along the edge does not blur it; across it, a box of its length (J = 1 / 3 for 3 px).
  se::EdgeBlur motion;
  motion.pixel_box = false;
  motion.motion_px = 3.0;
  motion.motion_dir = Eigen::Vector2d::UnitY();
  EXPECT_GT(se::line_spread_energy(motion), 50.0);  // a delta on the grid
  motion.motion_dir = Eigen::Vector2d::UnitX();
  EXPECT_NEAR(se::line_spread_energy(motion), 1.0 / 3.0, 1e-3);
  // Blur spreads the step: J falls as the PSF grows.
  se::EdgeBlur wide = g;
  wide.psf_sigma_px = 2.0;
  EXPECT_LT(se::line_spread_energy(wide), se::line_spread_energy(g));
}

TEST(CornerBound, MatchesItsClosedForms) {
  const Photometry ph;
  // Two perpendicular edges from the corner, [0, L] each: the offset at an end of a fitted segment
  // has the variance 4 / (k L), one per axis.
  const se::EdgeEvidence a = evidence(0.0, 0.0, 30.0, ph), b = evidence(M_PI / 2, 0.0, 30.0, ph);
  const se::PointBound c = se::corner_bound(a, b);
  ASSERT_TRUE(c.finite);
  const double k = a.information_per_px();
  EXPECT_NEAR(c.cov_px2(0, 0), 4.0 / (k * 30.0), 1e-12);
  EXPECT_NEAR(c.cov_px2(1, 1), 4.0 / (k * 30.0), 1e-12);
  EXPECT_NEAR(c.cov_px2(0, 1), 0.0, 1e-15);
  // Each edge alone: k L / 4 about its offset at the corner; a stretch [t0, t1] off the corner pins it
  // less than [0, t1]; an empty stretch, nothing.
  EXPECT_NEAR(se::edge_offset_information(a), k * 30.0 / 4.0, 1e-12);
  EXPECT_LT(se::edge_offset_information(evidence(0.0, 3.0, 30.0, ph)), se::edge_offset_information(a));
  EXPECT_EQ(se::edge_offset_information(evidence(0.0, 5.0, 5.0, ph)), 0.0);
  // Longer edges, more contrast, less noise: a smaller bound; a sharper angle: a larger one.
  EXPECT_LT(se::corner_bound(evidence(0.0, 0.0, 60.0, ph), evidence(M_PI / 2, 0.0, 60.0, ph)).rms_px, c.rms_px);
  EXPECT_GT(se::corner_bound(a, evidence(0.3, 0.0, 30.0, ph)).rms_px, c.rms_px);
  // Parallel edges, an edge of no length or no contrast: no bound.
  EXPECT_FALSE(se::corner_bound(a, evidence(M_PI, 0.0, 30.0, ph)).finite);
  EXPECT_FALSE(se::corner_bound(a, evidence(M_PI / 2, 5.0, 5.0, ph)).finite);
  se::EdgeEvidence flat = b;
  flat.contrast_grey = 0.0;
  EXPECT_FALSE(se::corner_bound(a, flat).finite);
  EXPECT_TRUE(std::isinf(se::corner_bound(a, flat).rms_px));
}

TEST(DiscCentreBound, MatchesTheCircleAndItsRim) {
  const double R = 12.0, k = 500.0;
  const se::PointBound c = se::circle_centre_bound(R, k);
  ASSERT_TRUE(c.finite);
  EXPECT_NEAR(c.cov_px2(0, 0), 1.0 / (k * M_PI * R), 1e-15);
  // The same from rim samples.
  std::vector<se::RimSample> rim;
  const int n = 360;
  for (int i = 0; i < n; ++i) {
    const double a = 2.0 * M_PI * i / n;
    rim.push_back({Eigen::Vector2d(std::cos(a), std::sin(a)), 2.0 * M_PI * R / n, k});
  }
  const se::PointBound r = se::disc_centre_bound(rim);
  EXPECT_NEAR(r.rms_px, c.rms_px, 1e-9 * c.rms_px);
  // Half a rim fixes the centre less well, along its chord's normal most of all.
  rim.resize(n / 2);
  EXPECT_GT(se::disc_centre_bound(rim).rms_px, c.rms_px);
  EXPECT_FALSE(se::disc_centre_bound({}).finite);
}

// The ML corner (two line fits, intersected) on seeded synthetic images meets the bound: its rms is
// within a few per cent of it (2000 trials: the rms's own sampling error is ~1.6 %), for a right
// angle, a sharp one and short edges that start away from the corner, at two noise levels and blurs.
TEST(CornerBound, MaximumLikelihoodScatterMeetsIt) {
  struct Case {
    double a1, a2, t0, t1, sigma, noise;
  };
  const Case cases[] = {
      {0.0, M_PI / 2, 0.0, 30.0, 0.8, 2.0},
      {0.2, 0.2 + 0.7, 3.0, 40.0, 1.2, 4.0},
      {1.0, 1.0 + 2.2, 2.0, 15.0, 0.6, 8.0},
  };
  std::uint64_t seed = 11;
  for (const Case& cs : cases) {
    Photometry ph;
    ph.sigma = cs.sigma, ph.noise_sd = cs.noise;
    const se::PointBound bound =
        se::corner_bound(evidence(cs.a1, cs.t0, cs.t1, ph), evidence(cs.a2, cs.t0, cs.t1, ph));
    ASSERT_TRUE(bound.finite);
    const Scatter s = corner_scatter(cs.a1, cs.a2, cs.t0, cs.t1, ph, 2000, seed++);
    SCOPED_TRACE("edges at " + std::to_string(cs.a1) + " and " + std::to_string(cs.a2) + " rad, sigma " +
                 std::to_string(cs.sigma) + ", noise " + std::to_string(cs.noise));
    std::printf("corner, edges at %.2f and %.2f rad over [%.0f, %.0f] px, sigma %.1f px, noise %.0f: ML rms %.4f px, "
                "bound %.4f px, ratio %.3f\n",
                cs.a1, cs.a2, cs.t0, cs.t1, cs.sigma, cs.noise, s.rms, bound.rms_px, s.rms / bound.rms_px);
    EXPECT_NEAR(s.rms / bound.rms_px, 1.0, 0.06) << "ML rms " << s.rms << " px, bound " << bound.rms_px << " px";
    // The shape too: the scatter's principal variances against the bound's.
    const Eigen::Vector2d ev_s = Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d>(s.cov).eigenvalues();
    const Eigen::Vector2d ev_b = Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d>(bound.cov_px2).eigenvalues();
    EXPECT_NEAR(ev_s.y() / ev_b.y(), 1.0, 0.12);
    EXPECT_NEAR(ev_s.x() / ev_b.x(), 1.0, 0.12);
  }
}

// An edge whose every pixel column must find its own background and step height (as the corner
// extractor's every-pixel line fit does) from the pixels within +-half of the edge: the ML line keeps
// level_nuisance_efficiency of the information. Its offset's scatter at the middle of an edge of length L
// is sqrt(1 / (k r L)), against sqrt(1 / (k L)) with the levels known.
TEST(LevelNuisance, AnEdgeFittedWithLevelsOfItsOwnPerRunMeetsTheReducedBound) {
  struct Case {
    double angle, sigma, half;
  };
  const Case cases[] = {{0.3, 0.8, 3.5}, {0.6, 1.2, 3.5}, {0.1, 0.8, 7.0}};
  const double L = 60.0;
  std::uint64_t seed = 31;
  for (const Case& cs : cases) {
    Photometry ph;
    ph.sigma = cs.sigma;
    se::EdgeBlur blur;
    blur.psf_sigma_px = ph.sigma;
    blur.pixel_box = false;
    const double k = ph.c * ph.c * se::line_spread_energy(blur) / (ph.noise_sd * ph.noise_sd);
    const double r = se::level_nuisance_efficiency(blur, cs.half);
    const double known = std::sqrt(1.0 / (k * L)), unknown = std::sqrt(1.0 / (k * r * L));
    std::mt19937_64 rng(seed++);
    std::uniform_real_distribution<double> sub(0.0, 1.0);
    std::normal_distribution<double> noise(0.0, ph.noise_sd), level(0.0, 5.0);
    const Eigen::Vector2d dir(std::cos(cs.angle), std::sin(cs.angle)), n0(-dir.y(), dir.x());
    const int trials = 1500;
    double sq = 0.0;
    for (int trial = 0; trial < trials; ++trial) {
      const Eigen::Vector2d c0(50.0 + sub(rng), 50.0 + sub(rng));
      // The band's pixels, column by column (the edge is within 45 deg of the rows), chosen from the
      // truth; each column with a background and a step height of its own.
      std::vector<std::vector<Eigen::Vector2d>> px;
      std::vector<std::vector<double>> grey;
      for (int u = int(c0.x() - L); u <= int(c0.x() + L); ++u) {
        std::vector<Eigen::Vector2d> col;
        std::vector<double> g;
        const double b = ph.b + level(rng), c = ph.c + level(rng);
        for (int v = int(c0.y() - L); v <= int(c0.y() + L); ++v) {
          const Eigen::Vector2d x(u, v);
          const double t = (x - c0).dot(dir), d = (x - c0).dot(n0);
          if (std::abs(t) > 0.5 * L || std::abs(d) > cs.half) continue;
          col.push_back(x);
          g.push_back(b + c * Phi(d / ph.sigma) + noise(rng));
        }
        if (col.size() >= 4) px.push_back(col), grey.push_back(g);
      }
      // Gauss-Newton on the offset rho (along n0, at c0) and the angle; each column's two levels solved
      // at every step, the Jacobian projected off them (variable projection).
      double rho = 0.0, a = cs.angle;
      for (int it = 0; it < 10; ++it) {
        const Eigen::Vector2d d_a(std::cos(a), std::sin(a)), n_a(-d_a.y(), d_a.x());
        const Eigen::Vector2d foot = c0 + rho * n0;
        Eigen::Matrix2d H = Eigen::Matrix2d::Zero();
        Eigen::Vector2d g = Eigen::Vector2d::Zero();
        for (size_t j = 0; j < px.size(); ++j) {
          const int m = int(px[j].size());
          Eigen::MatrixXd X(m, 2), J(m, 2);
          Eigen::VectorXd y(m), z(m);
          for (int i = 0; i < m; ++i) {
            const Eigen::Vector2d rel = px[j][size_t(i)] - foot;
            z(i) = rel.dot(n_a) / ph.sigma;
            X(i, 0) = 1.0, X(i, 1) = Phi(z(i));
            y(i) = grey[j][size_t(i)];
            J(i, 0) = phi(z(i)) / ph.sigma * -n0.dot(n_a);  // per unit step height
            J(i, 1) = phi(z(i)) / ph.sigma * -rel.dot(d_a);
          }
          const Eigen::Matrix2d XtX = X.transpose() * X;
          const Eigen::Vector2d beta = XtX.ldlt().solve(X.transpose() * y);
          const Eigen::MatrixXd Jp = beta(1) * (J - X * XtX.ldlt().solve(X.transpose() * J));
          H += Jp.transpose() * Jp;
          g += Jp.transpose() * (y - X * beta);
        }
        const Eigen::Vector2d step = H.ldlt().solve(g);
        rho += step.x(), a += step.y();
        if (step.norm() < 1e-9) break;
      }
      sq += rho * rho;
    }
    const double rms = std::sqrt(sq / trials);
    std::printf("edge at %.1f rad, sigma %.1f px, levels per column from +-%.1f px: efficiency %.3f; ML offset rms "
                "%.4f px, bound %.4f px with the levels known, %.4f px without (ratio %.3f)\n",
                cs.angle, cs.sigma, cs.half, r, rms, known, unknown, rms / unknown);
    EXPECT_NEAR(rms / unknown, 1.0, 0.07) << "sigma " << cs.sigma << ", half " << cs.half;
  }
  // The closed form for a Gaussian much narrower than the band, and the limits.
  se::EdgeBlur narrow;
  narrow.psf_sigma_px = 0.5;
  narrow.pixel_box = false;
  EXPECT_NEAR(se::level_nuisance_efficiency(narrow, 10.0), 1.0 - std::sqrt(M_PI) * 0.5 / 10.0, 0.01);
  EXPECT_GT(se::level_nuisance_efficiency(narrow, 40.0), 0.97);
  EXPECT_LT(se::level_nuisance_efficiency(narrow, 1.0), 0.3);
}

// The ML centre of a blurred disc b + c Phi((R - |x - p|) / sigma), its radius fitted too, meets the
// circle's bound: the radius does not couple with the centre.
TEST(DiscCentreBound, MaximumLikelihoodScatterMeetsIt) {
  const double R = 10.0;
  const int trials = 1500;
  for (const double sigma : {0.7, 1.5}) {
    Photometry ph;
    ph.sigma = sigma, ph.noise_sd = 3.0;
    std::mt19937_64 rng(std::uint64_t(100 * sigma));
    std::uniform_real_distribution<double> sub(0.0, 1.0);
    std::normal_distribution<double> noise(0.0, ph.noise_sd);
    double sq = 0.0;
    for (int k = 0; k < trials; ++k) {
      const Eigen::Vector2d p(30.0 + sub(rng), 30.0 + sub(rng));
      std::vector<Eigen::Vector2d> px;
      std::vector<double> grey;
      for (int v = 30 - 20; v <= 30 + 20; ++v)
        for (int u = 30 - 20; u <= 30 + 20; ++u) {
          const double r = (Eigen::Vector2d(u, v) - p).norm();
          if (std::abs(r - R) > 4.0 * sigma + 1.0) continue;
          px.emplace_back(u, v);
          grey.push_back(ph.b + ph.c * Phi((R - r) / sigma) + noise(rng));
        }
      Eigen::Vector3d x(p.x(), p.y(), R);  // centre and radius, from the truth
      for (int it = 0; it < 12; ++it) {
        Eigen::Matrix3d H = Eigen::Matrix3d::Zero();
        Eigen::Vector3d g = Eigen::Vector3d::Zero();
        for (size_t i = 0; i < px.size(); ++i) {
          const Eigen::Vector2d d = px[i] - x.head<2>();
          const double r = d.norm(), z = (x.z() - r) / sigma;
          const double dm = ph.c * phi(z) / sigma;
          const Eigen::Vector3d J(dm * d.x() / r, dm * d.y() / r, dm);
          H += J * J.transpose();
          g += J * (grey[i] - ph.b - ph.c * Phi(z));
        }
        const Eigen::Vector3d step = H.ldlt().solve(g);
        x += step;
        if (step.norm() < 1e-10) break;
      }
      sq += (x.head<2>() - p).squaredNorm();
    }
    se::EdgeBlur blur;
    blur.psf_sigma_px = sigma;
    blur.pixel_box = false;
    const double kk = ph.c * ph.c * se::line_spread_energy(blur) / (ph.noise_sd * ph.noise_sd);
    const se::PointBound bound = se::circle_centre_bound(R, kk);
    const double rms = std::sqrt(sq / trials);
    std::printf("disc, radius %.0f px, sigma %.1f px, noise %.0f: ML rms %.4f px, bound %.4f px, ratio %.3f\n", R,
                sigma, ph.noise_sd, rms, bound.rms_px, rms / bound.rms_px);
    // The rim's curvature changes the information by O(sigma^2 / R^2), ~2 % at sigma 1.5.
    EXPECT_NEAR(rms / bound.rms_px, 1.0, 0.07) << "sigma " << sigma << ": ML rms " << rms << " px, bound "
                                               << bound.rms_px << " px";
  }
}

// The plate detector's disc centres against the bound, on synthetic plates: a 4 x 4 lattice of
// blurred discs (point samples of B - c Phi((R - r) / sigma), r from the disc's centre) with
// Gaussian noise, found by detect_plate in pixels (no camera). Plain discs are measured on their
// rim band (the interior and the board beyond taken as exact), so the centres' scatter is within
// 1.45 times the circle's bound, for small and large discs and two blurs, and they are unbiased.
// (A coverage centroid over the whole disc, which counts the interior's and the board's noise too,
// reached 1.7-1.9 times the bound on the scenarios' plate views.)
TEST(DiscCentreBound, ThePlateDetectorsCentresComeNearIt) {
  struct Case {
    double radius_px, sigma_px, noise_sd;
  };
  const Case cases[] = {{12.0, 0.8, 4.0}, {20.0, 0.8, 8.0}, {16.0, 1.2, 6.0}};
  const double B = 200.0, c = 150.0, pitch_px = 64.0;
  for (const Case& cs : cases) {
    std::mt19937_64 rng(20261224);
    std::normal_distribution<double> noise(0.0, cs.noise_sd);
    std::uniform_real_distribution<double> phase(0.0, 1.0);
    const double pitch_m = 0.01, diameter_m = 2.0 * cs.radius_px / pitch_px * pitch_m;
    char spec[96];
    std::snprintf(spec, sizeof spec, "circles:4x4:%.6g:%.6g", pitch_m, diameter_m);
    const selfview::detect::PlatePattern pattern = selfview::detect::PlatePattern::parse(spec);
    double sq = 0.0;
    Eigen::Vector2d sum = Eigen::Vector2d::Zero();
    int n = 0, images = 0;
    for (int trial = 0; trial < 40; ++trial) {
      const Eigen::Vector2d origin(48.0 + phase(rng), 48.0 + phase(rng));
      cv::Mat img(int(4 * pitch_px + 32), int(4 * pitch_px + 32), CV_8U);
      for (int v = 0; v < img.rows; ++v)
        for (int u = 0; u < img.cols; ++u) {
          // The nearest disc's centre.
          const double i = std::clamp(std::round((u - origin.x()) / pitch_px), 0.0, 3.0);
          const double j = std::clamp(std::round((v - origin.y()) / pitch_px), 0.0, 3.0);
          const double r = (Eigen::Vector2d(u, v) - origin - pitch_px * Eigen::Vector2d(i, j)).norm();
          const double g = B - c * Phi((cs.radius_px - r) / cs.sigma_px) + noise(rng);
          img.at<std::uint8_t>(v, u) = cv::saturate_cast<std::uint8_t>(g);
        }
      const selfview::detect::PlateDetection d = selfview::detect::detect_plate(img, pattern);
      ASSERT_TRUE(d.ok()) << *d.rejected;
      ++images;
      for (const selfview::detect::PlatePoint& p : d.points) {
        // The true centre nearest the detection (the index frame is the detector's own).
        const Eigen::Vector2d q = (p.px - origin) / pitch_px;
        const Eigen::Vector2d t = origin + pitch_px * Eigen::Vector2d(std::round(q.x()), std::round(q.y()));
        const Eigen::Vector2d e = p.px - t;
        ASSERT_LT(e.norm(), 1.0);
        sq += e.squaredNorm();
        sum += e;
        ++n;
      }
    }
    ASSERT_GE(n, 15 * images);  // the discs are plain: all of them, or nearly
    const double rms = std::sqrt(sq / n);
    // Point samples of a Gaussian-blurred rim: J = 1 / (2 sqrt(pi) sigma); noise plus the 8-bit
    // rounding's 1/12.
    const double v = cs.noise_sd * cs.noise_sd + 1.0 / 12.0;
    const double k = c * c / (2.0 * std::sqrt(M_PI) * cs.sigma_px) / v;
    const se::PointBound bound = se::circle_centre_bound(cs.radius_px, k);
    const Eigen::Vector2d mean = sum / n;
    std::printf("[          ] R %.0f px, sigma %.1f px, noise %.0f: %d centres, rms %.4f px, bound %.4f px (%.2f x), "
                "mean (%.4f, %.4f) px\n",
                cs.radius_px, cs.sigma_px, cs.noise_sd, n, rms, bound.rms_px, rms / bound.rms_px, mean.x(), mean.y());
    EXPECT_LE(rms / bound.rms_px, 1.45) << "R " << cs.radius_px << " sigma " << cs.sigma_px;
    EXPECT_GE(rms / bound.rms_px, 0.9) << "R " << cs.radius_px << " sigma " << cs.sigma_px;
    // Unbiased: the mean error is within three of its own standard errors (and a tenth of the bound).
    EXPECT_LE(mean.norm(), 3.0 * rms / std::sqrt(double(n)) + 0.1 * bound.rms_px);
  }
}

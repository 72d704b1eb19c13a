#include <gtest/gtest.h>

#include "selfview/differential.h"
#include "synthetic.h"

using namespace selfview;
using namespace selfview::test;

namespace {

struct MotionProblem {
  CameraModel cam = paper_camera();
  Eigen::Isometry3d cam_from_gripper = paper_cam_from_gripper();
  Eigen::Isometry3d cam_new_from_cam;
  std::vector<Eigen::Vector3d> in_cam;  // eq 15
  std::vector<Eigen::Vector2d> observed;
};

MotionProblem make_problem(const Eigen::Isometry3d& motion, size_t n_points, double noise_px,
                           std::mt19937_64& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  MotionProblem p;
  p.cam_new_from_cam = motion;
  const auto g = paper_gripper_points();
  for (size_t i = 0; i < n_points; ++i) {
    p.in_cam.push_back(p.cam_from_gripper * g[i]);
    const auto px = project(p.cam, motion * p.in_cam.back());
    EXPECT_TRUE(px.has_value());
    p.observed.push_back(*px + noise_px * Eigen::Vector2d(n(rng), n(rng)));
  }
  return p;
}

}  // namespace

TEST(Eq17, MatrixEntryByEntryAsInThePaper) {
  const double f = 962.0, X = 123.25, Y = -45.5, x = 0.021, y = -0.007, z = 0.097;
  Eigen::Vector2d b;
  const Matrix26d A = eq17_rows(f, f, Eigen::Vector2d(X, Y), Eigen::Vector3d(x, y, z), &b);
  // Row 1: [-X y, f z + X x, -f y, f, 0, -X] ; rhs -f x + X z
  EXPECT_DOUBLE_EQ(A(0, 0), -X * y);
  EXPECT_DOUBLE_EQ(A(0, 1), f * z + X * x);
  EXPECT_DOUBLE_EQ(A(0, 2), -f * y);
  EXPECT_DOUBLE_EQ(A(0, 3), f);
  EXPECT_DOUBLE_EQ(A(0, 4), 0.0);
  EXPECT_DOUBLE_EQ(A(0, 5), -X);
  EXPECT_DOUBLE_EQ(b(0), -f * x + X * z);
  // Row 2: [-f z - Y y, Y x, f x, 0, f, -Y] ; rhs -f y + Y z
  EXPECT_DOUBLE_EQ(A(1, 0), -f * z - Y * y);
  EXPECT_DOUBLE_EQ(A(1, 1), Y * x);
  EXPECT_DOUBLE_EQ(A(1, 2), f * x);
  EXPECT_DOUBLE_EQ(A(1, 3), 0.0);
  EXPECT_DOUBLE_EQ(A(1, 4), f);
  EXPECT_DOUBLE_EQ(A(1, 5), -Y);
  EXPECT_DOUBLE_EQ(b(1), -f * y + Y * z);
}

TEST(Eq17, IsExactForTheFirstOrderMotionDeltaStar) {
  // Points moved by Delta* itself (eq 16) satisfy eq 17 exactly.
  const CameraModel cam = paper_camera();
  Vector6d xi;
  xi << 0.01, -0.02, 0.015, 0.001, -0.002, 0.0005;
  const Eigen::Matrix4d D = delta_star(xi);
  std::vector<Eigen::Vector3d> pc;
  std::vector<Eigen::Vector2d> obs;
  for (const auto& g : paper_gripper_points()) {
    pc.push_back(paper_cam_from_gripper() * g);
    const Eigen::Vector3d moved = (D * pc.back().homogeneous()).head<3>();
    obs.push_back(*project(cam, moved));
  }
  const MotionEstimate e = solve_differential_motion(cam, pc, obs);
  ASSERT_TRUE(e.ok());
  EXPECT_LT((e.xi - xi).norm(), 1e-10);
}

TEST(Differential, ZeroMotionUpdatesToTheIdentity) {
  std::mt19937_64 rng(1);
  const MotionProblem p = make_problem(Eigen::Isometry3d::Identity(), 4, 0.0, rng);
  const MotionEstimate e = solve_differential_motion(p.cam, p.in_cam, p.observed);
  ASSERT_TRUE(e.ok());
  EXPECT_LT(e.xi.norm(), 1e-12);
  EXPECT_LT((update_first_order(e.xi, p.cam_from_gripper.matrix()) - p.cam_from_gripper.matrix()).norm(), 1e-12);
  EXPECT_LT((update_exact(e.xi, p.cam_from_gripper).matrix() - p.cam_from_gripper.matrix()).norm(), 1e-12);
  const MotionEstimate it = refine_motion(p.cam, p.in_cam, p.observed);
  ASSERT_TRUE(it.ok()) << to_string(it.status);
  EXPECT_LT(it.xi.norm(), 1e-12);
}

TEST(Differential, SmallMotionIsRecoveredToSecondOrder) {
  std::mt19937_64 rng(2);
  for (double angle : {1e-3, 1e-4}) {
    const Eigen::Isometry3d m = random_motion(rng, angle, angle * 0.1);
    const MotionProblem p = make_problem(m, 4, 0.0, rng);
    const MotionEstimate e = solve_differential_motion(p.cam, p.in_cam, p.observed);
    ASSERT_TRUE(e.ok());
    // Linearisation error ~ angle^2 (relative to the motion ~ angle).
    EXPECT_LT((e.xi - motion_log(m)).norm(), 20.0 * angle * angle);
    EXPECT_NEAR(e.delta(), rotation_angle(m.linear()), 20.0 * angle * angle);
  }
}

TEST(Differential, FirstOrderUpdateLosesOrthonormalityExactUpdateKeepsIt) {
  std::mt19937_64 rng(3);
  const MotionProblem p = make_problem(random_motion(rng, 0.02, 0.002), 5, 0.0, rng);
  const MotionEstimate e = solve_differential_motion(p.cam, p.in_cam, p.observed);
  ASSERT_TRUE(e.ok());
  const double first = orthonormality_error(update_first_order(e.xi, p.cam_from_gripper.matrix()));
  const double exact = orthonormality_error(update_exact(e.xi, p.cam_from_gripper).matrix());
  // (I + hat(d))^T (I + hat(d)) - I = hat(d)^T hat(d): about |delta|^2.
  EXPECT_GT(first, 0.5 * e.delta() * e.delta());
  EXPECT_GT(first, 1e-5);
  EXPECT_LT(exact, 1e-12);
}

TEST(Differential, DegenerateInputsReturnTheirStatus) {
  std::mt19937_64 rng(4);
  const MotionProblem p = make_problem(random_motion(rng, 0.01, 0.001), 6, 0.0, rng);
  auto first = [&](size_t n) {
    return std::make_pair(std::vector<Eigen::Vector3d>(p.in_cam.begin(), p.in_cam.begin() + long(n)),
                          std::vector<Eigen::Vector2d>(p.observed.begin(), p.observed.begin() + long(n)));
  };
  const auto [pts2, obs2] = first(2);
  EXPECT_EQ(solve_differential_motion(p.cam, pts2, obs2).status, MotionStatus::kTooFewPoints);
  EXPECT_EQ(refine_motion(p.cam, pts2, obs2).status, MotionStatus::kTooFewPoints);
  // Collinear: inner_left_front, inner_right_front, outer_right_front, outer_left_front lie on y = -8 mm.
  const std::vector<Eigen::Vector3d> line = {p.in_cam[0], p.in_cam[1], p.in_cam[4], p.in_cam[5]};
  const std::vector<Eigen::Vector2d> line_obs = {p.observed[0], p.observed[1], p.observed[4], p.observed[5]};
  const MotionEstimate c = solve_differential_motion(p.cam, line, line_obs);
  EXPECT_EQ(c.status, MotionStatus::kCollinear);
  EXPECT_EQ(c.xi, Vector6d::Zero());
  EXPECT_EQ(refine_motion(p.cam, line, line_obs).status, MotionStatus::kCollinear);
  // An impossible conditioning demand is reported, never a silent result.
  DifferentialOptions strict;
  strict.min_rcond = 2.0;
  const MotionEstimate s = solve_differential_motion(p.cam, p.in_cam, p.observed, strict);
  EXPECT_EQ(s.status, MotionStatus::kIllConditioned);
  EXPECT_EQ(s.xi, Vector6d::Zero());
  EXPECT_THROW(solve_differential_motion(p.cam, p.in_cam, obs2), std::invalid_argument);
}

TEST(Iterated, NoiseFreeLargeDriftRecoveredTo1e9) {
  std::mt19937_64 rng(5);
  for (int trial = 0; trial < 50; ++trial) {
    const Eigen::Isometry3d m = random_motion(rng, 0.05, 0.005);  // ~3 deg, 5 mm
    for (size_t n : {size_t(3), size_t(4), size_t(6)}) {
      const MotionProblem p = make_problem(m, n, 0.0, rng);
      const MotionEstimate e = refine_motion(p.cam, p.in_cam, p.observed);
      ASSERT_TRUE(e.ok()) << to_string(e.status);
      EXPECT_LT((e.cam_new_from_cam.matrix() - m.matrix()).cwiseAbs().maxCoeff(), 1e-9) << n;
      EXPECT_LT(e.residual_rms_px, 1e-8);
      // The linear solution alone is visibly off at this size.
      if (n == 4 && trial == 0) {
        const MotionEstimate lin = solve_differential_motion(p.cam, p.in_cam, p.observed);
        EXPECT_GT((lin.cam_new_from_cam.matrix() - m.matrix()).cwiseAbs().maxCoeff(), 1e-5);
      }
    }
  }
}

TEST(Iterated, MotionJacobianMatchesNumeric) {
  std::mt19937_64 rng(6);
  const MotionProblem p = make_problem(random_motion(rng, 0.03, 0.003), 6, 0.0, rng);
  const auto J = motion_jacobian(p.cam, p.cam_new_from_cam, p.in_cam);
  ASSERT_TRUE(J);
  const auto f = [&](const Eigen::VectorXd& xi) -> Eigen::VectorXd {
    Eigen::VectorXd out(2 * p.in_cam.size());
    const Eigen::Isometry3d m = motion_exp(xi) * p.cam_new_from_cam;
    for (size_t i = 0; i < p.in_cam.size(); ++i) out.segment<2>(2 * i) = *project(p.cam, m * p.in_cam[i]);
    return out;
  };
  EXPECT_LT(rel_error(*J, numeric_jacobian(f, Vector6d::Zero(), 1e-7)), 1e-6);
}

TEST(Iterated, ScatterMatchesTheCramerRaoBound) {
  // Over many seeded trials the iterated 4-point update's TCP scatter is
  // within 15% of the CRLB in every camera axis.
  std::mt19937_64 rng(7);
  const double sigma = 0.1;
  const auto g = paper_gripper_points();
  const std::vector<Eigen::Vector3d> four(g.begin(), g.begin() + 4);
  const Eigen::Isometry3d m = random_motion(rng, 0.02, 0.002);
  const Eigen::Isometry3d truth = m * paper_cam_from_gripper();
  const auto crlb = crlb_tcp_covariance(paper_camera(), truth, four, sigma);
  ASSERT_TRUE(crlb);
  Eigen::Vector3d sq = Eigen::Vector3d::Zero();
  const int trials = 4000;
  Eigen::Matrix3d predicted_sum = Eigen::Matrix3d::Zero();
  for (int t = 0; t < trials; ++t) {
    const MotionProblem p = make_problem(m, 4, sigma, rng);
    IterationOptions o;
    o.sigma_px = sigma;
    const MotionEstimate e = refine_motion(p.cam, p.in_cam, p.observed, o);
    ASSERT_TRUE(e.ok());
    const Eigen::Vector3d err = (e.cam_new_from_cam * p.cam_from_gripper).translation() - truth.translation();
    sq += err.cwiseAbs2();
    predicted_sum += point_covariance(e.covariance, (e.cam_new_from_cam * p.cam_from_gripper).translation());
  }
  const Eigen::Vector3d rms = (sq / trials).cwiseSqrt();
  const Eigen::Vector3d bound = crlb->diagonal().cwiseSqrt();
  for (int a = 0; a < 3; ++a) {
    EXPECT_NEAR(rms(a) / bound(a), 1.0, 0.15) << "axis " << a << " rms " << rms(a) << " crlb " << bound(a);
    // The covariance each estimate reports agrees with the bound too.
    EXPECT_NEAR(std::sqrt(predicted_sum(a, a) / trials) / bound(a), 1.0, 0.02);
  }
  // And the linear 3-point bound is worse than the 4-point one (the paper's conclusion).
  const auto crlb3 = crlb_tcp_covariance(paper_camera(), truth, {g[0], g[1], g[2]}, sigma);
  ASSERT_TRUE(crlb3);
  EXPECT_GT(crlb3->trace(), crlb->trace());
  EXPECT_FALSE(crlb_tcp_covariance(paper_camera(), truth, {g[0], g[1]}, sigma));
}

// Each point weighed by the inverse of its own covariance (IterationOptions::point_weights): with
// anisotropic, unequal noise the scatter meets the per-point bound and the reported covariance
// agrees with it, where equal weights are visibly worse. Weights of I change nothing.
TEST(Iterated, PointWeightsMeetTheBoundOfUnequalNoise) {
  std::mt19937_64 rng(8);
  std::normal_distribution<double> nd(0.0, 1.0);
  const double sigma = 0.05;
  const auto g = paper_gripper_points();
  const std::vector<Eigen::Vector3d> four(g.begin(), g.begin() + 4);
  const Eigen::Isometry3d m = random_motion(rng, 0.02, 0.002);
  const Eigen::Isometry3d truth = m * paper_cam_from_gripper();
  // Two corners known well only along one axis (a back corner's, about 3:1 and turned), two plain.
  std::vector<Eigen::Matrix2d> covs(4, sigma * sigma * Eigen::Matrix2d::Identity());
  const Eigen::Matrix2d R = Eigen::Rotation2Dd(0.4).toRotationMatrix();
  covs[2] = R * Eigen::Vector2d(0.5 * sigma * sigma, 9.0 * sigma * sigma).asDiagonal() * R.transpose();
  covs[3] = Eigen::Vector2d(0.7 * sigma * sigma, 6.0 * sigma * sigma).asDiagonal();
  const auto crlb = crlb_tcp_covariance(paper_camera(), truth, four, covs);
  ASSERT_TRUE(crlb);
  IterationOptions weighted;
  weighted.sigma_px = sigma;
  for (const auto& C : covs) weighted.point_weights.push_back(sigma * sigma * C.inverse());
  IterationOptions plain;
  plain.sigma_px = sigma;
  Eigen::Vector3d sq_w = Eigen::Vector3d::Zero(), sq_p = Eigen::Vector3d::Zero();
  Eigen::Matrix3d predicted_sum = Eigen::Matrix3d::Zero();
  const int trials = 3000;
  for (int t = 0; t < trials; ++t) {
    MotionProblem p = make_problem(m, 4, 0.0, rng);
    for (size_t i = 0; i < 4; ++i) p.observed[i] += covs[i].llt().matrixL() * Eigen::Vector2d(nd(rng), nd(rng));
    const MotionEstimate ew = refine_motion(p.cam, p.in_cam, p.observed, weighted);
    const MotionEstimate ep = refine_motion(p.cam, p.in_cam, p.observed, plain);
    ASSERT_TRUE(ew.ok() && ep.ok());
    const Eigen::Vector3d tw = (ew.cam_new_from_cam * p.cam_from_gripper).translation();
    sq_w += (tw - truth.translation()).cwiseAbs2();
    sq_p += ((ep.cam_new_from_cam * p.cam_from_gripper).translation() - truth.translation()).cwiseAbs2();
    predicted_sum += point_covariance(ew.covariance, tw);
  }
  const Eigen::Vector3d rms_w = (sq_w / trials).cwiseSqrt(), rms_p = (sq_p / trials).cwiseSqrt();
  const Eigen::Vector3d bound = crlb->diagonal().cwiseSqrt();
  for (int a = 0; a < 3; ++a) {
    EXPECT_NEAR(rms_w(a) / bound(a), 1.0, 0.1) << "axis " << a << " rms " << rms_w(a) << " crlb " << bound(a);
    EXPECT_NEAR(std::sqrt(predicted_sum(a, a) / trials) / bound(a), 1.0, 0.02) << "axis " << a;
  }
  // Equal weights: 1.19x the weighted summed variance on these draws; ignoring the weights gives 1.
  EXPECT_GT(sq_p.sum(), 1.1 * sq_w.sum()) << "equal weights " << rms_p.transpose() << " weighted "
                                          << rms_w.transpose();

  // Weights of I are no weights.
  MotionProblem p = make_problem(m, 4, sigma, rng);
  IterationOptions ones = plain;
  ones.point_weights.assign(4, Eigen::Matrix2d::Identity());
  const MotionEstimate a = refine_motion(p.cam, p.in_cam, p.observed, plain);
  const MotionEstimate b = refine_motion(p.cam, p.in_cam, p.observed, ones);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_LT((a.cam_new_from_cam.matrix() - b.cam_new_from_cam.matrix()).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT((a.covariance - b.covariance).cwiseAbs().maxCoeff(), 1e-12 * a.covariance.cwiseAbs().maxCoeff());
  // Weighted and without lines, the lines' solve is the points' solve.
  LineMotionOptions lo;
  lo.iteration = weighted;
  const MotionEstimate wl = refine_motion_with_lines(p.cam, p.in_cam, p.observed, {}, lo);
  const MotionEstimate wp = refine_motion(p.cam, p.in_cam, p.observed, weighted);
  ASSERT_TRUE(wl.ok() && wp.ok());
  EXPECT_LT((wl.cam_new_from_cam.matrix() - wp.cam_new_from_cam.matrix()).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT((wl.covariance - wp.covariance).cwiseAbs().maxCoeff(), 1e-9 * wp.covariance.cwiseAbs().maxCoeff());

  // Bad weights are named.
  IterationOptions short_w = plain;
  short_w.point_weights.assign(3, Eigen::Matrix2d::Identity());
  EXPECT_THROW(refine_motion(p.cam, p.in_cam, p.observed, short_w), std::invalid_argument);
  IterationOptions not_pd = ones;
  not_pd.point_weights[1] << 1.0, 2.0, 2.0, 1.0;
  EXPECT_THROW(refine_motion(p.cam, p.in_cam, p.observed, not_pd), std::invalid_argument);
  IterationOptions not_symmetric = ones;
  not_symmetric.point_weights[2](0, 1) = 0.5;
  EXPECT_THROW(refine_motion(p.cam, p.in_cam, p.observed, not_symmetric), std::invalid_argument);
}

// The bound for a covariance per point: with sigma^2 I for each it is the isotropic bound; a
// noisier point raises it, and scaling every covariance by k^2 scales it by k^2.
TEST(Crlb, PerPointCovariancesGeneraliseTheIsotropicBound) {
  const auto g = paper_gripper_points();
  const std::vector<Eigen::Vector3d> four(g.begin(), g.begin() + 4);
  const Eigen::Isometry3d T = paper_cam_from_gripper();
  const double sigma = 0.05;
  const auto iso = crlb_tcp_covariance(paper_camera(), T, four, sigma);
  std::vector<Eigen::Matrix2d> covs(4, sigma * sigma * Eigen::Matrix2d::Identity());
  const auto per = crlb_tcp_covariance(paper_camera(), T, four, covs);
  ASSERT_TRUE(iso && per);
  EXPECT_LT((*per - *iso).norm(), 1e-9 * iso->norm());
  std::vector<Eigen::Matrix2d> scaled = covs;
  for (auto& c : scaled) c *= 9.0;
  EXPECT_LT((*crlb_tcp_covariance(paper_camera(), T, four, scaled) - 9.0 * *iso).norm(), 1e-9 * iso->norm());
  std::vector<Eigen::Matrix2d> one_noisy = covs;
  one_noisy[2] << 4.0 * sigma * sigma, 0.3 * sigma * sigma, 0.3 * sigma * sigma, 2.0 * sigma * sigma;
  const auto noisier = crlb_tcp_covariance(paper_camera(), T, four, one_noisy);
  ASSERT_TRUE(noisier);
  EXPECT_GT(noisier->trace(), iso->trace());
  // Still at most what that point alone at its worst (4 sigma^2 on every point) would give.
  EXPECT_LT(noisier->trace(), 4.0 * iso->trace());
  std::vector<Eigen::Matrix2d> singular = covs;
  singular[1].setZero();
  EXPECT_FALSE(crlb_tcp_covariance(paper_camera(), T, four, singular));
  EXPECT_FALSE(crlb_tcp_covariance(paper_camera(), T, four, std::vector<Eigen::Matrix2d>(3, covs[0])));
}

namespace {
/// A vertical finger edge (default: the left inner front corner's, up the
/// finger: -z in the gripper frame) in the base camera frame, and its image
/// under `motion` (ideal px) from t0 to t1 up, perturbed by the fit errors e0, e1 of
/// the given variances (as detect::SideLine reports them).
LineCorrespondence side_line(const Eigen::Isometry3d& motion, double offset_var, double slope_var,
                             std::mt19937_64* rng, size_t corner = 0, double t0 = 0.005, double t1 = 0.048) {
  const CameraModel cam = paper_camera();
  const Eigen::Isometry3d T = paper_cam_from_gripper();
  LineCorrespondence l;
  l.point_in_cam = T * paper_gripper_points()[corner];
  l.dir_in_cam = T.linear() * Eigen::Vector3d(0, 0, -1);
  const auto a = project_ideal(cam, motion * (l.point_in_cam + t0 * l.dir_in_cam));
  const auto b = project_ideal(cam, motion * (l.point_in_cam + t1 * l.dir_in_cam));
  EXPECT_TRUE(a && b);
  const double half = 0.5 * (*b - *a).norm();
  Eigen::Vector2d dir = (*b - *a).normalized();
  Eigen::Vector2d mid = 0.5 * (*a + *b);
  if (rng) {
    std::normal_distribution<double> nd(0.0, 1.0);
    const double e0 = std::sqrt(offset_var) * nd(*rng), e1 = std::sqrt(slope_var) * nd(*rng);
    mid += e0 * Eigen::Vector2d(-dir.y(), dir.x());
    dir = Eigen::Rotation2Dd(e1).toRotationMatrix() * dir;
  }
  l.image.point = mid;
  l.image.dir = dir;
  l.image.offset_var_px2 = offset_var;
  l.image.slope_var = slope_var;
  l.image.s_min_px = -half;
  l.image.s_max_px = half;
  return l;
}
}  // namespace

TEST(Lines, ResidualJacobianMatchesNumeric) {
  std::mt19937_64 rng(61);
  const CameraModel cam = paper_camera();
  const Eigen::Isometry3d motion = random_motion(rng, 0.02, 0.002);
  const LineCorrespondence l = side_line(motion, 4e-4, 7e-8, &rng);
  Eigen::Vector3d anchors[2];
  ASSERT_TRUE(line_anchor_points(cam, motion, l, anchors));
  // The anchors are on the 3D line and project onto the ends of the image line (before noise: within its error).
  for (int k = 0; k < 2; ++k)
    EXPECT_LT(((anchors[k] - l.point_in_cam).cross(l.dir_in_cam)).norm(), 1e-12);
  const Eigen::Isometry3d at = random_motion(rng, 0.01, 0.001) * motion;
  Eigen::Vector2d r;
  Matrix26d J;
  ASSERT_TRUE(line_residuals(cam, at, l.image, anchors, &r, &J));
  const auto f = [&](const Eigen::VectorXd& xi) -> Eigen::VectorXd {
    Eigen::Vector2d out;
    EXPECT_TRUE(line_residuals(cam, motion_exp(xi) * at, l.image, anchors, &out));
    return out;
  };
  EXPECT_LT(rel_error(J, numeric_jacobian(f, Vector6d::Zero(), 1e-7)), 1e-6);
  // At the true motion without noise the residuals vanish.
  const LineCorrespondence exact = side_line(motion, 4e-4, 7e-8, nullptr);
  ASSERT_TRUE(line_anchor_points(cam, motion, exact, anchors));
  ASSERT_TRUE(line_residuals(cam, motion, exact.image, anchors, &r));
  EXPECT_LT(r.cwiseAbs().maxCoeff(), 1e-9);
}

TEST(Lines, SideLinesReduceTheWeakRotationScatter) {
  // The six coplanar fingertip corners (0.05 px noise) alone, and with the
  // vertical finger edges the detector measures in the paper's view, at its
  // measured accuracy (CornerSides tests): the left inner front one from 5 to
  // 48 mm up (offset std 0.02 px at its centre, ends ~0.04 px), the two inner
  // back ones from 24 to 43 mm (ends ~0.015 px). The scatter of the camera
  // rotation about x and y (the weak turn about the fingertips) shrinks, and
  // the reported covariance matches the scatter. One line alone pins only
  // the turn across it (about camera y): the vanishing point needs two.
  std::mt19937_64 rng(62);
  const double sigma = 0.05, offset_var = 0.02 * 0.02, slope_var = std::pow(0.035 / 135.0, 2);
  const Eigen::Isometry3d m = random_motion(rng, 0.005, 0.0005);
  const int trials = 1500;
  Eigen::Vector3d sq_pts = Eigen::Vector3d::Zero(), sq_lines = Eigen::Vector3d::Zero(), pred = Eigen::Vector3d::Zero();
  for (int t = 0; t < trials; ++t) {
    const MotionProblem p = make_problem(m, 6, sigma, rng);
    const std::vector<LineCorrespondence> lines = {
        side_line(m, offset_var, slope_var, &rng),
        side_line(m, 1e-4, std::pow(0.015 / 54.0, 2), &rng, 2, 0.024, 0.043),
        side_line(m, 1e-4, std::pow(0.015 / 54.0, 2), &rng, 3, 0.024, 0.043)};
    LineMotionOptions o;
    o.iteration.sigma_px = sigma;
    o.line_floor_px = 0.0;
    const MotionEstimate a = refine_motion(p.cam, p.in_cam, p.observed, o.iteration);
    const MotionEstimate b = refine_motion_with_lines(p.cam, p.in_cam, p.observed, lines, o);
    ASSERT_TRUE(a.ok() && b.ok());
    sq_pts += motion_log(a.cam_new_from_cam * m.inverse()).head<3>().cwiseAbs2();
    sq_lines += motion_log(b.cam_new_from_cam * m.inverse()).head<3>().cwiseAbs2();
    pred += b.covariance.diagonal().head<3>();
  }
  const Eigen::Vector3d sd_pts = (sq_pts / trials).cwiseSqrt() * 180.0 / M_PI,
                        sd_lines = (sq_lines / trials).cwiseSqrt() * 180.0 / M_PI,
                        sd_pred = (pred / trials).cwiseSqrt() * 180.0 / M_PI;
  std::printf("rotation std (deg) points only [%.4f %.4f %.4f], with the side lines [%.4f %.4f %.4f], predicted [%.4f %.4f %.4f]\n",
              sd_pts.x(), sd_pts.y(), sd_pts.z(), sd_lines.x(), sd_lines.y(), sd_lines.z(), sd_pred.x(), sd_pred.y(),
              sd_pred.z());
  for (int a = 0; a < 3; ++a) {
    EXPECT_LE(sd_lines(a), sd_pts(a) * 1.02) << "axis " << a;
    EXPECT_NEAR(sd_pred(a) / sd_lines(a), 1.0, 0.1) << "axis " << a;
  }
  EXPECT_LT(sd_lines.head<2>().maxCoeff(), 0.3 * sd_pts.head<2>().maxCoeff());  // 0.0068 vs 0.035 deg measured
  // No lines: the same as refine_motion.
  const MotionProblem p = make_problem(m, 6, sigma, rng);
  LineMotionOptions o;
  o.iteration.sigma_px = sigma;
  const MotionEstimate a = refine_motion(p.cam, p.in_cam, p.observed, o.iteration);
  const MotionEstimate b = refine_motion_with_lines(p.cam, p.in_cam, p.observed, {}, o);
  EXPECT_LT(motion_log(a.cam_new_from_cam * b.cam_new_from_cam.inverse()).norm(), 1e-12);
  EXPECT_LT((a.covariance - b.covariance).norm(), 1e-9 * a.covariance.norm());
  o.iteration.sigma_px = 0.0;
  EXPECT_THROW(refine_motion_with_lines(p.cam, p.in_cam, p.observed, {}, o), std::invalid_argument);
}

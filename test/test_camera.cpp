#include <gtest/gtest.h>

#include "selfview/camera.h"
#include "synthetic.h"

using namespace selfview;
using selfview::test::numeric_jacobian;
using selfview::test::paper_camera;
using selfview::test::rel_error;

TEST(Camera, PaperModelUsesImageCentreAndPaperKappa) {
  const CameraModel c = paper_camera();
  EXPECT_DOUBLE_EQ(c.cx, 383.5);
  EXPECT_DOUBLE_EQ(c.cy, 287.5);
  EXPECT_DOUBLE_EQ(c.fx, 962.0);
  EXPECT_NEAR(c.kappa_px2(), 1.9e-7, 1e-20);
  EXPECT_NEAR(c.kdu, 1.9e-7 * 962.0 * 962.0, 1e-15);
}

TEST(Camera, UndistortionIsThePapersEq4InPixels) {
  // X = Xhat (1 + kappa r^2), r the distorted radius in pixels from the principal point.
  const CameraModel c = paper_camera();
  const Eigen::Vector2d px(700.25, 40.5);
  const Eigen::Vector2d Xhat(px.x() - c.cx, px.y() - c.cy);
  const Eigen::Vector2d expected = Xhat * (1.0 + 1.9e-7 * Xhat.squaredNorm());
  EXPECT_LT((undistorted_image_coords(c, px) - expected).norm(), 1e-10);
}

TEST(Camera, DistortThenUndistortOverWholeImage) {
  for (double kappa : {1.9e-7, 6e-7, -1.9e-7, 0.0}) {
    CameraModel c = CameraModel::paper(768, 576, 962.0, kappa);
    double worst = 0.0;
    for (int v = 0; v < c.height; v += 4) {
      for (int u = 0; u < c.width; u += 4) {
        const Eigen::Vector2d px(u + 0.25, v + 0.75);
        const Eigen::Vector2d xd = pixel_to_normalised(c, px);
        const Eigen::Vector2d xu = undistort_normalised(c.kdu, xd);
        const auto back = distort_normalised(c.kdu, xu);
        ASSERT_TRUE(back.has_value()) << "kappa " << kappa << " at " << px.transpose();
        worst = std::max(worst, (normalised_to_pixel(c, *back) - px).norm());
      }
    }
    EXPECT_LT(worst, 1e-9) << "kappa " << kappa;
  }
}

TEST(Camera, InverseDistortionIsGuardedBeyondTheFold) {
  // For kdu < 0 the map r_u = r_d (1 + k r_d^2) peaks at r_d = 1/sqrt(-3k).
  const double k = -0.2;
  const double rd_fold = 1.0 / std::sqrt(-3.0 * k);
  const double ru_max = rd_fold * (1.0 + k * rd_fold * rd_fold);
  EXPECT_TRUE(distorted_radius(k, 0.999 * ru_max).has_value());
  EXPECT_FALSE(distorted_radius(k, 1.001 * ru_max).has_value());
  EXPECT_FALSE(distort_normalised(k, Eigen::Vector2d(1.001 * ru_max, 0.0)).has_value());
  const double rd = *distorted_radius(k, 0.5 * ru_max);
  EXPECT_LT(rd, rd_fold);  // the branch through the origin, not the outer one
  EXPECT_NEAR(rd * (1.0 + k * rd * rd), 0.5 * ru_max, 1e-15);
  EXPECT_FALSE(distorted_radius(0.1, std::nan("")).has_value());
}

TEST(Camera, ProjectThenBackProject) {
  const CameraModel c = paper_camera();
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-0.04, 0.04), z(0.06, 0.2);
  for (int i = 0; i < 1000; ++i) {
    const Eigen::Vector3d p(u(rng), u(rng), z(rng));
    const auto px = project(c, p);
    ASSERT_TRUE(px);
    const Eigen::Vector3d ray = back_project_ray(c, *px);
    EXPECT_LT((ray * p.z() - p).norm(), 1e-12);
  }
}

TEST(Camera, PointsBehindTheCameraDoNotProject) {
  const CameraModel c = paper_camera();
  EXPECT_FALSE(project(c, Eigen::Vector3d(0.0, 0.0, -0.1)));
  EXPECT_FALSE(project(c, Eigen::Vector3d(0.01, 0.0, 0.0)));
}

TEST(Camera, PointJacobianMatchesNumeric) {
  CameraModel c = CameraModel::paper(768, 576, 962.0, 6e-7);
  c.fy = 955.0;
  c.cx = 380.0;
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(-0.03, 0.03), z(0.07, 0.15);
  for (int i = 0; i < 50; ++i) {
    const Eigen::Vector3d p(u(rng), u(rng), z(rng));
    Matrix23d J;
    ASSERT_TRUE(project(c, p, &J));
    const auto f = [&](const Eigen::VectorXd& x) -> Eigen::VectorXd { return *project(c, x); };
    EXPECT_LT(rel_error(J, numeric_jacobian(f, p, 1e-7)), 1e-6);
  }
}

TEST(Camera, ParameterJacobianMatchesNumeric) {
  CameraModel c = CameraModel::paper(768, 576, 962.0, 6e-7);
  c.fy = 955.0;
  const Eigen::Vector3d p(0.03, -0.02, 0.09);
  Matrix25d J;
  ASSERT_TRUE(project(c, p, nullptr, &J));
  const auto f = [&](const Eigen::VectorXd& x) -> Eigen::VectorXd {
    CameraModel k = c;
    k.fx = x(kFx);
    k.fy = x(kFy);
    k.cx = x(kCx);
    k.cy = x(kCy);
    k.kdu = x(kKdu);
    return *project(k, p);
  };
  Eigen::VectorXd x(5);
  x << c.fx, c.fy, c.cx, c.cy, c.kdu;
  EXPECT_LT(rel_error(J, numeric_jacobian(f, x, 1e-6)), 1e-6);
}

TEST(Camera, ValidateNamesTheBadValue) {
  CameraModel c = paper_camera();
  c.fx = -1.0;
  try {
    c.validate();
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("fx"), std::string::npos);
  }
  EXPECT_THROW(CameraModel::paper(0, 576, 962.0, 0.0), std::invalid_argument);
}

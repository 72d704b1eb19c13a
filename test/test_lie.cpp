#include <gtest/gtest.h>

#include "selfview/lie.h"
#include "synthetic.h"

using namespace selfview;

TEST(Lie, HatIsTheCrossProduct) {
  const Eigen::Vector3d w(0.3, -1.2, 2.0), v(-0.5, 0.25, 4.0);
  EXPECT_LT((hat(w) * v - w.cross(v)).norm(), 1e-15);
}

TEST(Lie, ExpLogRoundTripAndOrthonormality) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> a(0.0, 3.1);
  for (int i = 0; i < 500; ++i) {
    const Eigen::Vector3d w = test::random_unit(rng) * (i < 20 ? 1e-10 * i : a(rng));
    const Eigen::Matrix3d R = so3_exp(w);
    EXPECT_LT((R.transpose() * R - Eigen::Matrix3d::Identity()).norm(), 1e-14);
    EXPECT_NEAR(R.determinant(), 1.0, 1e-14);
    EXPECT_LT((so3_log(R) - w).norm(), 1e-12);
    EXPECT_NEAR(rotation_angle(R), w.norm(), 1e-12);
  }
}

TEST(Lie, MotionExpLogRoundTrip) {
  Vector6d xi;
  xi << 0.1, -0.2, 0.05, 0.003, -0.004, 0.01;
  EXPECT_LT((motion_log(motion_exp(xi)) - xi).norm(), 1e-14);
  EXPECT_LT((motion_exp(xi).translation() - xi.tail<3>()).norm(), 1e-15);
}

TEST(Lie, DeltaStarIsTheFirstOrderExpansionOfMotionExp) {
  // Delta* (eq 12) and Trans(d) Exp(delta) agree to first order: the gap
  // shrinks like |delta|^2.
  Vector6d dir;
  dir << 0.3, -0.5, 0.8, 0.001, 0.002, -0.003;
  double previous = 0.0;
  for (double s : {1e-2, 1e-3, 1e-4}) {
    const double gap = (delta_star(s * dir) - motion_exp(s * dir).matrix()).norm();
    if (previous > 0.0) {
      EXPECT_NEAR(gap / previous, 0.01, 0.002);
    }
    previous = gap;
  }
  EXPECT_EQ(delta_star(Vector6d::Zero()), Eigen::Matrix4d::Identity());
}

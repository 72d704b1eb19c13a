#include <gtest/gtest.h>

#include "selfview/pcc.h"
#include "synthetic.h"

using namespace selfview;
using namespace selfview::test;

namespace {

struct PccProblem {
  CameraModel cam = paper_camera();
  Eigen::Isometry3d cam_from_plate;
  Eigen::Isometry3d plate_from_gripper;
  std::vector<Eigen::Vector3d> gripper;
  std::vector<Eigen::Vector2d> pixels;
};

/// Fingertips pressed on a randomly posed plate; noise-free pixels.
PccProblem make_problem(std::mt19937_64& rng, std::vector<Eigen::Vector3d> gripper, double noise_px = 0.0) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::normal_distribution<double> n(0.0, 1.0);
  PccProblem p;
  p.cam_from_plate = random_plate_pose(rng);
  p.plate_from_gripper = planar_motion(1.0, 0.0, 0.0, 0.0);
  const double phi = M_PI * u(rng);
  p.plate_from_gripper = planar_motion(std::cos(phi), std::sin(phi), 0.01 * u(rng), 0.01 * u(rng));
  p.gripper = std::move(gripper);
  for (const auto& g : p.gripper) {
    const auto px = project(p.cam, p.cam_from_plate * p.plate_from_gripper * g);
    EXPECT_TRUE(px);
    p.pixels.push_back(*px + noise_px * Eigen::Vector2d(n(rng), n(rng)));
  }
  return p;
}

double pose_error(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  return (a.matrix() - b.matrix()).cwiseAbs().maxCoeff();
}

}  // namespace

TEST(BackProjection, Eq8RecoversThePlatePointAndDepth) {
  std::mt19937_64 rng(21);
  const CameraModel cam = paper_camera();
  std::uniform_real_distribution<double> u(-0.03, 0.03);
  for (int i = 0; i < 200; ++i) {
    const Eigen::Isometry3d cp = random_plate_pose(rng);
    const double z = i % 2 ? 0.0 : 0.002;  // points off the plane at a known height too
    const Eigen::Vector3d w(u(rng), u(rng), z);
    const Eigen::Vector3d c = cp * w;
    double depth = 0.0;
    const auto back = back_project_to_plane(cam, cp, *project(cam, c), z, &depth);
    ASSERT_TRUE(back);
    EXPECT_LT((*back - w).norm(), 1e-12);
    EXPECT_NEAR(depth, c.z(), 1e-12);
  }
}

TEST(BackProjection, MissingThePlaneIsNullopt) {
  const CameraModel cam = paper_camera();
  // Plate plane containing the optical axis: the central ray is parallel to it.
  Eigen::Isometry3d edge_on = Eigen::Isometry3d::Identity();
  edge_on.linear() = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitX()).toRotationMatrix();
  edge_on.translation() << 0.0, 0.05, 0.1;
  EXPECT_FALSE(back_project_to_plane(cam, edge_on, Eigen::Vector2d(cam.cx, cam.cy)));
  // Plate behind the camera.
  Eigen::Isometry3d behind = Eigen::Isometry3d::Identity();
  behind.translation() << 0.0, 0.0, -0.1;
  EXPECT_FALSE(back_project_to_plane(cam, behind, Eigen::Vector2d(100.0, 100.0)));
}

TEST(Pcc, NoiseFreeRecoveryFromTwoToSixPoints) {
  std::mt19937_64 rng(1);
  const auto all = paper_gripper_points();
  for (size_t n : {size_t(2), size_t(3), size_t(4), size_t(6)}) {
    for (int trial = 0; trial < 50; ++trial) {
      const PccProblem p =
          make_problem(rng, std::vector<Eigen::Vector3d>(all.begin(), all.begin() + long(n)));
      for (PccMethod m : {PccMethod::kPaperLinear, PccMethod::kProcrustes}) {
        PccOptions o;
        o.method = m;
        const PccResult r = solve_pcc(p.cam, p.cam_from_plate, p.gripper, p.pixels, o);
        ASSERT_TRUE(r.ok()) << to_string(r.status);
        EXPECT_LT(pose_error(r.plate_from_gripper, p.plate_from_gripper), 1e-9) << n << " points";
        EXPECT_LT(pose_error(r.cam_from_gripper, p.cam_from_plate * p.plate_from_gripper), 1e-9);
        EXPECT_LT(r.residual_rms_m, 1e-10);
      }
    }
  }
}

TEST(Pcc, ResultIsAPlanarMotionOfEq7) {
  std::mt19937_64 rng(2);
  const PccProblem p = make_problem(rng, paper_gripper_points(), 0.3);
  for (PccMethod m : {PccMethod::kPaperLinear, PccMethod::kProcrustes}) {
    PccOptions o;
    o.method = m;
    const PccResult r = solve_pcc(p.cam, p.cam_from_plate, p.gripper, p.pixels, o);
    ASSERT_TRUE(r.ok());
    const Eigen::Matrix4d H = r.plate_from_gripper.matrix();
    // Eq 5 with m = z: (R - I) m = 0 and t^T m = 0; and q1^2 + q2^2 = 1.
    EXPECT_LT((H.block<3, 3>(0, 0) - Eigen::Matrix3d::Identity()).col(2).norm(), 1e-15);
    EXPECT_EQ(H(2, 3), 0.0);
    EXPECT_NEAR(r.q1 * r.q1 + r.q2 * r.q2, 1.0, 1e-15);
  }
}

TEST(Pcc, ProcrustesIsNeverWorseThanThePapersScaledLeastSquares) {
  // The paper's normalised solution is feasible for the constrained problem,
  // so the exact constrained optimum has a residual at most as large.
  std::mt19937_64 rng(3);
  int strictly_better = 0;
  for (int trial = 0; trial < 200; ++trial) {
    const PccProblem p = make_problem(rng, paper_gripper_points(), 0.5);
    PccOptions paper, exact;
    paper.method = PccMethod::kPaperLinear;
    exact.method = PccMethod::kProcrustes;
    const PccResult a = solve_pcc(p.cam, p.cam_from_plate, p.gripper, p.pixels, paper);
    const PccResult b = solve_pcc(p.cam, p.cam_from_plate, p.gripper, p.pixels, exact);
    ASSERT_TRUE(a.ok() && b.ok());
    EXPECT_LE(b.residual_rms_m, a.residual_rms_m * (1.0 + 1e-12));
    strictly_better += b.residual_rms_m < a.residual_rms_m * (1.0 - 1e-9);
    EXPECT_NE(a.q_norm_before_scaling, 1.0);  // noise: the unconstrained (q1,q2) is not unit
  }
  EXPECT_GT(strictly_better, 150);
}

TEST(Pcc, DegenerateAndBrokenInputs) {
  const CameraModel cam = paper_camera();
  std::mt19937_64 rng(4);
  const PccProblem p = make_problem(rng, paper_gripper_points());
  // Coincident gripper points: rotation unobservable -> status, not an exception.
  const std::vector<Eigen::Vector3d> same = {p.gripper[0], p.gripper[0]};
  const std::vector<Eigen::Vector2d> px2 = {p.pixels[0], p.pixels[0]};
  EXPECT_EQ(solve_pcc(cam, p.cam_from_plate, same, px2).status, PccStatus::kDegenerateGripperPoints);
  // Broken preconditions throw.
  EXPECT_THROW(solve_pcc(cam, p.cam_from_plate, {p.gripper[0]}, {p.pixels[0]}), std::invalid_argument);
  EXPECT_THROW(solve_pcc(cam, p.cam_from_plate, p.gripper, px2), std::invalid_argument);
  Eigen::Isometry3d flipped = p.cam_from_plate;
  flipped.linear() = flipped.linear() * Eigen::Vector3d(1, -1, -1).asDiagonal();
  EXPECT_THROW(solve_pcc(cam, flipped, p.gripper, p.pixels), std::invalid_argument);
  // ... and plate_facing_away mends a mirrored plate frame.
  const Eigen::Isometry3d mended = plate_facing_away(flipped);
  EXPECT_LT(pose_error(mended, p.cam_from_plate), 1e-15);
  EXPECT_EQ(pose_error(plate_facing_away(p.cam_from_plate), p.cam_from_plate), 0.0);  // untouched
  // A floor 5 cm below a horizontal camera: rays from the image's top row go up and miss it.
  Eigen::Isometry3d floor = Eigen::Isometry3d::Identity();
  floor.linear() = Eigen::AngleAxisd(-M_PI / 2, Eigen::Vector3d::UnitX()).toRotationMatrix();
  floor.translation() << 0.0, 0.05, 0.1;
  const std::vector<Eigen::Vector2d> top = {{100.0, 0.0}, {600.0, 0.0}};
  EXPECT_EQ(solve_pcc(cam, floor, {p.gripper[0], p.gripper[1]}, top).status, PccStatus::kRayMissesPlane);
}

TEST(Rectangle, RecoversCentreAxesSidesAndGripperCoordinates) {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const auto all = paper_gripper_points();
  const std::vector<Eigen::Vector2i> signs = {{-1, -1}, {1, -1}, {1, 1}, {-1, 1}};
  for (int trial = 0; trial < 100; ++trial) {
    const double phi = M_PI * u(rng);
    const Eigen::Isometry3d pg = planar_motion(std::cos(phi), std::sin(phi), 0.02 * u(rng), 0.02 * u(rng));
    std::vector<Eigen::Vector2d> xy;
    std::vector<Eigen::Vector3d> plate;
    for (const auto& g : all) plate.push_back(pg * g);
    for (int i = 0; i < 4; ++i) xy.push_back(plate[size_t(i)].head<2>());
    RectangleStatus st;
    const auto fit = fit_fingertip_rectangle(xy, signs, &st);
    ASSERT_TRUE(fit) << int(st);
    EXPECT_NEAR(fit->half_x, 0.025, 1e-12);
    EXPECT_NEAR(fit->half_y, 0.008, 1e-12);
    EXPECT_LT((fit->plate_from_gripper().matrix() - pg.matrix()).cwiseAbs().maxCoeff(), 1e-12);
    EXPECT_LT(fit->residual_rms_m, 1e-12);
    // Every corner's gripper coordinates, the outer ones included.
    const auto inferred = gripper_points_from_rectangle(*fit, plate);
    for (size_t i = 0; i < all.size(); ++i) EXPECT_LT((inferred[i] - all[i]).norm(), 1e-12);
  }
}

TEST(Rectangle, MirroredDegenerateAndBadLabels) {
  const std::vector<Eigen::Vector2i> signs = {{-1, -1}, {1, -1}, {1, 1}, {-1, 1}};
  const std::vector<Eigen::Vector2d> rect = {{-0.025, -0.008}, {0.025, -0.008}, {0.025, 0.008}, {-0.025, 0.008}};
  std::vector<Eigen::Vector2d> mirrored = rect;
  for (auto& p : mirrored) p.y() = -p.y();
  RectangleStatus st = RectangleStatus::kOk;
  EXPECT_FALSE(fit_fingertip_rectangle(mirrored, signs, &st));
  EXPECT_EQ(st, RectangleStatus::kMirrored);
  const std::vector<Eigen::Vector2d> collapsed = {{-0.025, 0.0}, {0.025, 0.0}, {0.025, 0.0}, {-0.025, 0.0}};
  EXPECT_FALSE(fit_fingertip_rectangle(collapsed, signs, &st));
  EXPECT_EQ(st, RectangleStatus::kDegenerate);
  EXPECT_THROW(fit_fingertip_rectangle(rect, {{-1, -1}, {1, -1}, {1, 1}, {1, 1}}), std::invalid_argument);
  EXPECT_THROW(fit_fingertip_rectangle({rect[0], rect[1]}, signs), std::invalid_argument);
}

TEST(Pcc, EndToEndWithInferredGripperPoints) {
  // Section 3: gripper coordinates not given; infer them from the rectangle
  // back-projected into the plate, then solve eq 10 with them.
  std::mt19937_64 rng(6);
  const PccProblem p = make_problem(rng, paper_gripper_points());
  std::vector<Eigen::Vector3d> plate;
  for (const auto& px : p.pixels) plate.push_back(*back_project_to_plane(p.cam, p.cam_from_plate, px));
  const auto fit = fit_fingertip_rectangle({plate[0].head<2>(), plate[1].head<2>(), plate[2].head<2>(),
                                            plate[3].head<2>()},
                                           {{-1, -1}, {1, -1}, {1, 1}, {-1, 1}});
  ASSERT_TRUE(fit);
  const auto gripper = gripper_points_from_rectangle(*fit, plate);
  const PccResult r = solve_pcc(p.cam, p.cam_from_plate, gripper, p.pixels);
  ASSERT_TRUE(r.ok());
  EXPECT_LT(pose_error(r.cam_from_gripper, p.cam_from_plate * p.plate_from_gripper), 1e-9);
}

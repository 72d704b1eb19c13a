// Benchmarks of the geometry core: PCC solve, the eq-17
// linear update for n = 3..6, the iterated update; OpenCV's solvePnP on the
// same correspondences runs beside as the reference for the iterated one.
#include <benchmark/benchmark.h>

#include <random>

#include <opencv2/calib3d.hpp>

#include "selfview/differential.h"
#include "selfview/pcc.h"
#include "../test/synthetic.h"

using namespace selfview;

namespace {

struct Problem {
  CameraModel cam = test::paper_camera();
  std::vector<Eigen::Vector3d> in_cam, gripper;
  std::vector<Eigen::Vector2d> observed;
  Eigen::Isometry3d cam_from_plate;
};

Problem make(size_t n, double angle) {
  std::mt19937_64 rng(42);
  std::normal_distribution<double> noise(0.0, 0.05);
  Problem p;
  const Eigen::Isometry3d motion = test::random_motion(rng, angle, angle * 0.1);
  const auto g = test::paper_gripper_points();
  for (size_t i = 0; i < n; ++i) {
    p.gripper.push_back(g[i]);
    p.in_cam.push_back(test::paper_cam_from_gripper() * g[i]);
    p.observed.push_back(*project(p.cam, motion * p.in_cam.back()) + Eigen::Vector2d(noise(rng), noise(rng)));
  }
  // For the PCC: the gripper pressed on a plate seen by the undisturbed camera.
  p.cam_from_plate = test::paper_cam_from_gripper();
  return p;
}

void BM_PccSolve(benchmark::State& state) {
  Problem p = make(size_t(state.range(0)), 0.0);
  for (auto _ : state) {
    PccResult r = solve_pcc(p.cam, p.cam_from_plate, p.gripper, p.observed);
    benchmark::DoNotOptimize(r.cam_from_gripper);
  }
}
BENCHMARK(BM_PccSolve)->Arg(2)->Arg(4)->Arg(6);

void BM_LinearUpdate(benchmark::State& state) {
  Problem p = make(size_t(state.range(0)), 0.013);
  const Eigen::Isometry3d cg = test::paper_cam_from_gripper();
  for (auto _ : state) {
    MotionEstimate e = solve_differential_motion(p.cam, p.in_cam, p.observed);
    Eigen::Isometry3d updated = update_exact(e.xi, cg);
    benchmark::DoNotOptimize(updated);
  }
}
BENCHMARK(BM_LinearUpdate)->DenseRange(3, 6);

void BM_IteratedUpdate(benchmark::State& state) {
  Problem p = make(size_t(state.range(0)), 0.04);
  IterationOptions o;
  o.sigma_px = 0.05;
  for (auto _ : state) {
    MotionEstimate e = refine_motion(p.cam, p.in_cam, p.observed, o);
    benchmark::DoNotOptimize(e.cam_new_from_cam);
  }
}
BENCHMARK(BM_IteratedUpdate)->Arg(4)->Arg(6);

// OpenCV's iterative PnP (Levenberg-Marquardt) from the same start, same points,
// with the same one-coefficient distortion given as k1 = -kdu (first order).
void BM_OpenCvSolvePnPIterative(benchmark::State& state) {
  Problem p = make(size_t(state.range(0)), 0.04);
  std::vector<cv::Point3d> obj;
  std::vector<cv::Point2d> img;
  for (size_t i = 0; i < p.in_cam.size(); ++i) {
    obj.emplace_back(p.in_cam[i].x(), p.in_cam[i].y(), p.in_cam[i].z());
    img.emplace_back(p.observed[i].x(), p.observed[i].y());
  }
  const cv::Matx33d K(p.cam.fx, 0, p.cam.cx, 0, p.cam.fy, p.cam.cy, 0, 0, 1);
  const std::vector<double> dist = {-p.cam.kdu, 0.0, 0.0, 0.0};
  for (auto _ : state) {
    cv::Vec3d rvec(0, 0, 0), tvec(0, 0, 0);
    cv::solvePnP(obj, img, K, dist, rvec, tvec, true, cv::SOLVEPNP_ITERATIVE);
    benchmark::DoNotOptimize(tvec);
  }
}
BENCHMARK(BM_OpenCvSolvePnPIterative)->Arg(4)->Arg(6);

}  // namespace

BENCHMARK_MAIN();

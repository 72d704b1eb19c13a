// On-line calibration: the calibrator's per-frame cost on a
// rendered 768x576 frame (corner extraction + gating + solve), and the
// recalibration by exterior orientation with ViSP against OpenCV solvePnP
// (IPPE, SQPnP) and our iterated solve for 4 and 5 points, with accuracy
// beside speed: counter tcp_rms_um is the TCP error (micrometres, rms over a
// fixed set of 200 noisy problems at the measured corner noise, 0.04 px).
#include <benchmark/benchmark.h>

#include <random>

#include <opencv2/core.hpp>

#include "../test/paper_scenario.h"
#include "selfview/online/calibrator.h"
#include "selfview/online/pose.h"
#include "selfview/sim/self_viewing.h"

using namespace selfview;

namespace {

struct FrameFixture {
  Scenario s = selfview::test::paper_scenario();
  sim::SelfViewSimulator sim{s};
  sim::Frame frame;
  FrameFixture() {
    std::mt19937_64 rng(5);
    frame = sim.render(sim.online_shot(9, sim.draw_disturbance(1, rng)));  // table2: ~4.5 mm
  }
};

const FrameFixture& frame_fx() {
  static const FrameFixture f;
  return f;
}

/// Tracking: the calibrator already holds the frame's pose (its prediction
/// is good), as on every frame after the first.
void calibrator_frame(benchmark::State& state, const online::OnlineOptions& o) {
  cv::setNumThreads(1);
  const FrameFixture& f = frame_fx();
  online::OnlineCalibrator cal(f.s.camera, f.s.gripper_points, f.s.fingers, f.frame.truth.shot.cam_from_gripper, o);
  double t = 0.0;
  int measured = 0, frames = 0;
  for (auto _ : state) {
    cal.set_reference(f.frame.truth.shot.cam_from_gripper);  // resets to the same prediction each time
    const auto r = cal.process(f.frame.image, t += 0.04);
    measured += r.measured;
    ++frames;
  }
  state.counters["measured"] = double(measured) / std::max(1, frames);
}

void BM_CalibratorFrame(benchmark::State& state) {
  online::OnlineOptions o;
  o.update_method = online::UpdateMethod(state.range(0));
  calibrator_frame(state, o);
}
BENCHMARK(BM_CalibratorFrame)
    ->Arg(int(online::UpdateMethod::kFirstOrder))
    ->Arg(int(online::UpdateMethod::kIterated))
    ->Unit(benchmark::kMicrosecond);

/// The iterated update's frame with every corner weighed alike
/// (weigh_corners_by_covariance false): the cost of the weights, in the same run.
void BM_CalibratorFrameCornersAlike(benchmark::State& state) {
  online::OnlineOptions o;
  o.weigh_corners_by_covariance = false;
  calibrator_frame(state, o);
}
BENCHMARK(BM_CalibratorFrameCornersAlike)->Unit(benchmark::kMicrosecond);

/// The first frame after the ~4.5 mm drift, predicted from the stale
/// reference: extraction widens its search, then one recalibration.
void BM_CalibratorFrameAfterDrift(benchmark::State& state) {
  cv::setNumThreads(1);
  const FrameFixture& f = frame_fx();
  online::OnlineCalibrator cal(f.s.camera, f.s.gripper_points, f.s.fingers, f.s.mount.cam_from_gripper());
  int recal = 0, frames = 0;
  for (auto _ : state) {
    cal.reset();
    const auto r = cal.process(f.frame.image, 0.0);
    recal += r.mode == online::OnlineMode::kRecalibrate;
    ++frames;
  }
  state.counters["recalibrated"] = double(recal) / std::max(1, frames);
}
BENCHMARK(BM_CalibratorFrameAfterDrift)->Unit(benchmark::kMicrosecond);

struct PoseProblems {
  CameraModel cam = selfview::test::paper_scenario().camera;
  std::vector<Eigen::Isometry3d> truth;
  std::vector<std::vector<Eigen::Vector3d>> pts;
  std::vector<std::vector<Eigen::Vector2d>> px;
  explicit PoseProblems(int n) {
    const Scenario& s = selfview::test::paper_scenario();
    std::vector<int> idx = s.inner_indices();
    if (n == 5) idx.push_back(s.outer_indices().at(0));
    std::mt19937_64 rng(606 + n);
    std::normal_distribution<double> g(0.0, 1.0);
    for (int k = 0; k < 200; ++k) {
      const size_t ci = size_t(k) % s.cases.size();
      const DisturbanceDraw d = draw_disturbance(s.cases[ci], s.mount.cam_from_gripper().translation(), rng);
      const Eigen::Isometry3d T =
          disturbance_cam_new_from_cam(d.axis_in_cam, s.cases[ci].pivot_in_cam, d.angle_rad) * s.mount.cam_from_gripper();
      std::vector<Eigen::Vector3d> P;
      std::vector<Eigen::Vector2d> Q;
      for (int i : idx) {
        P.push_back(s.gripper_points[size_t(i)].in_gripper);
        Q.push_back(*project(cam, T * P.back()) + 0.04 * Eigen::Vector2d(g(rng), g(rng)));
      }
      truth.push_back(T);
      pts.push_back(P);
      px.push_back(Q);
    }
  }
};

const PoseProblems& problems(int n) {
  static const PoseProblems p4(4), p5(5);
  return n == 4 ? p4 : p5;
}

void BM_Recalibration(benchmark::State& state) {
  cv::setNumThreads(1);
  const auto method = online::RecalibrationMethod(state.range(0));
  const PoseProblems& p = problems(int(state.range(1)));
  // Accuracy first, over all problems.
  double ss = 0.0;
  int ok = 0;
  for (size_t k = 0; k < p.truth.size(); ++k) {
    const auto r = online::solve_pose(p.cam, p.pts[k], p.px[k], method);
    if (!r.ok) continue;
    ss += (r.cam_from_model.translation() - p.truth[k].translation()).squaredNorm();
    ++ok;
  }
  size_t k = 0;
  for (auto _ : state) {
    const auto r = online::solve_pose(p.cam, p.pts[k], p.px[k], method);
    benchmark::DoNotOptimize(r.rms_px);
    k = (k + 1) % p.truth.size();
  }
  state.SetLabel(online::to_string(method));
  state.counters["tcp_rms_um"] = ok ? std::sqrt(ss / ok) * 1e6 : -1.0;
  state.counters["solved"] = double(ok) / double(p.truth.size());
}
BENCHMARK(BM_Recalibration)
    ->ArgsProduct({{int(online::RecalibrationMethod::kVisp), int(online::RecalibrationMethod::kIppe),
                    int(online::RecalibrationMethod::kSqpnp), int(online::RecalibrationMethod::kIterated)},
                   {4, 5}})
    ->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();

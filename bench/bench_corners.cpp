// Fingertip corner extraction: the six corners of one
// 768x576 on-line frame from a good prediction (the per-frame tracking
// path), after a 40 px jump (the widening search), and acquisition without a
// position prediction; OpenCV's cornerSubPix on the same six corners beside.
#include <benchmark/benchmark.h>

#include <opencv2/imgproc.hpp>

#include "selfview/detect/corners.h"
#include "selfview/sim/self_viewing.h"
#include "../test/paper_scenario.h"

using namespace selfview;
using namespace selfview::detect;
using namespace selfview::sim;

namespace {

struct Fixture {
  Scenario s = selfview::test::paper_scenario();
  SelfViewSimulator sim{s};
  Shot shot;
  Frame frame;
  std::vector<CornerModel> models;
  Fixture() {
    std::mt19937_64 rng(5);
    shot = sim.online_shot(9, sim.draw_disturbance(1, rng));  // table2: ~4.5 mm at the TCP
    frame = sim.render(shot);
    models = corner_models(s, shot.cam_from_gripper);
  }
};

const Fixture& fx() {
  static const Fixture f;
  return f;
}

void BM_ExtractCornersTracking(benchmark::State& state) {
  cv::setNumThreads(1);
  const Fixture& f = fx();
  for (auto _ : state) {
    auto obs = extract_corners(f.frame.image, f.s.camera, f.models, f.shot.cam_from_gripper);
    benchmark::DoNotOptimize(obs.data());
  }
}
BENCHMARK(BM_ExtractCornersTracking)->Unit(benchmark::kMicrosecond);

/// Six corners tracked from the true pose with options `o`.
void track_with(benchmark::State& state, const CornerOptions& o) {
  cv::setNumThreads(1);
  const Fixture& f = fx();
  for (auto _ : state) {
    auto obs = extract_corners(f.frame.image, f.s.camera, f.models, f.shot.cam_from_gripper, o);
    benchmark::DoNotOptimize(obs.data());
  }
}

// The same without the side lines (CornerOptions::side_edges): what they cost.
void BM_ExtractCornersTrackingNoSideLines(benchmark::State& state) {
  CornerOptions o;
  o.side_edges = false;
  track_with(state, o);
}
BENCHMARK(BM_ExtractCornersTrackingNoSideLines)->Unit(benchmark::kMicrosecond);

// The same with each edge's line fitted to every pixel along it (CornerOptions::pixel_line_fit): what
// that fit costs.
void BM_ExtractCornersTrackingPixelLineFit(benchmark::State& state) {
  CornerOptions o;
  o.pixel_line_fit = true;
  track_with(state, o);
}
BENCHMARK(BM_ExtractCornersTrackingPixelLineFit)->Unit(benchmark::kMicrosecond);

void BM_ExtractCornersAfterJump(benchmark::State& state) {
  cv::setNumThreads(1);
  const Fixture& f = fx();
  const Eigen::Isometry3d stale = f.s.mount.cam_from_gripper();  // ~40 px off
  for (auto _ : state) {
    auto obs = extract_corners(f.frame.image, f.s.camera, f.models, stale);
    benchmark::DoNotOptimize(obs.data());
  }
}
BENCHMARK(BM_ExtractCornersAfterJump)->Unit(benchmark::kMicrosecond);

void BM_AcquireCorners(benchmark::State& state) {
  cv::setNumThreads(1);
  const Fixture& f = fx();
  for (auto _ : state) {
    auto obs = acquire_corners(f.frame.image, f.s.camera, f.models, f.s.mount.cam_from_gripper());
    benchmark::DoNotOptimize(obs.data());
  }
}
BENCHMARK(BM_AcquireCorners)->Unit(benchmark::kMillisecond);

// OpenCV's cornerSubPix from the same good predictions (a saddle-point
// refiner; not an edge-intersection method: speed reference only).
void BM_OpenCvCornerSubPix(benchmark::State& state) {
  cv::setNumThreads(1);
  const Fixture& f = fx();
  std::vector<cv::Point2f> start;
  for (const auto& c : f.frame.truth.corners) start.emplace_back(float(c.px.x() + 0.7), float(c.px.y() - 0.6));
  for (auto _ : state) {
    std::vector<cv::Point2f> pts = start;
    cv::cornerSubPix(f.frame.image, pts, cv::Size(5, 5), cv::Size(-1, -1),
                     cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 30, 0.001));
    benchmark::DoNotOptimize(pts.data());
  }
}
BENCHMARK(BM_OpenCvCornerSubPix)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();

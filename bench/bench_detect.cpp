// Plate detection benchmarks: one rendered 768x576
// view on one core.
#include <benchmark/benchmark.h>

#include <opencv2/core.hpp>

#include "selfview/detect/plate.h"
#include "selfview/sim/self_viewing.h"
#include "../test/paper_scenario.h"

using namespace selfview;
using namespace selfview::sim;

namespace {

const Scenario& paper() { return selfview::test::paper_scenario(); }

/// Circles detection with the camera (lattice, sub-pixel centres, bias
/// correction); arg 0: a plate-only view, 1: a PCC view (fingers on the plate).
void BM_DetectPlate(benchmark::State& state) {
  cv::setNumThreads(1);
  const SelfViewSimulator sim(paper());
  std::mt19937_64 rng(3);
  const Shot shot = state.range(0) == 0 ? sim.random_plate_shot(rng) : sim.random_pcc_shot(rng);
  const cv::Mat image = sim.render(shot).image;
  const detect::PlatePattern pattern = detect::PlatePattern::parse("circles:8x8:0.01:0.005");
  size_t points = 0;
  for (auto _ : state) {
    const detect::PlateDetection d = detect::detect_plate(image, pattern, {}, &paper().camera);
    points = d.points.size();
    benchmark::DoNotOptimize(d.points.data());
  }
  state.counters["discs"] = double(points);
}
BENCHMARK(BM_DetectPlate)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();

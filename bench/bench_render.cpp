// Renderer benchmarks: one 768x576 frame of each
// kind on one core, the renderer alone and with the imaging effects.
#include <benchmark/benchmark.h>

#include <opencv2/core.hpp>

#include "selfview/sim/imaging.h"
#include "selfview/sim/self_viewing.h"
#include "../test/paper_scenario.h"

using namespace selfview;
using namespace selfview::sim;

namespace {

const Scenario& paper() { return selfview::test::paper_scenario(); }

Shot shot_of(const SelfViewSimulator& sim, int kind) {
  std::mt19937_64 rng(3);
  if (kind == 0) return sim.online_shot(7);
  if (kind == 1) return sim.random_pcc_shot(rng);
  return sim.random_plate_shot(rng);
}

void BM_RenderRadiance(benchmark::State& state) {
  cv::setNumThreads(1);
  const SelfViewSimulator sim(paper());
  const Shot shot = shot_of(sim, int(state.range(0)));
  const Scene scene = sim.scene(shot);
  std::vector<float> radiance;
  RenderStats stats;
  for (auto _ : state) {
    sim.renderer().render(scene, &radiance, &stats);
    benchmark::DoNotOptimize(radiance.data());
  }
  state.counters["supersampled_px"] = stats.supersampled_pixels;
}
BENCHMARK(BM_RenderRadiance)->Arg(0)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond);

void BM_Expose(benchmark::State& state) {
  cv::setNumThreads(1);
  const SelfViewSimulator sim(paper());
  std::vector<float> radiance;
  sim.renderer().render(sim.scene(sim.online_shot(7)), &radiance);
  std::uint64_t seed = 1;
  for (auto _ : state) {
    cv::Mat img = expose(paper().camera, radiance, sim.exposure(), seed++);
    benchmark::DoNotOptimize(img.data);
  }
}
BENCHMARK(BM_Expose)->Unit(benchmark::kMillisecond);

// The whole on-line frame as the node's simulated source produces it:
// scene, radiance, imaging (no ground truth).
void BM_OnlineFrame(benchmark::State& state) {
  cv::setNumThreads(1);
  const SelfViewSimulator sim(paper());
  std::vector<float> radiance;
  std::uint64_t seed = 1;
  for (auto _ : state) {
    const Shot shot = sim.online_shot(seed++);
    sim.renderer().render(sim.scene(shot), &radiance);
    cv::Mat img = expose(paper().camera, radiance, sim.exposure(), shot.seed);
    benchmark::DoNotOptimize(img.data);
  }
}
BENCHMARK(BM_OnlineFrame)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();

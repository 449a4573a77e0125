// Cost of the synthetic street generator (drivers/sim): one full frame (HDL-64E-like scan of
// ~130k rays + a 1242×375 rendered image with labels), each sensor alone, and opening a 1 km,
// 1000-frame drive (scene + trajectory, no frame generated).
//   build-*/bench/semmap_sim_bench --benchmark_min_time=2
#include <benchmark/benchmark.h>

#include <string>

#include "drivers/sim/street.hpp"
#include "drivers/sim/street_scene.hpp"

namespace {

void generateFrames(benchmark::State& state, const std::string& uri) {
  const semmap::SimStreetSource source(semmap::SimStreetParams::fromUri(uri), uri);
  std::size_t i = 0;
  std::int64_t points = 0;
  for (auto _ : state) {
    const semmap::Frame frame = source.frame(i++ % source.size());
    points += frame.points_lidar.rows();
    benchmark::DoNotOptimize(frame.image_bgr.data);
  }
  state.counters["points/frame"] = benchmark::Counter(static_cast<double>(points) / static_cast<double>(state.iterations()));
  state.counters["primitives"] = static_cast<double>(source.scene().scene().size());
}

void BM_SimStreetFullFrame(benchmark::State& state) { generateFrames(state, "sim:street?frames=20&seed=3"); }
void BM_SimStreetLidarOnly(benchmark::State& state) { generateFrames(state, "sim:street?frames=20&seed=3&camera=0"); }
void BM_SimStreetCameraOnly(benchmark::State& state) { generateFrames(state, "sim:street?frames=20&seed=3&lidar=0"); }

void BM_SimStreetOpen1kmDrive(benchmark::State& state) {
  const std::string uri = "sim:street?frames=1000&length_m=1000&seed=3&lidar=0";
  for (auto _ : state) {
    const semmap::SimStreetSource source(semmap::SimStreetParams::fromUri(uri), uri);
    benchmark::DoNotOptimize(source.size());
    state.counters["primitives"] = static_cast<double>(source.scene().scene().size());
  }
}

BENCHMARK(BM_SimStreetFullFrame)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_SimStreetLidarOnly)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_SimStreetCameraOnly)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_SimStreetOpen1kmDrive)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();

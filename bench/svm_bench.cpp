// SVM evaluation speed, points per second: libsvm's sparse svm_predict_values against the
// dense bank (exact, double GEMM) and the reduced-set fast kernel (float GEMM + vectorised exp),
// for one classifier on synthetic 36-dim data (the extgeom feature set's width), and the whole
// shipped model's Model::posteriors when models/default.smm exists.
//   build/bench/semmap_svm_bench --benchmark_counters_tabular=true
#include <benchmark/benchmark.h>

#include <fstream>
#include <memory>
#include <random>

#include "pipeline/model.hpp"
#include "pipeline/svm.hpp"

namespace semmap {
namespace {

constexpr int kDims = 36;
constexpr int kQueries = 20000;

struct Fixture {
  SampleMatrix train, queries;
  std::vector<std::uint8_t> labels;
  std::unique_ptr<LibsvmModel> libsvm;
  RbfBank exact, fast, dense_float;
};

/// Two overlapping classes in [-1, 1]^36 (as scaled features are): enough overlap for a
/// realistic share of support vectors.
SampleMatrix randomRows(int n, std::mt19937& rng, std::vector<std::uint8_t>* labels) {
  std::normal_distribution<float> g(0.0f, 0.35f);
  SampleMatrix x(n, kDims);
  for (int i = 0; i < n; ++i) {
    const bool pos = i % 2 == 0;
    if (labels) labels->push_back(pos);
    for (int j = 0; j < kDims; ++j) x(i, j) = std::clamp(g(rng) + (pos && j < 6 ? 0.3f : 0.0f), -1.0f, 1.0f);
  }
  return x;
}

const Fixture& fixture() {
  static const Fixture f = [] {
    Fixture fx;
    std::mt19937 rng(1);
    fx.train = randomRows(4000, rng, &fx.labels);
    fx.queries = randomRows(kQueries, rng, nullptr);
    const SvmParams params{8.0, 1.0 / kDims};
    fx.libsvm = std::make_unique<LibsvmModel>(fx.train, fx.labels, params);
    fx.exact = makeExactBank(fx.train, {trainRbfSvm(fx.train, fx.labels, params)});
    ReducedSetOptions reduce;
    fx.fast = reduceBank(fx.exact, reduce);
    reduce.centres = 0;
    fx.dense_float = reduceBank(fx.exact, reduce);
    return fx;
  }();
  return f;
}

void report(benchmark::State& state, std::size_t points, std::size_t basis) {
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()) * static_cast<std::int64_t>(points));
  state.counters["basis"] = static_cast<double>(basis);
  state.counters["points/s"] = benchmark::Counter(static_cast<double>(points), benchmark::Counter::kIsIterationInvariantRate);
}

void BM_LibsvmPredictValues(benchmark::State& state) {
  const Fixture& f = fixture();
  const int n = 2000;  // libsvm is slow; a subset keeps the run short (rate is per point)
  for (auto _ : state) {
    double sum = 0;
    for (int i = 0; i < n; ++i) sum += f.libsvm->decisionValue(f.queries.row(i).data(), kDims);
    benchmark::DoNotOptimize(sum);
  }
  report(state, n, static_cast<std::size_t>(f.libsvm->numSupportVectors()));
}
BENCHMARK(BM_LibsvmPredictValues)->Unit(benchmark::kMillisecond);

void BM_DenseExactDouble(benchmark::State& state) {
  const Fixture& f = fixture();
  for (auto _ : state) benchmark::DoNotOptimize(f.exact.evaluateExact(f.queries));
  report(state, kQueries, static_cast<std::size_t>(f.exact.basis.rows()));
}
BENCHMARK(BM_DenseExactDouble)->Unit(benchmark::kMillisecond);

void BM_DenseAllSupportVectorsFloat(benchmark::State& state) {
  const Fixture& f = fixture();
  for (auto _ : state) benchmark::DoNotOptimize(f.dense_float.evaluateFast(f.queries));
  report(state, kQueries, static_cast<std::size_t>(f.dense_float.basis.rows()));
}
BENCHMARK(BM_DenseAllSupportVectorsFloat)->Unit(benchmark::kMillisecond);

void BM_ReducedSetFast(benchmark::State& state) {
  const Fixture& f = fixture();
  for (auto _ : state) benchmark::DoNotOptimize(f.fast.evaluateFast(f.queries));
  report(state, kQueries, static_cast<std::size_t>(f.fast.basis.rows()));
}
BENCHMARK(BM_ReducedSetFast)->Unit(benchmark::kMillisecond);

/// The shipped model on random feature rows with both kinds of evidence.
const Model* shippedModel() {
  static const std::unique_ptr<Model> model = []() -> std::unique_ptr<Model> {
    std::ifstream in(SEMMAP_SOURCE_DIR "/models/default.smm", std::ios::binary);
    if (!in) return nullptr;
    return std::make_unique<Model>(Model::read(in, "models/default.smm"));
  }();
  return model.get();
}

void BM_ShippedModelPosteriors(benchmark::State& state) {
  const Model* m = shippedModel();
  if (!m) {
    state.SkipWithError("models/default.smm not found");
    return;
  }
  std::mt19937 rng(2);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  const int n = static_cast<int>(state.range(1));
  FeatureMatrix full(n, feature_col::kFullDims);
  std::vector<std::uint8_t> ground(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < feature_col::kFullDims; ++j) full(i, j) = u(rng);
    ground[static_cast<std::size_t>(i)] = i % 2;
  }
  ClassifyOptions options;
  options.kernel = state.range(0) ? ClassifyOptions::Kernel::kExact : ClassifyOptions::Kernel::kFast;
  for (auto _ : state) benchmark::DoNotOptimize(m->posteriors(full, true, ground, options));
  report(state, static_cast<std::size_t>(n), state.range(0) ? m->numSupportVectors() : m->numFastCentres());
}
BENCHMARK(BM_ShippedModelPosteriors)->ArgNames({"exact", "points"})->Args({0, 20000})->Args({1, 2000})->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace semmap

BENCHMARK_MAIN();

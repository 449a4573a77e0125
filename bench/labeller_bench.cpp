// Labelling speed on a real KITTI raw frame (2011_09_26_drive_0052, ~114k points, 1242×375):
// the whole Labeller::label and each of its stages (Table 8's rows).
//
//   build/bench/semmap_labeller_bench [--benchmark_filter=Label] [--benchmark_repetitions=5]
//
// Data: ../shared/data (beside the repository) or $SEMMAP_SHARED_DATA, else the shipped sample
// data/sample/kitti-raw. Model: $SEMMAP_MODEL, else models/default.smm. A benchmark whose input
// is missing reports an error instead of a number.
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <numeric>
#include <optional>
#include <string>

#include "drivers/source.hpp"
#include "pipeline/appearance.hpp"
#include "pipeline/labeller.hpp"
#include "pipeline/labeller_options.hpp"
#include "pipeline/model.hpp"
#include "pipeline/planes.hpp"
#include "pipeline/projection.hpp"
#include "pipeline/segmentation.hpp"
#include "pipeline/vote.hpp"

namespace {

namespace fs = std::filesystem;
using namespace semmap;

std::optional<std::string> kittiDrive() {
  const char* env = std::getenv("SEMMAP_SHARED_DATA");
  const std::string shared = env ? env : SEMMAP_SOURCE_DIR "/../shared/data";
  for (const std::string& p : {shared + "/kitti-raw/2011_09_26/2011_09_26_drive_0052_sync",
                               std::string(SEMMAP_SOURCE_DIR "/data/sample/kitti-raw/2011_09_26/2011_09_26_drive_0052_sync")})
    if (fs::exists(p)) return p;
  return std::nullopt;
}

/// Frame 0 of the drive, loaded once (nullptr when no data is available).
const Frame* realFrame() {
  static const std::unique_ptr<Frame> frame = []() -> std::unique_ptr<Frame> {
    const auto path = kittiDrive();
    if (!path) return nullptr;
    return std::make_unique<Frame>(openSource(*path)->frame(0));
  }();
  return frame.get();
}

std::shared_ptr<const Model> realModel() {
  static const std::shared_ptr<const Model> model = []() -> std::shared_ptr<const Model> {
    const char* env = std::getenv("SEMMAP_MODEL");
    const std::string path = env ? env : SEMMAP_SOURCE_DIR "/models/default.smm";
    std::ifstream in(path, std::ios::binary);
    if (!in) return nullptr;
    return std::make_shared<const Model>(Model::read(in, path));
  }();
  return model;
}

#define SEMMAP_NEED_FRAME(state)                                                             \
  const Frame* frame = realFrame();                                                          \
  if (!frame) {                                                                              \
    (state).SkipWithError("no KITTI raw drive in ../shared/data or data/sample/kitti-raw"); \
    return;                                                                                  \
  }

const LabellerOptions kDefaults;

/// The vote's segmentation as the Labeller runs it: the model's k and minimum size (the former
/// defaults without a model).
SegmentationOptions voteSegmentation() {
  SegmentationOptions o = kDefaults.segmentation;
  if (const auto model = realModel()) {
    o.k = model->segmentation().k;
    o.min_size_px = static_cast<int>(model->segmentation().min_size_px);
  }
  return o;
}

std::vector<std::uint32_t> culledRows(const Frame& f) {
  return cullToFrustum(f.points_lidar, f.camera, f.T_camera_lidar, kDefaults.projection, kDefaults.cull_margin_m);
}

PointMatrix gather(const PointMatrix& points, const std::vector<std::uint32_t>& rows) {
  PointMatrix out(static_cast<Eigen::Index>(rows.size()), 4);
  for (std::size_t k = 0; k < rows.size(); ++k) out.row(static_cast<Eigen::Index>(k)) = points.row(rows[k]);
  return out;
}

void BM_Cull(benchmark::State& state) {
  SEMMAP_NEED_FRAME(state);
  for (auto _ : state) benchmark::DoNotOptimize(culledRows(*frame));
  state.counters["points"] = static_cast<double>(frame->points_lidar.rows());
}
BENCHMARK(BM_Cull)->Unit(benchmark::kMillisecond);

/// arg 0: plane segmentation on the culled cloud (default); 1: on the whole scan (the paper).
void BM_PlaneSegmentation(benchmark::State& state) {
  SEMMAP_NEED_FRAME(state);
  const PointMatrix cloud = state.range(0) == 0 ? gather(frame->points_lidar, culledRows(*frame)) : frame->points_lidar;
  PlaneSegmentation seg;
  for (auto _ : state) {
    seg = segmentPlanes(cloud, kDefaults.planes);
    benchmark::DoNotOptimize(seg.patches.data());
  }
  std::size_t in_patch = 0;
  for (const auto p : seg.patch_of_point) in_patch += p >= 0;
  state.counters["points"] = static_cast<double>(cloud.rows());
  state.counters["patches"] = static_cast<double>(seg.patches.size());
  state.counters["in_patch_frac"] = static_cast<double>(in_patch) / static_cast<double>(cloud.rows());
  state.counters["ground_fitted"] = seg.ground.fitted ? 1 : 0;
}
BENCHMARK(BM_PlaneSegmentation)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

void BM_GeometricFeaturesOfPoi(benchmark::State& state) {
  SEMMAP_NEED_FRAME(state);
  const PointMatrix cloud = gather(frame->points_lidar, culledRows(*frame));
  const PlaneSegmentation seg = segmentPlanes(cloud, kDefaults.planes);
  const ProjectedPoints poi = projectToImage(cloud, frame->camera, frame->T_camera_lidar, kDefaults.projection);
  FeatureMatrix full(static_cast<Eigen::Index>(poi.size()), feature_col::kFullDims);
  for (auto _ : state) {
    geometricFeatures(cloud, seg, kDefaults.planes, poi.index, full);
    benchmark::DoNotOptimize(full.data());
  }
  state.counters["poi"] = static_cast<double>(poi.size());
}
BENCHMARK(BM_GeometricFeaturesOfPoi)->Unit(benchmark::kMillisecond);

void BM_Projection(benchmark::State& state) {
  SEMMAP_NEED_FRAME(state);
  const PointMatrix cloud = gather(frame->points_lidar, culledRows(*frame));
  for (auto _ : state)
    benchmark::DoNotOptimize(projectToImage(cloud, frame->camera, frame->T_camera_lidar, kDefaults.projection));
}
BENCHMARK(BM_Projection)->Unit(benchmark::kMillisecond);

void BM_PrepareAppearanceImage(benchmark::State& state) {
  SEMMAP_NEED_FRAME(state);
  for (auto _ : state) benchmark::DoNotOptimize(prepareAppearanceImage(frame->image_bgr));
}
BENCHMARK(BM_PrepareAppearanceImage)->Unit(benchmark::kMillisecond);

/// Appearance features of every POI; arg 1 adds the SIFT texture descriptor, arg 2 the
/// gradient-orientation histogram.
void BM_AppearanceOfAllPoi(benchmark::State& state) {
  SEMMAP_NEED_FRAME(state);
  const ProjectedPoints poi =
      projectToImage(frame->points_lidar, frame->camera, frame->T_camera_lidar, kDefaults.projection);
  const AppearanceImage image = prepareAppearanceImage(frame->image_bgr);
  AppearanceOptions options = kDefaults.appearance;
  options.focal_px = frame->camera.K(0, 0);
  options.descriptor = state.range(0) == 1   ? TextureDescriptor::kSift
                       : state.range(0) == 2 ? TextureDescriptor::kGradientHistogram
                                             : TextureDescriptor::kNone;
  FeatureMatrix full(static_cast<Eigen::Index>(poi.size()), feature_col::kFullDims);
  for (auto _ : state) {
    computeAppearanceFeatures(image, poi.uv_px, poi.depth_m, options, full);
    benchmark::DoNotOptimize(full.data());
  }
  state.counters["poi"] = static_cast<double>(poi.size());
}
BENCHMARK(BM_AppearanceOfAllPoi)->Arg(0)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond);

/// Felzenszwalb-Huttenlocher of the whole image at scale arg0/100; arg1 0: semmap's
/// implementation (default), 1: OpenCV's GraphSegmentation (the reference), same run.
void BM_ImageSegmentation(benchmark::State& state) {
  SEMMAP_NEED_FRAME(state);
  SegmentationOptions options = voteSegmentation();
  options.scale = static_cast<double>(state.range(0)) / 100.0;
  options.implementation = state.range(1) == 1 ? SegmentationOptions::Implementation::kOpenCV
                                               : SegmentationOptions::Implementation::kSemmap;
  ImageSegmentation seg;
  for (auto _ : state) {
    seg = segmentImage(frame->image_bgr, options);
    benchmark::DoNotOptimize(seg.labels.data);
  }
  state.counters["segments"] = seg.num_segments;
}
BENCHMARK(BM_ImageSegmentation)->ArgsProduct({{50, 100}, {0, 1}})->Unit(benchmark::kMillisecond);

void BM_SampleAndVote(benchmark::State& state) {
  SEMMAP_NEED_FRAME(state);
  const ProjectedPoints poi =
      projectToImage(frame->points_lidar, frame->camera, frame->T_camera_lidar, kDefaults.projection);
  const ImageSegmentation seg = segmentImage(frame->image_bgr, voteSegmentation());
  std::vector<std::int32_t> segment_of_poi(poi.size());
  std::vector<Eigen::Vector3f> positions(poi.size());
  for (std::size_t k = 0; k < poi.size(); ++k) {
    segment_of_poi[k] = seg.segmentAt(poi.uv_px[k]);
    positions[k] = frame->points_lidar.row(poi.index[k]).head<3>().transpose();
  }
  for (auto _ : state) {
    const auto voters =
        sampleVoters(segment_of_poi, positions, seg.num_segments, kDefaults.max_classified_per_segment);
    // Posteriors here are a stand-in of the right shape: this times the vote, not a classifier.
    const Eigen::MatrixXf posterior = Eigen::MatrixXf::Constant(static_cast<Eigen::Index>(voters.size()), 10, 0.1f);
    std::vector<std::int32_t> segment_of_voter(voters.size());
    for (std::size_t k = 0; k < voters.size(); ++k) segment_of_voter[k] = segment_of_poi[voters[k]];
    benchmark::DoNotOptimize(voteBySegment(posterior, segment_of_voter, seg.num_segments));
    state.counters["voters"] = static_cast<double>(voters.size());
  }
}
BENCHMARK(BM_SampleAndVote)->Unit(benchmark::kMillisecond);

/// The whole Labeller::label. arg 0: default (fast) options; 1: the paper's exact method;
/// 2: default options on one thread (its CPU time is the whole work, even on a busy machine).
void BM_Label(benchmark::State& state) {
  SEMMAP_NEED_FRAME(state);
  const auto model = realModel();
  if (!model) {
    state.SkipWithError("no model: set SEMMAP_MODEL or train models/default.smm");
    return;
  }
  LabellerOptions options = state.range(0) == 1 ? LabellerOptions::paperExact() : LabellerOptions{};
  if (state.range(0) == 2) options.threads = 1;
  const Labeller labeller(model, options);
  LabelledScan scan;
  std::vector<std::pair<std::string, double>> stage_sum;
  for (auto _ : state) {
    scan = labeller.label(*frame);
    if (stage_sum.empty()) stage_sum = scan.timings.ms;
    else
      for (std::size_t k = 0; k < stage_sum.size() && k < scan.timings.ms.size(); ++k)
        stage_sum[k].second += scan.timings.ms[k].second;
  }
  const double n = static_cast<double>(state.iterations());
  for (const auto& [stage, ms] : stage_sum) state.counters[stage + "_ms"] = ms / n;
  state.counters["labelled"] = static_cast<double>(scan.size());
}
BENCHMARK(BM_Label)->Arg(0)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();

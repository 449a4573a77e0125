// Map store benchmarks: integrate a KITTI-size labelled scan at 0.1 m (endpoint
// updates; free-space ray casting against stock octomap::OcTree::insertPointCloud on the same
// points), nearest-class query latency on a 1 km synthetic drive, memory per km, and the
// fusion report (per-class IoU, single-frame vs fused) on synthetic drives and SemanticKITTI.
//
// Run: build/bench/semmap_mapstore_bench [--benchmark_filter=...] [--no_reports]; the report
// sections after the Google Benchmark table are measured in the same process.
// BM_WriterFrameOnKilometre is the daemon writer thread's whole per-frame work.
#include <benchmark/benchmark.h>
#include <octomap/OcTree.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <random>
#include <string>
#include <thread>

#include <malloc.h>

#include "drivers/source.hpp"
#include "mapstore/semantic_map.hpp"
#include "pipeline/error.hpp"
#include "tests/mapstore/street_scene.hpp"

namespace semmap {
namespace {

std::string scratch(const std::string& tag) {
  const auto dir = std::filesystem::temp_directory_path() / ("semmap-mapstore-bench-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const auto p = dir / (tag + ".db");
  std::filesystem::remove(p);
  return p.string();
}

/// A KITTI-size labelled scan: 32 beams at 0.55° ≈ the ~20k points a KITTI frame has inside
/// the camera's view.
test::StreetParams kittiSize(double length_m) {
  test::StreetParams p;
  p.length_m = length_m;
  p.step_m = 1.0;
  p.beams = 32;
  p.azimuth_step_deg = 0.55;
  p.max_range_m = 60.0;
  return p;
}

const std::vector<test::SyntheticFrame>& benchFrames() {
  static const std::vector<test::SyntheticFrame> frames = [] {
    test::StreetScene scene(kittiSize(20));
    std::vector<test::SyntheticFrame> f;
    for (std::size_t i = 0; i < scene.frames(); ++i) f.push_back(scene.frame(i));
    return f;
  }();
  return frames;
}

MapOptions mapOptions(const GeoPoint& origin) {
  MapOptions o;
  o.origin = origin;
  o.resolution_m = 0.1;
  o.tile_size_m = 64.0;
  return o;
}

void integrateLoop(benchmark::State& state, bool ray_cast) {
  const auto& frames = benchFrames();
  auto map = SemanticMap::open(scratch(ray_cast ? "ray" : "endpoints"), mapOptions(frames[0].pose.enu_origin.value()));
  const auto run = map->beginRun("bench", "noisy");
  IntegrateOptions io;
  io.ray_cast_free_space = ray_cast;
  std::int64_t stamp = 1;
  std::size_t i = 0, points = 0;
  for (auto _ : state) {
    LabelledScan scan = frames[i % frames.size()].scan;
    scan.stamp_ns = stamp++;
    points += scan.size();
    benchmark::DoNotOptimize(map->integrate(run, scan, frames[i % frames.size()].pose, io));
    ++i;
  }
  state.counters["points/scan"] = double(points) / double(i);
}

void BM_IntegrateEndpoints(benchmark::State& state) { integrateLoop(state, false); }
void BM_IntegrateRayCast(benchmark::State& state) { integrateLoop(state, true); }

octomap::Pointcloud worldCloud(const test::SyntheticFrame& f) {
  octomap::Pointcloud cloud;
  for (Eigen::Index k = 0; k < f.scan.points_lidar.rows(); ++k) {
    const Eigen::Vector3d w = f.pose.T_world_lidar * f.scan.points_lidar.row(k).head<3>().transpose().cast<double>();
    cloud.push_back(float(w.x()), float(w.y()), float(w.z()));
  }
  return cloud;
}

void BM_OctomapInsertPointCloud(benchmark::State& state) {
  const auto& frames = benchFrames();
  std::vector<octomap::Pointcloud> clouds;
  for (const auto& f : frames) clouds.push_back(worldCloud(f));
  octomap::OcTree tree(0.1);
  std::size_t i = 0;
  for (auto _ : state) {
    const auto& f = frames[i % frames.size()];
    const Eigen::Vector3d o = f.pose.T_world_lidar.translation();
    tree.insertPointCloud(clouds[i % frames.size()], octomap::point3d(float(o.x()), float(o.y()), float(o.z())), 60.0);
    ++i;
  }
}

/// The daemon's writer thread per frame: server/daemon.cpp's writeLoop calls only
/// SemanticMap::integrate (aggregation, SQLite commit, applying the frame to the writer's
/// trees, patching and publishing the readers' snapshots, the periodic tile flush), with the
/// daemon's defaults (512 MiB budget, flush every 500 frames, endpoint updates). The map
/// already holds a 1 km drive with every tile's snapshot published (as after the daemon's
/// warm-up); a second run drives the street again from 100 m on, so every frame lands on busy
/// tiles and the writer loads and evicts trees as a robot re-driving a mapped street makes it.
/// Each frame is generated with the timers paused: CPU time is the writer's cost per frame.
/// Arg 1: the writer reads the file through a memory map (MapOptions::sqlite_mmap_bytes).
struct KilometreWriter {
  std::unique_ptr<test::StreetScene> scene;
  std::unique_ptr<SemanticMap> map;
  std::int64_t run = 0;
  std::int64_t stamp = 1;
  std::size_t next = 100;

  static KilometreWriter& instance(bool mmap) {
    if (mmap) {
      static KilometreWriter mapped = make(true);
      return mapped;
    }
    static KilometreWriter plain = make(false);
    return plain;
  }

  static KilometreWriter make(bool mmap) {
    KilometreWriter k;
    const test::StreetParams p = kittiSize(1000);
    k.scene = std::make_unique<test::StreetScene>(p);
    MapOptions o = mapOptions(p.origin);
    o.memory_budget_bytes = std::size_t(512) << 20;
    o.flush_every_frames = 500;
    o.sqlite_mmap_bytes = mmap ? std::size_t(1) << 30 : 0;
    k.map = SemanticMap::open(scratch(mmap ? "writer-km-mmap" : "writer-km"), o);
    const auto first = k.map->beginRun("1km", "noisy");
    for (std::size_t i = 0; i < k.scene->frames(); ++i) {
      const auto f = k.scene->frame(i);
      k.map->integrate(first, f.scan, f.pose);
    }
    k.map->flush();
    k.run = k.map->beginRun("1km-again", "noisy");
    return k;
  }
};

void BM_WriterFrameOnKilometre(benchmark::State& state) {
  KilometreWriter& w = KilometreWriter::instance(state.range(0) == 1);
  std::size_t points = 0, n = 0;
  for (auto _ : state) {
    state.PauseTiming();
    test::SyntheticFrame f = w.scene->frame(w.next);
    w.next = w.next + 1 < w.scene->frames() ? w.next + 1 : 100;
    f.scan.stamp_ns = w.stamp++;
    points += f.scan.size();
    state.ResumeTiming();
    benchmark::DoNotOptimize(w.map->integrate(w.run, f.scan, f.pose));
    ++n;
  }
  state.counters["points/scan"] = double(points) / double(std::max<std::size_t>(n, 1));
}

BENCHMARK(BM_IntegrateEndpoints)->Unit(benchmark::kMillisecond)->MinTime(2.0);
BENCHMARK(BM_WriterFrameOnKilometre)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->MinTime(5.0);
BENCHMARK(BM_IntegrateRayCast)->Unit(benchmark::kMillisecond)->MinTime(2.0);
BENCHMARK(BM_OctomapInsertPointCloud)->Unit(benchmark::kMillisecond)->MinTime(2.0);

// ---- the report sections --------------------------------------------------------------------

/// Bytes the allocator has handed out and not got back (glibc): the map's real footprint,
/// unlike RSS, which keeps pages freed by earlier benchmarks.
double heapInUseMb() { return double(mallinfo2().uordblks) / (1 << 20); }

/// A field of /proc/self/status in MB ("VmRSS:" all resident pages, "RssAnon:" those not
/// backed by a file: the writer's SQLite connection reads the map file through mmap, whose
/// clean pages count in VmRSS but are the kernel's page cache, reclaimable at any time).
double statusMb(const std::string& field) {
  std::ifstream in("/proc/self/status");
  for (std::string line; std::getline(in, line);)
    if (line.rfind(field, 0) == 0) return std::stod(line.substr(field.size())) / 1024.0;
  return 0;
}
double rssMb() { return statusMb("VmRSS:"); }
double anonRssMb() { return statusMb("RssAnon:"); }

double fileMb(const std::string& db) {
  double bytes = 0;
  for (const char* suffix : {"", "-wal"})
    if (std::filesystem::exists(db + suffix)) bytes += double(std::filesystem::file_size(db + suffix));
  return bytes / (1 << 20);
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0 : v[v.size() / 2];
}

void reportRayCastRatio() {
  const auto& frames = benchFrames();
  auto map = SemanticMap::open(scratch("ratio"), mapOptions(frames[0].pose.enu_origin.value()));
  const auto run = map->beginRun("ratio", "noisy");
  IntegrateOptions io;
  io.ray_cast_free_space = true;
  octomap::OcTree tree(0.1);
  std::vector<double> ours, stock;
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    map->integrate(run, frames[i].scan, frames[i].pose, io);
    const auto t1 = std::chrono::steady_clock::now();
    const Eigen::Vector3d o = frames[i].pose.T_world_lidar.translation();
    tree.insertPointCloud(worldCloud(frames[i]), octomap::point3d(float(o.x()), float(o.y()), float(o.z())), 60.0);
    const auto t2 = std::chrono::steady_clock::now();
    ours.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
    stock.push_back(std::chrono::duration<double, std::milli>(t2 - t1).count());
  }
  std::cout << "\n[ray-cast] " << frames.size() << " frames of " << frames[0].scan.size()
            << " points: semmap integrate (ray cast, incl. SQLite commit) median " << median(ours)
            << " ms, octomap::OcTree::insertPointCloud (incl. point conversion) median " << median(stock)
            << " ms, ratio " << median(ours) / median(stock) << "\n";
}

struct Latency {
  double median_ms = 0, p99_ms = 0, max_ms = 0;
};

/// Random nearest-pavement queries along the drive: at least `n`, and until `more()` is false.
Latency nearestLatency(const SemanticMap& map, int n, std::uint32_t seed, const std::function<bool()>& more = {},
                       double min_patch_m2 = 0.0) {
  const ClassId pavement = *map.classes().find("pavement");
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> along(0.0, 1000.0), across(-3.5, 3.5);
  std::vector<double> ms;
  for (int q = 0; q < n || (more && more()); ++q) {
    NearestQuery nq;
    nq.at_enu = Eigen::Vector3d(along(rng), across(rng), 0.5);
    nq.cls = pavement;
    nq.min_patch_m2 = min_patch_m2;
    const auto a = std::chrono::steady_clock::now();
    const auto hits = map.nearest(nq);
    ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - a).count());
    benchmark::DoNotOptimize(hits);
  }
  std::sort(ms.begin(), ms.end());
  return {ms[ms.size() / 2], ms[ms.size() * 99 / 100], ms.back()};
}

void reportOneKilometre() {
  const test::StreetParams p = kittiSize(1000);
  test::StreetScene scene(p);
  const std::string db = scratch("km");
  malloc_trim(0);
  const double rss0 = rssMb(), anon0 = anonRssMb(), heap0 = heapInUseMb();
  auto map = SemanticMap::open(db, mapOptions(p.origin));
  const auto run = map->beginRun("1km", "noisy");
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<double> integrate_ms;
  for (std::size_t i = 0; i < scene.frames(); ++i) {
    const auto f = scene.frame(i);
    const auto a = std::chrono::steady_clock::now();
    map->integrate(run, f.scan, f.pose);
    integrate_ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - a).count());
  }
  map->flush();
  const double build_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const MapInfo info = map->info();
  malloc_trim(0);
  const double rss1 = rssMb(), anon1 = anonRssMb(), heap1 = heapInUseMb();
  std::cout << "[1 km] " << scene.frames() << " frames at 0.1 m built in " << build_s << " s (integrate median "
            << median(integrate_ms) << " ms/frame, incl. scene-size commits): " << info.voxels << " labelled voxels, "
            << info.tiles << " tiles\n[1 km] memory: map estimate " << double(info.loaded_bytes) / (1 << 20)
            << " MB (query snapshots " << double(info.loaded_bytes - info.writer_bytes) / (1 << 20)
            << " MB + writer trees " << double(info.writer_bytes) / (1 << 20) << " MB), heap in use +"
            << heap1 - heap0 << " MB, process RSS +" << rss1 - rss0 << " MB (anonymous +" << anon1 - anon0
            << " MB), file (db + wal) " << fileMb(db) << " MB\n";
  const Latency idle = nearestLatency(*map, 2000, 7);
  std::cout << "[1 km] nearest pavement, 2000 random queries on the drive: median " << idle.median_ms << " ms, p99 "
            << idle.p99_ms << " ms, max " << idle.max_ms << " ms\n";
  constexpr double kPlannerPatchM2 = 1.0;  // what docs/map.md recommends planners ask for
  const Latency patch = nearestLatency(*map, 2000, 7, {}, kPlannerPatchM2);
  std::cout << "[1 km] the same queries with a minimum patch of " << kPlannerPatchM2 << " m²: median "
            << patch.median_ms << " ms, p99 " << patch.p99_ms << " ms, max " << patch.max_ms << " ms (median ratio "
            << patch.median_ms / idle.median_ms << ")\n";
  // The same queries while a second run of the drive is fused on another thread.
  std::atomic<bool> stop{false};
  std::atomic<int> fused{0};
  std::thread writer([&] {
    const auto run2 = map->beginRun("1km-again", "noisy");
    for (std::size_t i = 0; i < scene.frames() && !stop; ++i) {
      const auto f = scene.frame(i);
      map->integrate(run2, f.scan, f.pose);
      ++fused;
    }
    stop = true;
  });
  const Latency busy = nearestLatency(*map, 2000, 8, [&] { return fused < 100 && !stop; });
  stop = true;
  writer.join();
  std::cout << "[1 km] nearest pavement while fusing (" << fused << " frames fused meanwhile): median " << busy.median_ms
            << " ms, p99 " << busy.p99_ms << " ms, max " << busy.max_ms << " ms\n";
}

struct FusionRow {
  test::IouReport single, fused;
};

FusionRow fuseAndScore(const std::vector<test::SyntheticFrame>& frames, const GeoPoint& origin, FusionRule rule,
                       double resolution_m, const std::string& tag) {
  MapOptions o = mapOptions(origin);
  o.resolution_m = resolution_m;
  o.fusion.rule = rule;
  auto map = SemanticMap::open(scratch(tag + toString(rule)), o);
  const auto run = map->beginRun(tag, "noisy");
  for (const auto& f : frames) map->integrate(run, f.scan, f.pose);
  std::vector<ClassId> truth, single, fused;
  for (const auto& f : frames)
    for (std::size_t k = 0; k < f.scan.size(); ++k) {
      const Eigen::Vector3d w =
          f.pose.T_world_lidar * f.scan.points_lidar.row(Eigen::Index(k)).head<3>().transpose().cast<double>();
      truth.push_back(f.truth[k]);
      single.push_back(f.scan.class_id[k]);
      const auto hit = map->voxelAt(w);
      fused.push_back(hit ? hit->cls : kIgnored);  // an inner-node answer counts as wrong
    }
  const std::size_t k = map->classes().numLeaves();
  return {test::computeIou(truth, single, k), test::computeIou(truth, fused, k)};
}

void printFusion(const std::string& title, const std::vector<test::SyntheticFrame>& frames, const GeoPoint& origin,
                 double resolution_m) {
  const ClassSet& cs = ClassSet::defaultSet();
  std::cout << "\n[fusion] " << title << " (" << frames.size() << " frames, " << resolution_m << " m voxels)\n";
  bool header = false;
  for (FusionRule rule : {FusionRule::kLogPosteriorSum, FusionRule::kPosteriorMean, FusionRule::kArgmaxVote}) {
    const FusionRow r = fuseAndScore(frames, origin, rule, resolution_m, title.substr(0, 4));
    if (!header) {
      std::cout << "[fusion]   single-frame                 mIoU " << r.single.mean << " |";
      for (std::size_t c = 0; c < r.single.iou.size(); ++c)
        if (!std::isnan(r.single.iou[c])) std::cout << " " << cs.info(ClassId(std::uint8_t(c))).name << " " << r.single.iou[c];
      std::cout << "\n";
      header = true;
    }
    std::cout << "[fusion]   fused " << toString(rule) << std::string(23 - std::string(toString(rule)).size(), ' ')
              << "mIoU " << r.fused.mean << " |";
    for (std::size_t c = 0; c < r.fused.iou.size(); ++c)
      if (!std::isnan(r.single.iou[c])) std::cout << " " << cs.info(ClassId(std::uint8_t(c))).name << " " << r.fused.iou[c];
    std::cout << "\n";
  }
}

void reportFusion() {
  for (std::uint64_t seed : {1ull, 2ull}) {
    test::StreetParams p = kittiSize(40);
    p.seed = seed;
    test::StreetScene scene(p);
    std::vector<test::SyntheticFrame> frames;
    for (std::size_t i = 0; i < scene.frames(); ++i) frames.push_back(scene.frame(i));
    printFusion("synthetic street seed " + std::to_string(seed) + ", 30% patch errors", frames, p.origin, 0.1);
  }
  const std::filesystem::path kitti = std::filesystem::path(SEMMAP_SOURCE_DIR) / "../shared/data/semantic-kitti/sequences/00";
  if (!std::filesystem::exists(kitti)) {
    std::cout << "[fusion] SemanticKITTI not found at " << kitti << ": skipped\n";
    return;
  }
  try {
    const auto source = openSource(kitti.string());
    std::vector<test::SyntheticFrame> frames;
    for (std::size_t i = 0; i < source->size(); ++i) {
      Frame f = source->frame(i);
      if (f.point_labels.empty() || !f.pose) continue;  // frames 3-5 carry no labels
      test::SyntheticFrame s;
      s.pose = *f.pose;
      s.scan = test::noisyScan(f.points_lidar, f.point_labels, f.pose->T_world_lidar, i, 5, 0.3, ClassSet::defaultSet(), &s.truth);
      s.scan.stamp_ns = f.stamp_ns + 1;
      frames.push_back(std::move(s));
    }
    const GeoPoint origin = source->info().geo_origin.value_or(GeoPoint{48.98254, 8.39036, 116.38});
    printFusion("SemanticKITTI seq 00 (real scans and poses, simulated 30% patch label errors)", frames, origin, 0.1);
  } catch (const Error& e) {
    std::cout << "[fusion] SemanticKITTI: " << e.what() << "\n";
  }
}

}  // namespace
}  // namespace semmap

int main(int argc, char** argv) {
  // --no_reports: only the Google Benchmark table (the report sections take minutes).
  bool reports = true;
  int kept = 1;
  for (int i = 1; i < argc; ++i) {
    if (std::string(argv[i]) == "--no_reports") {
      reports = false;
    } else {
      argv[kept++] = argv[i];
    }
  }
  argc = kept;
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  if (!reports) return 0;
  semmap::reportOneKilometre();
  semmap::reportRayCastRatio();
  semmap::reportFusion();
  return 0;
}

#include "mapstore/semantic_map.hpp"

#include <sched.h>
#include <sys/mount.h>
#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <atomic>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <limits>
#include <random>
#include <thread>

#include "mapstore/sqlite.hpp"
#include "mapstore/store.hpp"
#include "pipeline/error.hpp"
#include "tests/common/test_data.hpp"
#include "tests/mapstore/street_scene.hpp"

namespace semmap {
namespace {

MapOptions optionsAt(const GeoPoint& origin, double resolution_m = 0.2) {
  MapOptions o;
  o.origin = origin;
  o.resolution_m = resolution_m;
  o.tile_size_m = 16.0;  // small tiles so that a short street spans several
  return o;
}

/// Every voxel in `box` (of class `cls` when given), up to `limit`.
BoxQuery boxQuery(const Eigen::AlignedBox3d& box, std::optional<ClassId> cls = std::nullopt, std::size_t limit = 1000000) {
  BoxQuery q;
  q.box_enu = box;
  q.cls = cls;
  q.limit = limit;
  return q;
}

std::string freshPath(const std::string& tag) { return test::tempDir("mapstore-" + tag) + "/map.db"; }

test::StreetParams shortStreet(double length_m = 16.0) {
  test::StreetParams p;
  p.length_m = length_m;
  p.step_m = 2.0;
  p.azimuth_step_deg = 1.0;
  p.beams = 24;
  return p;
}

void ingest(SemanticMap& map, std::int64_t run, const test::StreetScene& scene, std::size_t first = 0,
            std::size_t last = SIZE_MAX, const IntegrateOptions& io = {}) {
  for (std::size_t i = first; i < std::min(last, scene.frames()); ++i) {
    const auto f = scene.frame(i);
    ASSERT_TRUE(map.integrate(run, f.scan, f.pose, io));
  }
}

/// Labels read back from the map at each point of each frame (kIgnored where the map has none).
void readBack(const SemanticMap& map, const test::StreetScene& scene, std::vector<ClassId>* truth,
              std::vector<ClassId>* single, std::vector<ClassId>* fused) {
  for (std::size_t i = 0; i < scene.frames(); ++i) {
    const auto f = scene.frame(i);
    for (std::size_t k = 0; k < f.scan.size(); ++k) {
      const Eigen::Vector3d w = f.pose.T_world_lidar * f.scan.points_lidar.row(static_cast<Eigen::Index>(k)).head<3>().transpose().cast<double>();
      truth->push_back(f.truth[k]);
      single->push_back(f.scan.class_id[k]);
      const auto hit = map.voxelAt(w);
      fused->push_back(hit ? hit->cls : kIgnored);
    }
  }
}

TEST(SemanticMap, CreatesAndReportsInfo) {
  test::StreetScene scene(shortStreet());
  const auto path = freshPath("info");
  auto map = SemanticMap::open(path, optionsAt(scene.params().origin));
  const auto run = map->beginRun("street", "truth");
  ingest(*map, run, scene);
  const MapInfo info = map->info();
  EXPECT_EQ(info.frames, static_cast<std::int64_t>(scene.frames()));
  EXPECT_GT(info.voxels, 1000);
  EXPECT_GT(info.tiles, 2);
  ASSERT_EQ(info.runs.size(), 1u);
  EXPECT_EQ(info.runs[0].source, "street");
  EXPECT_EQ(info.runs[0].frames, info.frames);
  EXPECT_EQ(info.schema_version, MapStore::kSchemaVersion);
  EXPECT_FALSE(info.bounds_enu.isEmpty());
  EXPECT_EQ(map->integrityCheck(), "ok");
}

TEST(SemanticMap, ResumeSkipsStoredFramesAndReusesTheRun) {
  test::StreetScene scene(shortStreet(6));
  const auto path = freshPath("resume");
  {
    auto map = SemanticMap::open(path, optionsAt(scene.params().origin));
    const auto run = map->beginRun("street", "m1");
    ingest(*map, run, scene, 0, 2);
  }
  auto map = SemanticMap::open(path, MapOptions{});  // reopening needs no origin
  const auto run = map->beginRun("street", "m1");
  EXPECT_EQ(map->info().runs.size(), 1u);
  const auto f0 = scene.frame(0);
  EXPECT_TRUE(map->hasFrame(run, f0.scan.stamp_ns));
  EXPECT_FALSE(map->integrate(run, f0.scan, f0.pose));
  const auto f3 = scene.frame(3);
  EXPECT_FALSE(map->hasFrame(run, f3.scan.stamp_ns));
  EXPECT_TRUE(map->integrate(run, f3.scan, f3.pose));
  EXPECT_EQ(map->info().frames, 3);
  EXPECT_NE(map->beginRun("street", "m2"), run);
}

TEST(SemanticMap, RoundTripThroughTheFileKeepsEveryVoxel) {
  test::StreetScene scene(shortStreet());
  const auto path = freshPath("roundtrip");
  std::vector<VoxelHit> before;
  MapInfo info_before;
  const Eigen::AlignedBox3d all(Eigen::Vector3d(-100, -100, -10), Eigen::Vector3d(100, 100, 20));
  {
    auto map = SemanticMap::open(path, optionsAt(scene.params().origin));
    ingest(*map, map->beginRun("street", "truth"), scene);
    before = map->box(boxQuery(all, std::nullopt, 1000000));
    info_before = map->info();
  }
  auto map = SemanticMap::open(path, MapOptions{});
  const auto after = map->box(boxQuery(all, std::nullopt, 1000000));
  ASSERT_EQ(after.size(), before.size());
  for (std::size_t i = 0; i < after.size(); i += 97) {
    EXPECT_EQ(after[i].enu, before[i].enu);
    EXPECT_EQ(after[i].cls, before[i].cls);
    EXPECT_EQ(after[i].observations, before[i].observations);
    EXPECT_FLOAT_EQ(after[i].confidence, before[i].confidence);
  }
  EXPECT_EQ(map->info().voxels, info_before.voxels);
  EXPECT_EQ(map->info().class_voxel_counts, info_before.class_voxel_counts);
}

// MapOptions::sqlite_mmap_bytes changes how the writer reads the file, never what is stored.
TEST(SemanticMap, MemoryMappedWriterStoresTheSameMap) {
  test::StreetScene scene(shortStreet());
  const Eigen::AlignedBox3d all(Eigen::Vector3d(-100, -100, -10), Eigen::Vector3d(100, 100, 20));
  std::vector<std::vector<VoxelHit>> maps;
  for (const std::size_t mmap_bytes : {std::size_t{0}, std::size_t{64} << 20}) {
    const auto path = freshPath("mmap" + std::to_string(mmap_bytes));
    MapOptions o = optionsAt(scene.params().origin);
    o.sqlite_mmap_bytes = mmap_bytes;
    {
      auto map = SemanticMap::open(path, o);
      ingest(*map, map->beginRun("street", "truth"), scene);
    }
    maps.push_back(SemanticMap::open(path, o)->box(boxQuery(all)));  // reopened: what the file holds
  }
  ASSERT_FALSE(maps[0].empty());
  ASSERT_EQ(maps[0].size(), maps[1].size());
  for (std::size_t i = 0; i < maps[0].size(); ++i) {
    EXPECT_EQ(maps[0][i].enu, maps[1][i].enu);
    EXPECT_EQ(maps[0][i].cls, maps[1][i].cls);
    EXPECT_EQ(maps[0][i].observations, maps[1][i].observations);
    EXPECT_EQ(maps[0][i].confidence, maps[1][i].confidence);
  }
}

TEST(SemanticMap, NearestFindsTheClassAndReportsBothFrames) {
  test::StreetParams p = shortStreet();
  p.patch_error_rate = 0.0;
  test::StreetScene scene(p);
  auto map = SemanticMap::open(freshPath("nearest"), optionsAt(scene.params().origin));
  ingest(*map, map->beginRun("street", "truth"), scene);
  const ClassSet& cs = map->classes();
  NearestQuery q;
  q.at_enu = Eigen::Vector3d(8.0, 0.0, 0.5);  // on the road
  q.cls = *cs.find("pavement");
  q.k = 5;
  const auto hits = map->nearest(q);
  ASSERT_EQ(hits.size(), 5u);
  for (std::size_t i = 0; i < hits.size(); ++i) {
    EXPECT_EQ(hits[i].cls, q.cls);
    EXPECT_GE(std::abs(hits[i].enu.y()), 3.9);  // pavements start at |y| = 4
    EXPECT_NEAR(hits[i].distance_m, (hits[i].enu - q.at_enu).norm(), 1e-9);
    if (i) {
      EXPECT_GE(hits[i].distance_m, hits[i - 1].distance_m);
    }
    EXPECT_GT(hits[i].confidence, 0.0f);
    EXPECT_GE(hits[i].observations, 1u);
    EXPECT_NEAR((map->toEnu(hits[i].wgs84) - hits[i].enu).norm(), 0.0, 1e-6);
  }
  EXPECT_LT(hits[0].distance_m, 4.2);
  // Inner node: any wall leaf; the nearest wall is the brick wall at y = 7.5 or concrete at −7.5.
  q.cls = *cs.find("wall");
  q.k = 1;
  const auto walls = map->nearest(q);
  ASSERT_EQ(walls.size(), 1u);
  EXPECT_TRUE(cs.covers(q.cls, walls[0].cls));
  // Beyond max distance nothing is found; bad k is an Error.
  q.max_distance_m = 1.0;
  EXPECT_TRUE(map->nearest(q).empty());
  q.k = 0;
  EXPECT_THROW(map->nearest(q), Error);
  q.k = 1;
  q.cls = ClassId(200);
  EXPECT_THROW(map->nearest(q), Error);
}

TEST(SemanticMap, NearestMatchesBruteForceEverywhere) {
  test::StreetScene scene(shortStreet(40));
  auto map = SemanticMap::open(freshPath("nearest-brute"), optionsAt(scene.params().origin, 0.1));
  ingest(*map, map->beginRun("street", "noisy"), scene);
  const ClassSet& cs = map->classes();
  const Eigen::AlignedBox3d all(Eigen::Vector3d(-200, -200, -20), Eigen::Vector3d(200, 200, 40));
  std::vector<std::vector<Eigen::Vector3d>> of_leaf(cs.numLeaves());  // voxels by arg-max leaf
  std::size_t total = 0;
  for (std::size_t c = 0; c < cs.numLeaves(); ++c) {
    for (const auto& v : map->box(boxQuery(all, ClassId(static_cast<std::uint8_t>(c)), 1000000)))
      of_leaf[c].push_back(v.enu);
    total += of_leaf[c].size();
  }
  ASSERT_GT(total, 5000u);
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> x(-20, 60), y(-15, 15), z(-2, 6);
  for (int trial = 0; trial < 80; ++trial) {
    NearestQuery q;
    const std::size_t leaf = static_cast<std::size_t>(trial) % cs.numLeaves();
    q.at_enu = Eigen::Vector3d(x(rng), y(rng), z(rng));
    q.cls = ClassId(static_cast<std::uint8_t>(leaf));
    q.k = 1 + trial % 4;
    q.max_distance_m = trial % 3 == 0 ? 5.0 : 60.0;
    std::vector<double> expected;
    for (const auto& c : of_leaf[leaf])
      if ((c - q.at_enu).norm() <= q.max_distance_m) expected.push_back((c - q.at_enu).norm());
    std::sort(expected.begin(), expected.end());
    if (expected.size() > std::size_t(q.k)) expected.resize(std::size_t(q.k));
    const auto hits = map->nearest(q);
    ASSERT_EQ(hits.size(), expected.size()) << "trial " << trial;
    for (std::size_t i = 0; i < hits.size(); ++i) EXPECT_NEAR(hits[i].distance_m, expected[i], 1e-9) << "trial " << trial;
  }
}

TEST(SemanticMap, NearestHonoursMinConfidence) {
  test::StreetParams p = shortStreet();
  p.patch_error_rate = 0.0;
  test::StreetScene scene(p);
  auto map = SemanticMap::open(freshPath("minconf"), optionsAt(p.origin));
  ingest(*map, map->beginRun("street", "noisy"), scene);
  NearestQuery q;
  q.at_enu = Eigen::Vector3d(8.0, 0.0, 0.5);
  q.cls = *map->classes().find("tarmac");
  q.k = 50;
  q.min_confidence = 0.9;
  for (const auto& h : map->nearest(q)) EXPECT_GE(h.confidence, 0.9f);
}

/// A scan of class `cls` points on an n × n grid with `spacing_m`, from `corner` (z fixed).
void addPatch(LabelledScan& s, ClassId cls, const Eigen::Vector3f& corner, int n, float spacing_m) {
  const std::size_t num_classes = ClassSet::defaultSet().numLeaves();
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      const Eigen::Index row = s.points_lidar.rows();
      s.points_lidar.conservativeResize(row + 1, 4);
      s.points_lidar.row(row) << corner.x() + spacing_m * i, corner.y() + spacing_m * j, corner.z(), 1.0f;
      Eigen::MatrixXf p = s.posterior;
      s.posterior.resize(row + 1, static_cast<Eigen::Index>(num_classes));
      if (row > 0) s.posterior.topRows(row) = p;
      s.posterior.row(row).setConstant(0.1f / static_cast<float>(num_classes - 1));
      s.posterior(row, cls.value) = 0.9f;
      s.class_id.push_back(cls);
    }
}

TEST(SemanticMap, NearestWithAMinimumPatchSkipsStrayVoxels) {
  auto map = SemanticMap::open(freshPath("patch"), optionsAt(GeoPoint{51.75, -1.25, 100.0}, 0.1));
  const ClassId pavement = *map->classes().find("pavement"), tarmac = *map->classes().find("tarmac");
  LabelledScan scan;
  scan.points_lidar.resize(0, 4);
  addPatch(scan, pavement, {1.02f, 0.02f, 0.02f}, 1, 0.1f);    // a stray voxel, 1 m away
  addPatch(scan, pavement, {3.02f, 0.02f, 0.02f}, 4, 0.1f);    // 16 voxels = 0.16 m², 3 m away
  addPatch(scan, tarmac, {1.52f, -3.0f, 0.02f}, 20, 0.1f);     // a large patch of another class
  addPatch(scan, pavement, {6.02f, -0.98f, 0.02f}, 20, 0.1f);  // 400 voxels = 4 m², 6 m away
  Pose pose;
  ASSERT_TRUE(map->integrate(map->beginRun("patches", "test"), scan, pose));

  NearestQuery q;
  q.cls = pavement;
  q.at_enu = Eigen::Vector3d(0, 0, 0);
  ASSERT_EQ(map->nearest(q).size(), 1u);
  EXPECT_NEAR(map->nearest(q)[0].enu.x(), 1.05, 1e-6);  // any voxel: the stray one
  q.min_patch_m2 = 0.1;
  EXPECT_NEAR(map->nearest(q).at(0).enu.x(), 3.05, 1e-6);
  q.min_patch_m2 = 1.0;
  EXPECT_NEAR(map->nearest(q).at(0).enu.x(), 6.05, 1e-6);
  q.k = 3;  // the k nearest voxels of large patches, nearest first
  const auto three = map->nearest(q);
  ASSERT_EQ(three.size(), 3u);
  for (const auto& h : three) EXPECT_GT(h.enu.x(), 6.0);
  EXPECT_LE(three[0].distance_m, three[2].distance_m);
  q.min_patch_m2 = 5.0;  // larger than every patch
  EXPECT_TRUE(map->nearest(q).empty());
  q.min_patch_m2 = -1.0;
  EXPECT_THROW(map->nearest(q), Error);
  q.min_patch_m2 = kMaxMinPatchM2 + 1.0;  // bounds the search's work
  EXPECT_THROW(map->nearest(q), Error);
  q.min_patch_m2 = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(map->nearest(q), Error);
}

TEST(SemanticMap, BoxQueryPagesDeterministically) {
  test::StreetScene scene(shortStreet());
  auto map = SemanticMap::open(freshPath("box"), optionsAt(scene.params().origin));
  ingest(*map, map->beginRun("street", "truth"), scene);
  BoxQuery q;
  q.box_enu = Eigen::AlignedBox3d(Eigen::Vector3d(0, -10, -1), Eigen::Vector3d(10, 10, 10));
  q.cls = *map->classes().find("vehicle");
  const auto all = map->box(q);
  ASSERT_GT(all.size(), 20u);
  for (const auto& h : all) {
    EXPECT_EQ(h.cls, *q.cls);
    EXPECT_TRUE(q.box_enu.contains(h.enu));
  }
  q.limit = 7;
  q.offset = 5;
  const auto page = map->box(q);
  ASSERT_EQ(page.size(), 7u);
  for (std::size_t i = 0; i < page.size(); ++i) EXPECT_EQ(page[i].enu, all[i + 5].enu);
  q.box_enu = Eigen::AlignedBox3d();
  EXPECT_THROW(map->box(q), Error);
}

TEST(SemanticMap, RadiusQueryReturnsExactlyTheVoxelsInTheSphere) {
  test::StreetScene scene(shortStreet());
  auto map = SemanticMap::open(freshPath("radius"), optionsAt(scene.params().origin));
  ingest(*map, map->beginRun("street", "truth"), scene);
  const Eigen::Vector3d centre(6, 3, 1);
  const double r = 4.0;
  const BoxQuery everything = boxQuery(Eigen::AlignedBox3d(Eigen::Vector3d(-100, -100, -10), Eigen::Vector3d(100, 100, 20)));
  std::size_t inside = 0;
  for (const auto& h : map->box(everything)) inside += (h.enu - centre).norm() <= r ? 1 : 0;
  ASSERT_GT(inside, 50u);
  BoxQuery q;
  q.centre_enu = centre;
  q.radius_m = r;
  q.limit = 1000000;
  const auto hits = map->box(q);
  EXPECT_EQ(hits.size(), inside);
  for (const auto& h : hits) EXPECT_NEAR(h.distance_m, (h.enu - centre).norm(), 1e-9);
  q.cls = *map->classes().find("pavement");
  const auto pavement = map->box(q);
  EXPECT_GT(pavement.size(), 0u);
  EXPECT_LT(pavement.size(), hits.size());
  for (const auto& h : pavement) EXPECT_TRUE(map->classes().covers(h.cls, *q.cls)) << map->classes().info(h.cls).name;
  q.radius_m = -1.0;
  EXPECT_THROW(map->box(q), Error);
  q.radius_m = 1.0;
  q.centre_enu.x() = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(map->box(q), Error);
}

TEST(SemanticMap, DescribesAPlaceInThePapersStyle) {
  test::StreetParams p = shortStreet();
  p.patch_error_rate = 0.0;
  test::StreetScene scene(p);
  auto map = SemanticMap::open(freshPath("describe"), optionsAt(p.origin));
  ingest(*map, map->beginRun("street", "truth"), scene);
  // Next to the brick wall on the pavement: pavement and brick wall dominate.
  const auto d = map->describe(Eigen::Vector3d(8, 6.5, 0.5), 2.5);
  EXPECT_GT(d.voxels, 50);
  ASSERT_GE(d.fractions.size(), 2u);
  double total = 0;
  for (const auto& [c, f] : d.fractions) total += f;
  EXPECT_NEAR(total, 1.0, 1e-9);
  EXPECT_NE(d.text.find("Pavement"), std::string::npos) << d.text;
  EXPECT_NE(d.text.find("Brick wall"), std::string::npos) << d.text;
  EXPECT_NE(d.text.find(" and "), std::string::npos);
  EXPECT_TRUE(map->describe(Eigen::Vector3d(500, 500, 0), 2).text.empty());
  EXPECT_THROW(map->describe(Eigen::Vector3d(0, 0, 0), -1), Error);
}

TEST(SemanticMap, CostmapPricesClassesAndMarksUnknown) {
  test::StreetParams p = shortStreet();
  p.patch_error_rate = 0.0;
  test::StreetScene scene(p);
  auto map = SemanticMap::open(freshPath("costmap"), optionsAt(p.origin));
  ingest(*map, map->beginRun("street", "truth"), scene);
  const ClassSet& cs = map->classes();
  CostmapRequest req;
  req.box_enu = Eigen::AlignedBox2d(Eigen::Vector2d(2, -12), Eigen::Vector2d(14, 12));
  req.resolution_m = 0.5;
  req.class_costs = {{*cs.find("tarmac"), 0}, {*cs.find("pavement"), 50}, {*cs.find("wall"), 254}};
  req.z_range_m = std::make_pair(-0.5, 0.3);
  const Costmap cm = map->costmap(req);
  ASSERT_EQ(cm.width, 24);
  ASSERT_EQ(cm.height, 48);
  auto at = [&](double x, double y) {
    const int i = int((x - cm.origin_enu.x()) / cm.resolution_m), j = int((y - cm.origin_enu.y()) / cm.resolution_m);
    return cm.cells[std::size_t(j) * std::size_t(cm.width) + std::size_t(i)];
  };
  EXPECT_EQ(at(8.2, -1.2), 0);    // road
  EXPECT_EQ(at(8.2, -5.2), 50);   // pavement
  EXPECT_EQ(at(8.2, 11.0), 255);  // behind the wall: never seen
  req.z_range_m.reset();
  EXPECT_EQ(map->costmap(req).cells[std::size_t(((7.7 + 12) / 0.5)) * 24 + std::size_t((8.2 - 2) / 0.5)], 254);  // wall
}

TEST(SemanticMap, FusionBeatsSingleFrameLabels) {
  // The fused map, read back at every point of every frame, must beat the single-frame labels
  // by a clear margin with every rule, most with the default; the report covers all three.
  test::StreetParams p = shortStreet(24);
  p.step_m = 1.0;
  test::StreetScene scene(p);
  const std::size_t k = ClassSet::defaultSet().numLeaves();
  double default_mean = 0, single_mean = 0, best_mean = 0;
  for (FusionRule rule : {FusionRule::kLogPosteriorSum, FusionRule::kPosteriorMean, FusionRule::kArgmaxVote}) {
    MapOptions o = optionsAt(p.origin, 0.2);
    o.fusion.rule = rule;
    auto map = SemanticMap::open(freshPath(std::string("fusion-") + toString(rule)), o);
    ingest(*map, map->beginRun("street", "noisy"), scene);
    std::vector<ClassId> truth, single, fused;
    readBack(*map, scene, &truth, &single, &fused);
    const auto s = test::computeIou(truth, single, k), f = test::computeIou(truth, fused, k);
    std::cout << "[fusion] " << toString(rule) << ": single-frame mIoU " << s.mean << ", fused mIoU " << f.mean << "\n";
    for (std::size_t c = 0; c < k; ++c)
      if (!std::isnan(s.iou[c]))
        std::cout << "[fusion]   " << ClassSet::defaultSet().info(ClassId(std::uint8_t(c))).name << ": " << s.iou[c]
                  << " -> " << f.iou[c] << "\n";
    EXPECT_GT(f.mean, s.mean + 0.15) << toString(rule);
    if (rule == FusionParams{}.rule) {
      default_mean = f.mean;
      single_mean = s.mean;
    }
    best_mean = std::max(best_mean, f.mean);
  }
  EXPECT_GT(default_mean, single_mean + 0.25);
  EXPECT_GE(default_mean, best_mean - 0.01) << "the default rule should be the best measured one";
}

TEST(SemanticMap, RemoveRunRebuildsFromTheOtherRuns) {
  test::StreetScene scene(shortStreet(12));
  test::StreetParams other_p = shortStreet(12);
  other_p.seed = 7;
  test::StreetScene other(other_p);
  const Eigen::AlignedBox3d all(Eigen::Vector3d(-100, -100, -10), Eigen::Vector3d(100, 100, 20));
  // Reference: a map of run B alone.
  auto ref = SemanticMap::open(freshPath("remove-ref"), optionsAt(scene.params().origin));
  ingest(*ref, ref->beginRun("B", "noisy"), other);
  const auto expected = ref->box(boxQuery(all, std::nullopt, 1000000));

  const auto path = freshPath("remove");
  {
    auto map = SemanticMap::open(path, optionsAt(scene.params().origin));
    const auto a = map->beginRun("A", "noisy");
    ingest(*map, a, scene);
    ingest(*map, map->beginRun("B", "noisy"), other);
    map->removeRun(a);
    EXPECT_THROW(map->removeRun(a), Error);
    const auto got = map->box(boxQuery(all, std::nullopt, 1000000));
    ASSERT_EQ(got.size(), expected.size());
    for (std::size_t i = 0; i < got.size(); ++i) {
      ASSERT_EQ(got[i].enu, expected[i].enu);
      ASSERT_EQ(got[i].cls, expected[i].cls);
      ASSERT_EQ(got[i].observations, expected[i].observations);
    }
    EXPECT_EQ(map->info().runs.size(), 1u);
  }
  auto reopened = SemanticMap::open(path, MapOptions{});
  EXPECT_EQ(reopened->box(boxQuery(all, std::nullopt, 1000000)).size(), expected.size());
}

TEST(SemanticMap, TinyMemoryBudgetEvictsAndReloadsLazily) {
  test::StreetScene scene(shortStreet());
  const Eigen::AlignedBox3d all(Eigen::Vector3d(-100, -100, -10), Eigen::Vector3d(100, 100, 20));
  auto big = SemanticMap::open(freshPath("budget-big"), optionsAt(scene.params().origin));
  ingest(*big, big->beginRun("street", "noisy"), scene);
  MapOptions tiny = optionsAt(scene.params().origin);
  tiny.memory_budget_bytes = 1;  // at most one tile stays loaded
  tiny.flush_every_frames = 3;
  auto small = SemanticMap::open(freshPath("budget-tiny"), tiny);
  ingest(*small, small->beginRun("street", "noisy"), scene);
  const auto a = big->box(boxQuery(all, std::nullopt, 1000000));
  const auto b = small->box(boxQuery(all, std::nullopt, 1000000));
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    ASSERT_EQ(a[i].enu, b[i].enu);
    ASSERT_EQ(a[i].cls, b[i].cls);
    ASSERT_EQ(a[i].observations, b[i].observations);
  }
  EXPECT_EQ(big->info().class_voxel_counts, small->info().class_voxel_counts);
}

TEST(SemanticMap, ConcurrentReadersSeeOnlyCommittedFrames) {
  test::StreetScene scene(shortStreet(20));
  auto map = SemanticMap::open(freshPath("concurrent"), optionsAt(scene.params().origin));
  const auto run = map->beginRun("street", "noisy");
  std::atomic<bool> done{false};
  std::atomic<int> reads{0}, failures{0};
  auto reader = [&] {
    std::int64_t last_frames = 0;
    while (!done) {
      try {
        NearestQuery q;
        q.at_enu = Eigen::Vector3d(10, 0, 0.5);
        q.cls = ClassId(1);
        q.k = 3;
        map->nearest(q);
        map->describe(Eigen::Vector3d(5, 5, 0.5), 3.0);
        const auto info = map->info();
        if (info.frames < last_frames) ++failures;  // committed state never goes back
        last_frames = info.frames;
        ++reads;
      } catch (const std::exception&) {
        ++failures;
      }
    }
  };
  std::thread r1(reader), r2(reader);
  ingest(*map, run, scene);
  done = true;
  r1.join();
  r2.join();
  EXPECT_EQ(failures.load(), 0);
  EXPECT_GT(reads.load(), 0);
  EXPECT_EQ(map->info().frames, static_cast<std::int64_t>(scene.frames()));
}

/// A scan of two points, `separation_m` apart along x (in two tiles when it exceeds a tile).
LabelledScan twoPointScan(std::int64_t stamp, double separation_m, int cls, std::size_t num_classes) {
  LabelledScan s;
  s.stamp_ns = stamp;
  s.frame_id = std::to_string(stamp);
  s.points_lidar = PointMatrix::Zero(2, s.points_lidar.cols());
  s.points_lidar(0, 0) = 2.0f;
  s.points_lidar(1, 0) = static_cast<float>(2.0 + separation_m);
  s.source_index = {0, 1};
  s.class_id = {ClassId(static_cast<std::uint8_t>(cls)), ClassId(static_cast<std::uint8_t>(cls))};
  s.posterior = Eigen::MatrixXf::Zero(2, static_cast<Eigen::Index>(num_classes));
  s.posterior.col(cls).setOnes();
  s.segment_id = {-1, -1};
  return s;
}

TEST(SemanticMap, EveryQuerySeesAFrameInAllItsTilesOrInNone) {
  auto map = SemanticMap::open(freshPath("atomic"), optionsAt({51.0, -1.0, 0.0}));
  const auto run = map->beginRun("two", "truth");
  const Eigen::AlignedBox3d all(Eigen::Vector3d(-100, -100, -10), Eigen::Vector3d(100, 100, 20));
  std::atomic<bool> done{false};
  std::atomic<int> reads{0}, torn{0};
  auto reader = [&] {
    while (!done) {
      const auto hits = map->box(boxQuery(all, std::nullopt, 100));
      if (hits.size() == 2 && hits[0].observations != hits[1].observations) ++torn;
      if (hits.size() == 1) ++torn;
      ++reads;
    }
  };
  std::thread r1(reader), r2(reader);
  Pose pose;
  pose.source = "test";
  for (int i = 1; i <= 150; ++i)
    ASSERT_TRUE(map->integrate(run, twoPointScan(i, 40.0, 2, map->classes().numLeaves()), pose));
  done = true;
  r1.join();
  r2.join();
  EXPECT_EQ(torn.load(), 0);
  EXPECT_GT(reads.load(), 10);
  const auto hits = map->box(boxQuery(all, std::nullopt, 100));
  ASSERT_EQ(hits.size(), 2u);
  EXPECT_EQ(hits[0].observations, 150u);
}

TEST(SemanticMap, DamagedTileTreesAndOldSchemasRebuildFromTheFrames) {
  test::StreetScene scene(shortStreet());
  const std::string path = freshPath("rebuild");
  const Eigen::AlignedBox3d all(Eigen::Vector3d(-100, -100, -10), Eigen::Vector3d(100, 100, 20));
  std::vector<VoxelHit> before;
  {
    auto map = SemanticMap::open(path, optionsAt(scene.params().origin));
    ingest(*map, map->beginRun("street", "noisy"), scene);
    map->flush();
    before = map->box(boxQuery(all, std::nullopt, 1000000));
  }
  ASSERT_GT(before.size(), 100u);
  auto same = [&](const SemanticMap& m) {
    const auto after = m.box(boxQuery(all, std::nullopt, 1000000));
    ASSERT_EQ(after.size(), before.size());
    for (std::size_t i = 0; i < after.size(); ++i) {
      ASSERT_EQ(after[i].enu, before[i].enu);
      ASSERT_EQ(after[i].cls, before[i].cls);
      ASSERT_EQ(after[i].observations, before[i].observations);
    }
  };
  {
    // Flip bytes in the middle of every stored tree: the checksum catches it, frames rebuild it.
    sql::Database db(path, sql::Database::Mode::kReadWrite);
    db.exec("UPDATE tiles SET tree = substr(tree, 1, 40) || zeroblob(16) || substr(tree, 57) WHERE length(tree) > 80");
  }
  same(*SemanticMap::open(path, MapOptions{}));
  {
    // A schema-1 map (its trees were whole .ot streams): migrated, trees dropped and rebuilt.
    sql::Database db(path, sql::Database::Mode::kReadWrite);
    db.exec("UPDATE tiles SET tree = zeroblob(64); PRAGMA user_version=1");
  }
  auto migrated = SemanticMap::open(path, MapOptions{});
  EXPECT_EQ(migrated->info().schema_version, MapStore::kSchemaVersion);
  same(*migrated);
}

/// A map of a short street, flushed, whose every voxel `before` holds; and a reopen that
/// collects the map's repair warnings.
struct RepairCase {
  test::StreetScene scene{shortStreet()};
  std::string path;
  std::vector<VoxelHit> before;
  std::vector<std::string> warnings;
  const Eigen::AlignedBox3d all{Eigen::Vector3d(-100, -100, -10), Eigen::Vector3d(100, 100, 20)};

  explicit RepairCase(const std::string& tag) : path(freshPath(tag)) {
    auto map = SemanticMap::open(path, optionsAt(scene.params().origin));
    ingest(*map, map->beginRun("street", "noisy"), scene);
    map->flush();
    before = map->box(boxQuery(all, std::nullopt, 1000000));
  }
  void tamper(const std::string& sql) {
    sql::Database db(path, sql::Database::Mode::kReadWrite);
    db.exec(sql);
  }
  std::unique_ptr<SemanticMap> reopen() {
    MapOptions o;
    o.on_warning = [this](const std::string& w) { warnings.push_back(w); };
    return SemanticMap::open(path, o);
  }
};

TEST(SemanticMap, AMissingTileTreeIsRebuiltFromItsFramesAndSaidSo) {
  RepairCase c("null-tree");
  ASSERT_GT(c.before.size(), 100u);
  c.tamper("UPDATE tiles SET tree = NULL");
  auto map = c.reopen();
  EXPECT_EQ(map->box(boxQuery(c.all, std::nullopt, 1000000)).size(), c.before.size());
  std::size_t exported = 0;
  map->forEachVoxel({}, [&](const MapVoxel&) { ++exported; });
  EXPECT_EQ(exported, c.before.size());
  ASSERT_FALSE(c.warnings.empty());
  EXPECT_NE(c.warnings[0].find("tree missing"), std::string::npos) << c.warnings[0];
  EXPECT_FALSE(map->info().warnings.empty());
}

TEST(SemanticMap, ImpossibleTileBoundsAreNotTrustedAtOpen) {
  RepairCase c("bad-bounds");
  // Infinite and 1e308 bounds would make a warm-up or a query walk an unbounded area.
  c.tamper("UPDATE tiles SET min_x = 1e308 WHERE id = (SELECT min(id) FROM tiles);"
           "UPDATE tiles SET max_y = -9e999 WHERE id = (SELECT max(id) FROM tiles)");  // -inf
  auto map = c.reopen();
  ASSERT_GE(c.warnings.size(), 2u);
  EXPECT_NE(c.warnings[0].find("stored bounds lie outside the tile"), std::string::npos) << c.warnings[0];
  for (const auto& b : map->tileBounds()) {
    EXPECT_TRUE(b.min().allFinite() && b.max().allFinite());
    EXPECT_LE((b.max() - b.min()).head<2>().maxCoeff(), 16.0 + 1e-9);  // within one 16 m tile
  }
  EXPECT_EQ(map->box(boxQuery(c.all, std::nullopt, 1000000)).size(), c.before.size());
}

TEST(SemanticMap, ADamagedFrameRecordIsLeftOutNotFusedAsPhantomVoxels) {
  RepairCase c("bad-frame");
  // Two bytes flipped inside the voxel list of the last frame (after the 52-byte header), and
  // the trees reset so that every tile is built from its frame records.
  c.tamper("UPDATE frames SET voxels = substr(voxels, 1, 60) || x'ffff' || substr(voxels, 63) "
           "WHERE seq = (SELECT max(seq) FROM frames);"
           "UPDATE tiles SET tree = NULL, stats = NULL, applied_seq = 0");
  auto map = c.reopen();
  const auto after = map->box(boxQuery(c.all, std::nullopt, 1000000));
  EXPECT_LE(after.size(), c.before.size()) << "a damaged record added voxels";
  EXPECT_GT(after.size(), c.before.size() / 2);
  bool said = false;
  for (const auto& w : c.warnings) said = said || w.find("checksum mismatch") != std::string::npos;
  EXPECT_TRUE(said) << (c.warnings.empty() ? std::string("no warning") : c.warnings[0]);
}

TEST(SemanticMap, AMapOnReadOnlyStorageOpensForReadingAndRefusesWrites) {
  test::StreetScene scene(shortStreet(6));
  const std::string dir = test::tempDir("mapstore-ro-src"), mount_point = test::tempDir("mapstore-ro-mnt");
  std::size_t voxels = 0;
  {
    auto map = SemanticMap::open(dir + "/map.db", optionsAt(scene.params().origin));
    ingest(*map, map->beginRun("street", "noisy"), scene);
    map->flush();
    voxels = map->box(boxQuery(Eigen::AlignedBox3d(Eigen::Vector3d::Constant(-100), Eigen::Vector3d::Constant(100)))).size();
  }
  ASSERT_GT(voxels, 0u);
  // A child process sees the map's folder through a read-only bind mount of its own.
  const pid_t pid = fork();
  if (pid == 0) {
    if (::unshare(CLONE_NEWNS) != 0 || ::mount(nullptr, "/", nullptr, MS_REC | MS_PRIVATE, nullptr) != 0 ||
        ::mount(dir.c_str(), mount_point.c_str(), nullptr, MS_BIND, nullptr) != 0 ||
        ::mount(nullptr, mount_point.c_str(), nullptr, MS_REMOUNT | MS_BIND | MS_RDONLY, nullptr) != 0)
      _exit(77);  // no mount namespace here
    try {
      MapOptions o;
      o.create_if_missing = false;
      auto map = SemanticMap::open(mount_point + "/map.db", o);
      if (map->info().frames != static_cast<std::int64_t>(scene.frames())) _exit(2);
      const auto all = Eigen::AlignedBox3d(Eigen::Vector3d::Constant(-100), Eigen::Vector3d::Constant(100));
      if (map->box(boxQuery(all)).size() != voxels) _exit(3);
      try {
        map->beginRun("street", "other");
        _exit(4);
      } catch (const Error& e) {
        if (e.kind() != ErrorKind::kUnsupported || std::string(e.what()).find("read-only storage") == std::string::npos)
          _exit(5);
      }
    } catch (const std::exception& e) {
      std::fprintf(stderr, "read-only open failed: %s\n", e.what());
      _exit(6);
    }
    _exit(0);
  }
  int status = 0;
  ASSERT_EQ(waitpid(pid, &status, 0), pid);
  ASSERT_TRUE(WIFEXITED(status));
  if (WEXITSTATUS(status) == 77) GTEST_SKIP() << "cannot make a read-only bind mount here";
  EXPECT_EQ(WEXITSTATUS(status), 0) << "step " << WEXITSTATUS(status) << " failed (2 frames, 3 voxels, 4-5 write refusal, 6 open)";
  EXPECT_FALSE(std::filesystem::exists(mount_point + "/map.db-shm"));
}

TEST(SemanticMap, APoseBeyondTheMapsLatticeIsRefused) {
  test::StreetScene scene(shortStreet(4));
  auto map = SemanticMap::open(freshPath("far-pose"), optionsAt(scene.params().origin, 0.1));
  const auto run = map->beginRun("street", "noisy");
  auto f = scene.frame(0);
  f.pose.T_world_lidar.translation() += Eigen::Vector3d(2.0e6, 0, 0);  // 2,000 km east
  try {
    map->integrate(run, f.scan, f.pose);
    FAIL() << "a frame 2,000 km out was accepted";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kInvalidArgument);
    EXPECT_NE(std::string(e.what()).find("2000 km from the map's origin"), std::string::npos) << e.what();
  }
  EXPECT_EQ(map->info().frames, 0);
}

TEST(SemanticMap, TheSameFramesUnderAnotherModelAreNotFusedTwice) {
  test::StreetScene scene(shortStreet(6));
  auto map = SemanticMap::open(freshPath("same-frames"), optionsAt(scene.params().origin));
  ingest(*map, map->beginRun("street", "m1"), scene);
  const auto frames = map->info().frames;
  const auto other = map->beginRun("street", "m2");
  const auto f = scene.frame(1);
  EXPECT_TRUE(map->hasFrame(other, f.scan.stamp_ns));
  EXPECT_FALSE(map->integrate(other, f.scan, f.pose));
  EXPECT_EQ(map->info().frames, frames);
  // Another sensor's frame with the same stamp is another frame.
  EXPECT_TRUE(map->integrate(map->beginRun("street-2", "m1"), f.scan, f.pose));
}

TEST(SemanticMap, TilesThirtyKilometresOutKeepCentimetres) {
  // A street 30 km east and 20 km north of the map origin, at 2 cm voxels.
  test::StreetParams p = shortStreet(4);
  test::StreetScene scene(p);
  MapOptions o = optionsAt(p.origin, 0.02);
  o.tile_size_m = 8.0;
  auto map = SemanticMap::open(freshPath("far"), o);
  const auto run = map->beginRun("far", "noisy");
  const Eigen::Vector3d offset(30000.0, 20000.0, 3.0);
  std::vector<Eigen::Vector3d> points;
  for (std::size_t i = 0; i < scene.frames(); ++i) {
    auto f = scene.frame(i);
    f.pose.T_world_lidar.pretranslate(offset);
    ASSERT_TRUE(map->integrate(run, f.scan, f.pose));
    for (Eigen::Index k = 0; k < f.scan.points_lidar.rows(); k += 211)
      points.push_back(f.pose.T_world_lidar * f.scan.points_lidar.row(k).head<3>().transpose().cast<double>());
  }
  ASSERT_GT(points.size(), 20u);
  for (const auto& w : points) {
    const auto hit = map->voxelAt(w);
    ASSERT_TRUE(hit) << w.transpose();
    // The voxel centre is the exact lattice centre (double), within half a voxel diagonal of the point.
    const Eigen::Vector3d expected = ((w / 0.02).array().floor() + 0.5).matrix() * 0.02;
    EXPECT_LT((hit->enu - expected).norm(), 1e-6);
    EXPECT_LE((hit->enu - w).norm(), 0.02 * std::sqrt(3.0) / 2 + 1e-6);
    EXPECT_LT((map->toEnu(hit->wgs84) - hit->enu).norm(), 1e-4);
  }
}

TEST(SemanticMap, PosesInAnotherEnuFrameAreConverted) {
  test::StreetScene scene(shortStreet(4));
  const GeoPoint map_origin = scene.params().origin;
  auto a = SemanticMap::open(freshPath("georef-a"), optionsAt(map_origin));
  // Map B's origin is ~800 m away: the same poses (ENU at the scene origin) must land on the same ground.
  auto b = SemanticMap::open(freshPath("georef-b"), optionsAt({map_origin.lat_deg + 0.005, map_origin.lon_deg + 0.008, 95.0}));
  ingest(*a, a->beginRun("s", "m"), scene);
  ingest(*b, b->beginRun("s", "m"), scene);
  // Every scanned point must be inside a voxel of both maps, at the same place on the globe.
  const auto f = scene.frame(2);
  int checked = 0;
  for (Eigen::Index k = 0; k < f.scan.points_lidar.rows(); k += 97) {
    const Eigen::Vector3d w = f.pose.T_world_lidar * f.scan.points_lidar.row(k).head<3>().transpose().cast<double>();
    const auto ha = a->voxelAt(w);
    const auto hb = b->voxelAt(b->toEnu(a->toWgs84(w)));
    ASSERT_TRUE(ha && hb) << w.transpose();
    // Each centre is within half a voxel diagonal of the point; lattices differ between maps.
    EXPECT_LT((b->toEnu(ha->wgs84) - hb->enu).norm(), 0.2 * std::sqrt(3.0) + 1e-6);
    ++checked;
  }
  EXPECT_GT(checked, 20);
}

TEST(SemanticMap, RayCastingClearsWhatDroveAway) {
  // Frames 0-3 see a vehicle at x≈20; later frames are cast through the same spot from a scene
  // without it. With free-space ray casting the vehicle's voxels fade; without they stay.
  test::StreetParams p = shortStreet(8);
  test::StreetScene scene(p);
  for (bool ray_cast : {false, true}) {
    MapOptions o = optionsAt(p.origin);
    auto map = SemanticMap::open(freshPath(ray_cast ? "ray-on" : "ray-off"), o);
    const auto run = map->beginRun("s", "m");
    IntegrateOptions io;
    io.ray_cast_free_space = ray_cast;
    // A lone "vehicle" return 6 m ahead at 1.1 m height, then frames whose rays pass through it
    // to a point twice as far.
    Pose pose;
    pose.T_world_lidar = Eigen::Translation3d(0.05, 0.05, 1.73) * Eigen::Isometry3d::Identity();
    const Eigen::Vector3f obj_lidar(6.1f, 0.1f, -0.63f);
    auto scanOf = [](const Eigen::Vector3f& p, std::int64_t stamp, int cls) {
      LabelledScan s;
      s.stamp_ns = stamp;
      s.points_lidar.resize(1, 4);
      s.points_lidar.row(0) << p.x(), p.y(), p.z(), 0.5f;
      s.class_id = {ClassId(static_cast<std::uint8_t>(cls))};
      s.posterior = Eigen::MatrixXf::Constant(1, 10, 0.01f);
      s.posterior(0, cls) = 0.91f;
      return s;
    };
    const Eigen::Vector3d obj_world = pose.T_world_lidar * obj_lidar.cast<double>();
    const Eigen::Vector3d wall_world = pose.T_world_lidar * (2.0f * obj_lidar).cast<double>();
    ASSERT_TRUE(map->integrate(run, scanOf(obj_lidar, 1, 9), pose, io));
    ASSERT_TRUE(map->voxelAt(obj_world));
    for (int i = 0; i < 6; ++i) ASSERT_TRUE(map->integrate(run, scanOf(2.0f * obj_lidar, 10 + i, 6), pose, io));
    EXPECT_EQ(static_cast<bool>(map->voxelAt(obj_world)), !ray_cast);
    EXPECT_TRUE(map->voxelAt(wall_world));
  }
}

TEST(SemanticMap, RejectsBadInputWithClearErrors) {
  const auto path = freshPath("bad");
  MapOptions o;
  o.origin = {999, 0, 0};
  try {
    SemanticMap::open(path, o);
    FAIL() << "invalid origin accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("origin"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(std::filesystem::exists(path));
  auto map = SemanticMap::open(path, optionsAt({51.0, -1.0, 0.0}));
  EXPECT_THROW(map->integrate(12345, LabelledScan{}, Pose{}), Error);  // unknown run
  const auto run = map->beginRun("s", "m");
  LabelledScan bad;
  bad.points_lidar.resize(3, 4);
  bad.points_lidar.setZero();
  bad.class_id.resize(3);
  bad.posterior = Eigen::MatrixXf::Zero(3, 4);  // 4 columns: the map has 10 leaves
  try {
    map->integrate(run, bad, Pose{});
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("posterior"), std::string::npos);
  }
  EXPECT_EQ(map->info().frames, 0);
}

TEST(SemanticMap, DamagedOrForeignFilesFailClearlyAndStayUntouched) {
  const std::string dir = test::tempDir("mapstore-damaged");
  auto bytesOf = [](const std::string& p) {
    std::ifstream in(p, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), {});
  };
  // Garbage.
  const std::string garbage = dir + "/garbage.db";
  std::ofstream(garbage, std::ios::binary) << std::string(8192, 'x');
  try {
    SemanticMap::open(garbage, optionsAt({51.0, -1.0, 0.0}));
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kCorrupt) << e.what();
  }
  EXPECT_EQ(bytesOf(garbage), std::string(8192, 'x'));
  // A good map, then a truncated copy of it.
  test::StreetScene scene(shortStreet(4));
  const std::string good = dir + "/good.db";
  {
    auto map = SemanticMap::open(good, optionsAt(scene.params().origin));
    ingest(*map, map->beginRun("s", "m"), scene);
  }
  const std::string good_bytes = bytesOf(good);
  ASSERT_GT(good_bytes.size(), 16384u);
  const std::string truncated = dir + "/truncated.db";
  std::ofstream(truncated, std::ios::binary) << good_bytes.substr(0, good_bytes.size() / 2);
  try {
    auto map = SemanticMap::open(truncated, MapOptions{});
    map->info();
    map->box(boxQuery(Eigen::AlignedBox3d(Eigen::Vector3d(-99, -99, -9), Eigen::Vector3d(99, 99, 9)), std::nullopt, 1000000));
    FAIL() << "truncated map opened and read without error";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kCorrupt) << e.what();
  }
  EXPECT_EQ(bytesOf(good), good_bytes);  // nothing lost
  EXPECT_GT(SemanticMap::open(good, MapOptions{})->info().voxels, 0);
  // Another program's SQLite database.
  const std::string foreign = dir + "/foreign.db";
  {
    sql::Database db(foreign, sql::Database::Mode::kCreate);
    db.exec("CREATE TABLE people(name TEXT); INSERT INTO people VALUES('ada')");
  }
  const std::string foreign_bytes = bytesOf(foreign);
  try {
    SemanticMap::open(foreign, optionsAt({51.0, -1.0, 0.0}));
    FAIL() << "a foreign database was taken for a map";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kUnsupported) << e.what();
  }
  EXPECT_EQ(bytesOf(foreign), foreign_bytes);
  // An empty file without an origin cannot become a map.
  std::ofstream(dir + "/empty.db").close();
  try {
    MapOptions no_create;
    no_create.create_if_missing = false;
    SemanticMap::open(dir + "/empty.db", no_create);
    FAIL() << "an empty file without an origin must not become a map";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kInvalidArgument) << e.what();
  }
}

}  // namespace
}  // namespace semmap

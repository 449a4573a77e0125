#include "mapstore/frame_voxels.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iterator>
#include <limits>
#include <map>
#include <numeric>

#include "pipeline/error.hpp"
#include "tests/common/test_data.hpp"
#include "tests/mapstore/street_scene.hpp"

namespace semmap {
namespace {

LabelledScan scanOf(const std::vector<Eigen::Vector3f>& pts, const std::vector<int>& cls) {
  LabelledScan s;
  s.points_lidar.resize(Eigen::Index(pts.size()), 4);
  s.posterior = Eigen::MatrixXf::Constant(Eigen::Index(pts.size()), 10, 0.02f);
  for (std::size_t i = 0; i < pts.size(); ++i) {
    s.points_lidar.row(Eigen::Index(i)) << pts[i].x(), pts[i].y(), pts[i].z(), 1.0f;
    s.posterior(Eigen::Index(i), cls[i]) = 0.82f;
    s.class_id.push_back(ClassId(std::uint8_t(cls[i])));
  }
  return s;
}

TEST(FrameVoxels, PointsOfOneVoxelBecomeOneObservation) {
  const VoxelGrid grid(0.1, 6.4);
  const auto scan = scanOf({{2.01f, 0.01f, 0.01f}, {2.02f, 0.05f, 0.03f}, {5.0f, 1.0f, 0.0f}, {100.f, 0, 0}}, {3, 3, 8, 1});
  const FrameVoxels f = aggregateScan(scan, Eigen::Isometry3d::Identity(), grid, 10, {0.5, 60.0, false});
  ASSERT_EQ(f.voxels.size(), 2u);  // the 100 m return is out of range
  EXPECT_EQ(f.points_used, 3u);
  const auto& v = f.voxels[0].index.x() == 20 ? f.voxels[0] : f.voxels[1];
  EXPECT_EQ(v.points, 2);
  EXPECT_EQ(v.cls[0], 3);
  std::vector<float> p(10);
  v.posterior(p);
  EXPECT_NEAR(std::accumulate(p.begin(), p.end(), 0.0f), 1.0f, 0.01f);
  EXPECT_NEAR(p[3], 0.82f, 0.01f);
}

TEST(FrameVoxels, AggregatingAStreetScanMatchesTheDirectComputation) {
  // The reference groups points by voxel with a map and sums each voxel's posteriors in point
  // order: every observation (voxel, points, top-3 classes and probabilities) must be identical.
  test::StreetParams p;
  p.length_m = 4;
  const test::StreetScene scene(p);
  const auto f = scene.frame(2);
  LabelledScan scan = f.scan;
  scan.posterior(7, 3) = std::numeric_limits<float>::quiet_NaN();  // a point to skip
  const VoxelGrid grid(0.1, 64.0);
  const std::size_t k = static_cast<std::size_t>(scan.posterior.cols());
  const Eigen::Isometry3d T_map_lidar = Eigen::Translation3d(3.0, -2.0, 0.5) * Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ());
  const FrameVoxels got = aggregateScan(scan, T_map_lidar, grid, k, {0.5, 30.0, false});

  std::map<std::uint64_t, std::vector<Eigen::Index>> by_voxel;  // points in index order
  for (Eigen::Index i = 0; i < scan.points_lidar.rows(); ++i) {
    const Eigen::Vector3d p_lidar = scan.points_lidar.row(i).head<3>().transpose().cast<double>();
    if (p_lidar.squaredNorm() < 0.25 || p_lidar.squaredNorm() > 900 || !scan.posterior.row(i).allFinite()) continue;
    VoxelIndex g;
    if (grid.indexOf(T_map_lidar * p_lidar, &g)) by_voxel[VoxelGrid::pack(g)].push_back(i);
  }
  ASSERT_EQ(got.voxels.size(), by_voxel.size());
  std::size_t v = 0, used = 0;
  for (const auto& [code, points] : by_voxel) {
    std::vector<float> mean(k, 0.0f);
    for (Eigen::Index i : points)
      for (std::size_t c = 0; c < k; ++c) mean[c] += scan.posterior(i, Eigen::Index(c));
    for (float& m : mean) m /= float(points.size());
    std::vector<std::size_t> order(k);
    std::iota(order.begin(), order.end(), 0);
    std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return mean[a] > mean[b]; });
    const VoxelObservation& o = got.voxels[v++];
    ASSERT_EQ(VoxelGrid::pack(o.index), code);
    EXPECT_EQ(o.points, std::min<std::size_t>(points.size(), 255));
    for (int t = 0; t < 3; ++t) {
      EXPECT_EQ(o.cls[t], order[std::size_t(t)]);
      EXPECT_EQ(o.prob[t], std::lround(std::clamp(mean[order[std::size_t(t)]], 0.0f, 1.0f) * 255.0f));
    }
    used += points.size();
  }
  EXPECT_EQ(got.points_used, used);
  EXPECT_GT(got.voxels.size(), 1000u);
}

TEST(FrameVoxels, EncodeDecodeRoundTrips) {
  const VoxelGrid grid(0.1, 6.4);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() << 30000.3, -20000.7, 12.0;
  const auto scan = scanOf({{2, 0, 0}, {-3, 4, 1}, {10, -10, -1.5}}, {0, 4, 9});
  const FrameVoxels f = aggregateScan(scan, T, grid, 10, {0.5, 60.0, true});
  const FrameVoxels g = decode(encode(f), "test");
  EXPECT_EQ(g.sensor_enu, f.sensor_enu);
  EXPECT_EQ(g.ray_cast, true);
  ASSERT_EQ(g.voxels.size(), f.voxels.size());
  for (std::size_t i = 0; i < g.voxels.size(); ++i) {
    EXPECT_EQ(g.voxels[i].index, f.voxels[i].index);
    EXPECT_EQ(g.voxels[i].points, f.voxels[i].points);
    EXPECT_EQ(g.voxels[i].cls[0], f.voxels[i].cls[0]);
    EXPECT_EQ(g.voxels[i].prob[1], f.voxels[i].prob[1]);
  }
}

TEST(FrameVoxels, DecodeRejectsDamagedRecords) {
  const VoxelGrid grid(0.1, 6.4);
  auto blob = encode(aggregateScan(scanOf({{2, 0, 0}, {3, 1, 0}}, {0, 1}), Eigen::Isometry3d::Identity(), grid, 10, {}));
  auto truncated = blob;
  truncated.resize(blob.size() - 3);
  EXPECT_THROW(decode(truncated, "frame 7"), Error);
  auto bad_magic = blob;
  bad_magic[0] ^= 0xFF;
  try {
    decode(bad_magic, "frame 7");
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kCorrupt);
    EXPECT_EQ(e.where(), "frame 7");
  }
  EXPECT_THROW(decode({}, "empty"), Error);
}

/// The saved fuzzer finding `name` (tests/fuzz/regressions/frame_voxels/).
std::vector<std::uint8_t> finding(const std::string& name) {
  std::ifstream in(test::sourceDir() + "/tests/fuzz/regressions/frame_voxels/" + name, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

TEST(FrameVoxels, DamagedRecordsThatDecodeStillCannotWalkRaysAcrossTheLattice) {
  // Records whose checksum holds but whose sensor, range or voxel indices are impossible: each
  // once overflowed an index or walked rays thousands of km long (libFuzzer findings).
  for (const char* name : {"sensor_far_outside_lattice.smfv", "voxel_16m_voxels_from_sensor.smfv",
                           "voxel_index_overflows_ray_length.smfv"}) {
    const auto blob = finding(name);
    ASSERT_FALSE(blob.empty()) << name;
    try {
      const FrameVoxels f = decode(blob, name);
      (void)freeVoxels(f, 0.1);
      ADD_FAILURE() << name << " was accepted";
    } catch (const Error& e) {
      EXPECT_EQ(e.kind(), ErrorKind::kCorrupt) << name << ": " << e.what();
    }
  }
}

TEST(FrameVoxels, AFlippedByteAnywhereIsAChecksumErrorAndVersionOneRecordsStillRead) {
  const VoxelGrid grid(0.1, 6.4);
  const FrameVoxels f = aggregateScan(scanOf({{2, 0, 0}, {3, 1, 0}, {-4, 2, 1}}, {0, 1, 2}), Eigen::Isometry3d::Identity(),
                                      grid, 10, {});
  const auto blob = encode(f);
  for (std::size_t at = 5; at < blob.size(); ++at) {  // after magic and version
    auto damaged = blob;
    damaged[at] ^= 0x01;
    try {
      decode(damaged, "frame 3");
      FAIL() << "a flipped bit at byte " << at << " decoded";
    } catch (const Error& e) {
      EXPECT_EQ(e.kind(), ErrorKind::kCorrupt) << at;
    }
  }
  // A version-1 record (maps written before records carried a checksum): no trailer.
  auto v1 = blob;
  v1[4] = 1;
  v1.resize(v1.size() - 4);
  const FrameVoxels g = decode(v1, "old frame");
  ASSERT_EQ(g.voxels.size(), f.voxels.size());
  EXPECT_EQ(g.voxels.back().index, f.voxels.back().index);
}

TEST(FrameVoxels, RejectsMismatchedScans) {
  const VoxelGrid grid(0.1, 6.4);
  auto scan = scanOf({{2, 0, 0}}, {0});
  scan.class_id.clear();
  EXPECT_THROW(aggregateScan(scan, Eigen::Isometry3d::Identity(), grid, 10, {}), Error);
  EXPECT_THROW(aggregateScan(scanOf({{2, 0, 0}}, {0}), Eigen::Isometry3d::Identity(), grid, 12, {}), Error);
}

TEST(FrameVoxels, FreeVoxelsLieOnTheRayAndExcludeEndpoints) {
  const VoxelGrid grid(0.1, 6.4);
  // Endpoints well inside voxels x = 30 and x = 15 (no float rounding at boundaries).
  const auto scan = scanOf({{3.04f, 0.05f, 0.05f}, {1.54f, 0.05f, 0.05f}}, {0, 1});
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() << 0.01, 0.0, 0.0;
  const FrameVoxels f = aggregateScan(scan, T, grid, 10, {0.5, 60.0, true});
  const auto free = freeVoxels(f, grid.resolution_m());
  ASSERT_FALSE(free.empty());
  EXPECT_TRUE(std::is_sorted(free.begin(), free.end()));
  for (std::uint64_t code : free) {
    const VoxelIndex g = VoxelGrid::unpack(code);
    EXPECT_EQ(g.y(), 0);
    EXPECT_EQ(g.z(), 0);
    EXPECT_GE(g.x(), 0);
    EXPECT_LT(g.x(), 30);
    EXPECT_NE(g.x(), 15);  // the near endpoint's voxel stays occupied
  }
  EXPECT_EQ(free.size(), 29u);  // x = 0..29 except the endpoint at 15
  const auto tiles = touchedTiles(f, free, grid);
  EXPECT_EQ(tiles.size(), 1u);
}

}  // namespace
}  // namespace semmap

#include "mapstore/frame_voxels.hpp"

#include <gtest/gtest.h>

#include <numeric>

#include "pipeline/error.hpp"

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

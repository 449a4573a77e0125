#include "mapstore/voxel_grid.hpp"

#include <gtest/gtest.h>

#include "pipeline/error.hpp"

namespace semmap {
namespace {

TEST(VoxelGrid, IndexesTilesAndKeysConsistently) {
  const VoxelGrid grid(0.1, 6.4);
  EXPECT_EQ(grid.voxelsPerTile(), 64);
  for (const Eigen::Vector3d& p : {Eigen::Vector3d(0.05, 0.05, 0.05), Eigen::Vector3d(-0.05, -6.45, -3.0),
                                  Eigen::Vector3d(30000.123, -20000.987, 12.34)}) {
    VoxelIndex g;
    ASSERT_TRUE(grid.indexOf(p, &g));
    const TileKey t = grid.tileOf(g);
    const Eigen::Vector3d o = grid.tileOrigin(t);
    EXPECT_GE(p.x(), o.x() - 1e-9);
    EXPECT_LT(p.x(), o.x() + 6.4 + 1e-9);
    EXPECT_EQ(grid.globalIndex(grid.localKey(g, t), t), g);
    EXPECT_LE((grid.centre(g) - p).cwiseAbs().maxCoeff(), 0.05 + 1e-9);
    EXPECT_EQ(VoxelGrid::unpack(VoxelGrid::pack(g)), g);
  }
  VoxelIndex g;
  EXPECT_FALSE(grid.indexOf(Eigen::Vector3d(0, 0, 1e6), &g));
  EXPECT_FALSE(grid.indexOf(Eigen::Vector3d(std::nan(""), 0, 0), &g));
}

TEST(VoxelGrid, PackOrderIsXMajor) {
  EXPECT_LT(VoxelGrid::pack({-1, 100, 100}), VoxelGrid::pack({0, -100, -100}));
  EXPECT_LT(VoxelGrid::pack({0, -1, 100}), VoxelGrid::pack({0, 0, -100}));
}

TEST(VoxelGrid, RejectsTilesThatAreNotWholeVoxels) {
  EXPECT_THROW(VoxelGrid(0.1, 6.45), Error);
  EXPECT_THROW(VoxelGrid(0.0, 64), Error);
  EXPECT_THROW(VoxelGrid(0.001, 64), Error);
}

}  // namespace
}  // namespace semmap

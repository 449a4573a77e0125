#include "mapstore/tile.hpp"

#include <gtest/gtest.h>

#include "pipeline/error.hpp"

namespace semmap {
namespace {

FrameVoxels frameWith(const std::vector<VoxelIndex>& voxels, int cls) {
  FrameVoxels f;
  for (const auto& g : voxels) {
    VoxelObservation v;
    v.index = g;
    v.points = 1;
    v.cls[0] = static_cast<std::uint8_t>(cls);
    v.prob[0] = 230;
    f.voxels.push_back(v);
  }
  std::sort(f.voxels.begin(), f.voxels.end(),
            [](const auto& a, const auto& b) { return VoxelGrid::pack(a.index) < VoxelGrid::pack(b.index); });
  return f;
}

TEST(Tile, AppliesOnlyItsOwnVoxels) {
  const VoxelGrid grid(0.1, 6.4);
  Tile t(1, {0, 0}, grid);
  t.apply(frameWith({{1, 1, 0}, {63, 63, 5}, {64, 0, 0}, {-1, 0, 0}}, 3), {}, FusionParams{}, 10, 7);
  EXPECT_EQ(t.appliedSeq(), 7);
  EXPECT_TRUE(t.dirty());
  std::size_t n = 0;
  t.forEachLabelled([&](const VoxelIndex& g, const SemanticOcTreeNode& node) {
    EXPECT_TRUE(g.x() >= 0 && g.x() < 64 && g.y() >= 0 && g.y() < 64);
    EXPECT_EQ(node.belief().best(), ClassId(3));
    ++n;
  });
  EXPECT_EQ(n, 2u);
  const auto idx = t.index(10);
  EXPECT_EQ(idx->voxels[3].size(), 2u);
  EXPECT_EQ(t.classCounts(ClassSet::defaultSet())[3], 2);
}

TEST(Tile, SerialiseRestoreRoundTripsAndDetectsDamage) {
  const VoxelGrid grid(0.1, 6.4);
  Tile t(1, {-2, 3}, grid);
  t.apply(frameWith({{-100, 200, 1}, {-90, 250, -4}}, 8), {}, FusionParams{}, 10, 1);
  const auto blob = t.serialise();
  Tile back(1, {-2, 3}, grid);
  back.restore(blob, "tile");
  EXPECT_EQ(back.tree().size(), t.tree().size());
  EXPECT_EQ(back.classCounts(ClassSet::defaultSet()), t.classCounts(ClassSet::defaultSet()));
  auto damaged = blob;
  damaged[damaged.size() / 2] ^= 0x5A;
  try {
    back.restore(damaged, "tile (-2,3)");
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kCorrupt);
    EXPECT_EQ(e.where(), "tile (-2,3)");
  }
  auto truncated = blob;
  truncated.resize(blob.size() - 10);
  EXPECT_THROW(back.restore(truncated, "t"), Error);
  back.restore({}, "empty");
  EXPECT_EQ(back.tree().size(), 0u);
}

TEST(Tile, FreeSpaceMissesClearEndpoints) {
  const VoxelGrid grid(0.1, 6.4);
  Tile t(1, {0, 0}, grid);
  t.apply(frameWith({{5, 5, 5}}, 9), {}, FusionParams{}, 10, 1);
  const std::vector<std::uint64_t> free = {VoxelGrid::pack({5, 5, 5})};
  for (int i = 0; i < 4; ++i) t.apply(FrameVoxels{}, free, FusionParams{}, 10, 2 + i);
  EXPECT_EQ(t.classCounts(ClassSet::defaultSet())[9], 0);
}

}  // namespace
}  // namespace semmap

#include "mapstore/tile_snapshot.hpp"

#include <gtest/gtest.h>

#include <random>
#include <set>

#include "pipeline/enu_frame.hpp"
#include "tests/mapstore/street_scene.hpp"
#include "tests/mapstore/voxel_frames.hpp"

namespace semmap {
namespace {

using test::frameOf;

/// The snapshot's voxels as (global pack code → best leaf, observations).
std::map<std::uint64_t, std::pair<int, int>> contents(const TileSnapshot& s) {
  std::map<std::uint64_t, std::pair<int, int>> out;
  std::uint64_t last_block = 0;
  bool first = true;
  for (const auto& b : s.blocks()) {
    EXPECT_TRUE(first || b->code > last_block) << "blocks out of order";
    first = false;
    last_block = b->code;
    EXPECT_FALSE(b->voxels.empty());
    for (std::size_t i = 0; i < b->voxels.size(); ++i) {
      const SnapshotVoxel& v = b->voxels[i];
      EXPECT_EQ(blockCode(v), b->code);
      if (i) {
        EXPECT_LT(b->voxels[i - 1].code(), v.code());
      }
      EXPECT_TRUE(b->leaf_mask & (1u << v.best));
      out[VoxelGrid::pack(s.globalIndex(v))] = {v.best, v.belief.observations};
    }
    // The x slices index: slice i is [x_begin[i], x_begin[i + 1]).
    EXPECT_EQ(b->x_begin.front(), 0u);
    EXPECT_EQ(b->x_begin.back(), b->voxels.size());
    for (int x = 0; x < kBlockVoxels; ++x)
      for (std::size_t i = b->x_begin[x]; i < b->x_begin[x + 1]; ++i) EXPECT_EQ(b->voxels[i].x % kBlockVoxels, x);
  }
  return out;
}

TEST(TileSnapshot, PatchingFrameByFrameEqualsBuildingFromTheTree) {
  const VoxelGrid grid(0.1, 12.8);
  const ClassSet& classes = ClassSet::defaultSet();
  Tile tile(1, {-1, 2}, grid);
  auto snap = TileSnapshot::fromTile(tile, classes);
  EXPECT_EQ(snap->voxelCount(), 0u);
  std::mt19937 rng(3);
  std::uniform_int_distribution<int> x(-128, -1), y(256, 383), z(-40, 40), cls(0, 9);
  for (int frame = 1; frame <= 12; ++frame) {
    std::set<std::uint64_t> seen;
    std::vector<std::pair<VoxelIndex, int>> voxels;
    while (voxels.size() < 400) {
      const VoxelIndex g(x(rng), y(rng), z(rng));
      if (seen.insert(VoxelGrid::pack(g)).second) voxels.emplace_back(g, cls(rng));
    }
    std::vector<std::uint64_t> free;  // clear a few voxels every frame
    for (int i = 0; i < 30; ++i) {
      const VoxelIndex g(x(rng), y(rng), z(rng));
      if (!seen.count(VoxelGrid::pack(g))) free.push_back(VoxelGrid::pack(g));
    }
    std::sort(free.begin(), free.end());
    free.erase(std::unique(free.begin(), free.end()), free.end());
    std::vector<Tile::Change> changed;
    tile.apply(frameOf(voxels), free, FusionParams{}, classes.numLeaves(), frame, &changed);
    std::vector<VoxelChange> changes;
    for (const auto& c : changed) changes.push_back(TileSnapshot::changeOf(tile, c, classes));
    const auto next = snap->patched(changes, classes);
    const auto rebuilt = TileSnapshot::fromTile(tile, classes);
    ASSERT_EQ(contents(*next), contents(*rebuilt)) << "frame " << frame;
    EXPECT_EQ(next->classCounts(), rebuilt->classCounts());
    EXPECT_EQ(next->classCounts(), tile.classCounts(classes));
    EXPECT_EQ(next->voxelCount(), rebuilt->voxelCount());
    snap = next;
  }
  EXPECT_GT(snap->voxelCount(), 3000u);
}

TEST(TileSnapshot, SharesUntouchedBlocksAndLeavesTheOldSnapshotAlone) {
  const VoxelGrid grid(0.1, 12.8);
  const ClassSet& classes = ClassSet::defaultSet();
  Tile tile(1, {0, 0}, grid);
  tile.apply(frameOf({{{1, 1, 0}, 3}, {{100, 100, 0}, 5}}), {}, FusionParams{}, classes.numLeaves(), 1);
  const auto before = TileSnapshot::fromTile(tile, classes);
  ASSERT_EQ(before->blocks().size(), 2u);
  std::vector<Tile::Change> changed;
  tile.apply(frameOf({{{2, 1, 0}, 3}}), {}, FusionParams{}, classes.numLeaves(), 2, &changed);
  std::vector<VoxelChange> changes;
  for (const auto& c : changed) changes.push_back(TileSnapshot::changeOf(tile, c, classes));
  const auto after = before->patched(changes, classes);
  EXPECT_EQ(before->voxelCount(), 2u);
  EXPECT_EQ(after->voxelCount(), 3u);
  EXPECT_NE(after->blocks()[0].get(), before->blocks()[0].get());  // touched: rebuilt
  EXPECT_EQ(after->blocks()[1].get(), before->blocks()[1].get());  // untouched: shared
}

/// Every field of two snapshots, block by block and record by record.
void expectSameRecords(const TileSnapshot& a, const TileSnapshot& b, int frame) {
  ASSERT_EQ(a.blocks().size(), b.blocks().size()) << "frame " << frame;
  for (std::size_t i = 0; i < a.blocks().size(); ++i) {
    const SnapshotBlock& x = *a.blocks()[i];
    const SnapshotBlock& y = *b.blocks()[i];
    ASSERT_EQ(x.code, y.code);
    ASSERT_EQ(x.leaf_mask, y.leaf_mask);
    ASSERT_EQ(x.x_begin, y.x_begin);
    ASSERT_EQ(x.voxels.size(), y.voxels.size());
    ASSERT_EQ(x.memoryBytes(), y.memoryBytes());
    for (std::size_t k = 0; k < x.voxels.size(); ++k) {
      const SnapshotVoxel &u = x.voxels[k], &v = y.voxels[k];
      ASSERT_EQ(u.code(), v.code()) << "frame " << frame << " block " << i << " voxel " << k;
      ASSERT_EQ(u.log_odds_milli, v.log_odds_milli);
      ASSERT_EQ(u.best, v.best);
      ASSERT_EQ(u.specific, v.specific);
      ASSERT_EQ(u.belief, v.belief);
    }
  }
  EXPECT_EQ(a.classCounts(), b.classCounts());
  EXPECT_EQ(a.voxelCount(), b.voxelCount());
  // (The snapshots' own memoryBytes() may differ: the vector of block pointers grows
  // differently when patched than when built; each block's is compared above.)
}

TEST(TileSnapshot, PatchingAStreetFrameByFrameGivesTheRebuiltRecordsExactly) {
  // Real scan geometry (dense walls and road, many voxels per block, re-observed every frame)
  // with free space ray cast, so that frames also unlabel voxels: the patched snapshot must
  // hold exactly the records a snapshot built from the whole tree holds.
  test::StreetParams p;
  p.length_m = 12;
  p.step_m = 2;
  p.beams = 16;
  p.azimuth_step_deg = 1.0;
  p.max_range_m = 20;
  const test::StreetScene scene(p);
  const VoxelGrid grid(0.1, 12.8);
  const ClassSet& classes = ClassSet::defaultSet();
  EnuFrame geo(p.origin);
  Tile tile(1, {0, 0}, grid);
  auto snap = TileSnapshot::fromTile(tile, classes);
  for (std::size_t i = 0; i < scene.frames(); ++i) {
    const auto f = scene.frame(i);
    const FrameVoxels frame = aggregateScan(f.scan, geo.T_map_lidar(f.pose), grid, classes.numLeaves(), {0.5, 20.0, true});
    std::vector<Tile::Change> changed;
    tile.apply(frame, freeVoxels(frame, grid.resolution_m()), FusionParams{}, classes.numLeaves(), std::int64_t(i) + 1,
               &changed);
    std::vector<VoxelChange> changes;
    for (const auto& c : changed) changes.push_back(TileSnapshot::changeOf(tile, c, classes));
    snap = snap->patched(std::move(changes), classes);
    expectSameRecords(*snap, *TileSnapshot::fromTile(tile, classes), int(i));
  }
  EXPECT_GT(snap->voxelCount(), 5000u);
  std::size_t biggest = 0;
  for (const auto& b : snap->blocks()) biggest = std::max(biggest, b->voxels.size());
  EXPECT_GT(biggest, 500u);  // blocks are patched far more often than built
}

TEST(TileSnapshot, FindsVoxelsAndReportsTheirCellsInEnu) {
  const VoxelGrid grid(0.1, 6.4);
  const ClassSet& classes = ClassSet::defaultSet();
  Tile tile(1, {3, -2}, grid);
  const VoxelIndex g(3 * 64 + 5, -2 * 64 + 7, -3);
  tile.apply(frameOf({{g, 8}}), {}, FusionParams{}, classes.numLeaves(), 1);
  const auto s = TileSnapshot::fromTile(tile, classes);
  const SnapshotVoxel* v = s->find(g);
  ASSERT_NE(v, nullptr);
  EXPECT_EQ(v->best, 8);
  EXPECT_EQ(s->globalIndex(*v), g);
  EXPECT_GT(v->occupancy(), 0.5f);
  EXPECT_TRUE(s->blockBox(*s->blocks()[0]).contains(s->centre(*v)));
  EXPECT_EQ(s->find(VoxelIndex(g.x() + 1, g.y(), g.z())), nullptr);
  EXPECT_EQ(s->find(VoxelIndex(0, 0, 0)), nullptr);  // another tile
}

}  // namespace
}  // namespace semmap

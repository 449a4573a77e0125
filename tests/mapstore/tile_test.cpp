#include "mapstore/tile.hpp"

#include <gtest/gtest.h>

#include <fstream>
#include <iterator>

#include "pipeline/error.hpp"
#include "tests/common/test_data.hpp"
#include "tests/mapstore/voxel_frames.hpp"

namespace semmap {
namespace {

using test::frameOf;

TEST(Tile, AppliesOnlyItsOwnVoxels) {
  const VoxelGrid grid(0.1, 6.4);
  Tile t(1, {0, 0}, grid);
  t.apply(frameOf({{1, 1, 0}, {63, 63, 5}, {64, 0, 0}, {-1, 0, 0}}, 3), {}, FusionParams{}, 10, 7);
  EXPECT_EQ(t.appliedSeq(), 7);
  EXPECT_TRUE(t.dirty());
  std::size_t n = 0;
  t.forEachLabelled([&](const VoxelIndex& g, const SemanticOcTreeNode& node) {
    EXPECT_TRUE(g.x() >= 0 && g.x() < 64 && g.y() >= 0 && g.y() < 64);
    EXPECT_EQ(node.belief().best(), ClassId(3));
    ++n;
  });
  EXPECT_EQ(n, 2u);
  EXPECT_EQ(t.classCounts(ClassSet::defaultSet())[3], 2);
}

TEST(Tile, SerialiseRestoreRoundTripsAndDetectsDamage) {
  const VoxelGrid grid(0.1, 6.4);
  Tile t(1, {-2, 3}, grid);
  t.apply(frameOf({{-100, 200, 1}, {-90, 250, -4}}, 8), {}, FusionParams{}, 10, 1);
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

TEST(Tile, ReportsEveryVoxelItChangesOnce) {
  const VoxelGrid grid(0.1, 6.4);
  Tile t(1, {0, 0}, grid);
  std::vector<Tile::Change> changed;
  t.apply(frameOf({{1, 1, 0}, {2, 1, 0}, {64, 0, 0}}, 3), {}, FusionParams{}, 10, 1, &changed);
  ASSERT_EQ(changed.size(), 2u);  // the third voxel belongs to the next tile
  EXPECT_EQ(changed[0].index, VoxelIndex(1, 1, 0));
  EXPECT_TRUE(t.isLabelled(*changed[1].node));
  changed.clear();
  const std::vector<std::uint64_t> free = {VoxelGrid::pack({1, 1, 0}), VoxelGrid::pack({9, 9, 9})};
  t.apply(FrameVoxels{}, free, FusionParams{}, 10, 2, &changed);
  ASSERT_EQ(changed.size(), 1u);  // (9,9,9) was never labelled: not a change queries can see
  EXPECT_EQ(changed[0].index, VoxelIndex(1, 1, 0));
}

/// The saved fuzzer finding `file` (tests/fuzz/regressions/).
std::vector<std::uint8_t> finding(const std::string& file) {
  std::ifstream in(test::sourceDir() + "/tests/fuzz/regressions/" + file, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

/// Restoring the saved finding `file` is refused as damage, with `message` in the error.
void expectDamagedTree(const std::string& file, const std::string& message) {
  const auto blob = finding(file);
  ASSERT_FALSE(blob.empty()) << file;
  const VoxelGrid grid(0.1, 64.0);
  Tile tile(1, {0, 0}, grid);
  try {
    tile.restore(blob, "tile (0,0)");
    FAIL() << file << " accepted";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kCorrupt);
    EXPECT_NE(std::string(e.what()).find(message), std::string::npos) << e.what();
  }
}

TEST(Tile, AStoredNodeObservedWithoutAMostProbableClassIsDamage) {
  // Length and hash valid, the node's belief not normalised (libFuzzer finding): its class
  // index 255 once reached a shift by 255 when the tile's snapshot was built.
  expectDamagedTree("tile/observed_node_without_a_class.smtb", "without a most probable class");
}

TEST(Tile, AStoredLabelledNodeSpanningMoreThanSixteenVoxelsIsDamage) {
  // A pruned labelled node near the root (libFuzzer timeout): every reader of the tile visited
  // each of the billions of voxels it stands for.
  expectDamagedTree("tile/labelled_node_spanning_the_tile.smtb", "spans more than 16 voxels");
}

TEST(Tile, StatsOfAnEmptyBlobAreEmpty) {
  EXPECT_TRUE(Tile::parseStats(finding("tile_stats/empty_stats_blob")).empty());
  EXPECT_TRUE(Tile::parseStats({}).empty());
}

TEST(Tile, RejectsTreesOfAnOlderFormat) {
  const VoxelGrid grid(0.1, 6.4);
  Tile t(1, {0, 0}, grid);
  t.apply(frameOf({{1, 1, 0}}, 3), {}, FusionParams{}, 10, 1);
  auto blob = t.serialise();
  blob[4] = 1;  // tree version 1: a whole .ot stream, not node data
  try {
    t.restore(blob, "tile (0,0)");
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kUnsupported);
  }
}

TEST(Tile, FreeSpaceMissesClearEndpoints) {
  const VoxelGrid grid(0.1, 6.4);
  Tile t(1, {0, 0}, grid);
  t.apply(frameOf({{5, 5, 5}}, 9), {}, FusionParams{}, 10, 1);
  const std::vector<std::uint64_t> free = {VoxelGrid::pack({5, 5, 5})};
  for (int i = 0; i < 4; ++i) t.apply(FrameVoxels{}, free, FusionParams{}, 10, 2 + i);
  EXPECT_EQ(t.classCounts(ClassSet::defaultSet())[9], 0);
}

}  // namespace
}  // namespace semmap

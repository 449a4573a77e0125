#include "mapstore/semantic_octree.hpp"

#include <gtest/gtest.h>

#include <cstring>
#include <limits>
#include <memory>
#include <sstream>

namespace semmap {
namespace {

std::vector<float> onehot(int c, float p = 0.9f) {
  std::vector<float> v(10, (1 - p) / 9);
  v[std::size_t(c)] = p;
  return v;
}

octomap::OcTreeKey keyAt(int x, int y, int z) {
  return octomap::OcTreeKey(octomap::key_type(32768 + x), octomap::key_type(32768 + y), octomap::key_type(32768 + z));
}

TEST(SemanticOcTreeNode, IsCompact) { EXPECT_LE(sizeof(SemanticOcTreeNode), 32u); }

TEST(SemanticOcTree, SerialisationRoundTripsEveryPayload) {
  SemanticOcTree tree(0.1);
  FusionParams fusion;
  for (int i = 0; i < 50; ++i) {
    tree.integrateHit(keyAt(i, -i, i % 7), fusion, onehot(i % 10));
    if (i % 3 == 0) tree.integrateHit(keyAt(i, -i, i % 7), fusion, onehot((i + 1) % 10, 0.6f));
  }
  tree.integrateMiss(keyAt(100, 100, 0));
  tree.updateInnerOccupancy();
  std::stringstream s;
  ASSERT_TRUE(tree.write(s));
  std::unique_ptr<octomap::AbstractOcTree> read(octomap::AbstractOcTree::read(s));
  auto* back = dynamic_cast<SemanticOcTree*>(read.get());
  ASSERT_NE(back, nullptr) << "the factory must know the SemanticOcTree type";
  EXPECT_EQ(back->size(), tree.size());
  for (int i = 0; i < 50; ++i) {
    const auto* a = tree.search(keyAt(i, -i, i % 7));
    const auto* b = back->search(keyAt(i, -i, i % 7));
    ASSERT_TRUE(a && b);
    EXPECT_TRUE(*a == *b);
    EXPECT_EQ(b->belief().observations, i % 3 == 0 ? 2 : 1);
  }
  EXPECT_FALSE(back->isNodeOccupied(back->search(keyAt(100, 100, 0))));
}

TEST(SemanticOcTree, CheckedReaderRoundTripsAndRefusesHostileData) {
  SemanticOcTree tree(0.1);
  for (int i = 0; i < 20; ++i) tree.integrateHit(keyAt(i, 2 * i, -i), FusionParams{}, onehot(i % 10));
  std::stringstream good;
  tree.writeData(good);
  SemanticOcTree back(0.1);
  std::string why;
  ASSERT_TRUE(back.readDataChecked(good, &why)) << why;
  EXPECT_EQ(back.size(), tree.size());
  EXPECT_TRUE(*back.search(keyAt(7, 14, -7)) == *tree.search(keyAt(7, 14, -7)));

  // A chain of 40 single children: deeper than any tree, and would recurse without bound.
  const std::string node_data(4 + 2 + 16, '\0');
  std::string deep;
  for (int i = 0; i < 40; ++i) deep += node_data + '\x01';
  std::istringstream deep_in(deep);
  EXPECT_FALSE(back.readDataChecked(deep_in, &why));
  EXPECT_NE(why.find("deeper"), std::string::npos) << why;
  EXPECT_EQ(back.size(), 0u);
  // Not-a-number occupancy.
  std::string nan_node = node_data + '\0';
  const float nan = std::numeric_limits<float>::quiet_NaN();
  std::memcpy(nan_node.data(), &nan, 4);
  std::istringstream nan_in(nan_node);
  EXPECT_FALSE(back.readDataChecked(nan_in, &why));
  EXPECT_NE(why.find("finite"), std::string::npos) << why;
  // Cut short.
  std::istringstream short_in(good.str().substr(0, good.str().size() / 2));
  EXPECT_FALSE(back.readDataChecked(short_in, &why));
}

TEST(SemanticOcTree, PruningNeverMergesDifferentClasses) {
  FusionParams fusion;
  // A 2x2x2 block whose voxels agree in occupancy but one of which has another class.
  SemanticOcTree tree(0.1);
  for (int x = 0; x < 2; ++x)
    for (int y = 0; y < 2; ++y)
      for (int z = 0; z < 2; ++z)
        for (int rep = 0; rep < 10; ++rep)  // saturate occupancy so values are equal
          tree.integrateHit(keyAt(x, y, z), fusion, onehot(x == 1 && y == 1 && z == 1 ? 4 : 1));
  const std::size_t before = tree.size();
  tree.prune();
  EXPECT_EQ(tree.size(), before);
  EXPECT_EQ(tree.search(keyAt(1, 1, 1))->belief().best(), ClassId(4));
  EXPECT_EQ(tree.search(keyAt(0, 0, 0))->belief().best(), ClassId(1));

  // Identical payloads do collapse, losslessly, and expand back to the same payload.
  SemanticOcTree same(0.1);
  for (int x = 0; x < 2; ++x)
    for (int y = 0; y < 2; ++y)
      for (int z = 0; z < 2; ++z)
        for (int rep = 0; rep < 10; ++rep) same.integrateHit(keyAt(x, y, z), fusion, onehot(1));
  const auto payload = same.search(keyAt(0, 0, 0))->belief();
  const std::size_t unpruned = same.size();
  same.prune();
  EXPECT_LT(same.size(), unpruned);
  EXPECT_EQ(same.search(keyAt(1, 0, 1))->belief(), payload);
  // Updating one voxel of a pruned block changes only that voxel.
  same.integrateHit(keyAt(1, 0, 1), fusion, onehot(7, 0.99f));
  EXPECT_NE(same.search(keyAt(1, 0, 1))->belief(), payload);
  EXPECT_EQ(same.search(keyAt(0, 1, 0))->belief(), payload);
}

TEST(SemanticOcTree, MissesLowerOccupancyButKeepTheBelief) {
  SemanticOcTree tree(0.1);
  FusionParams fusion;
  tree.integrateHit(keyAt(3, 3, 3), fusion, onehot(9));
  const auto belief = tree.search(keyAt(3, 3, 3))->belief();
  ASSERT_TRUE(tree.isNodeOccupied(tree.search(keyAt(3, 3, 3))));
  for (int i = 0; i < 3; ++i) tree.integrateMiss(keyAt(3, 3, 3));
  EXPECT_FALSE(tree.isNodeOccupied(tree.search(keyAt(3, 3, 3))));
  EXPECT_EQ(tree.search(keyAt(3, 3, 3))->belief(), belief);
}

}  // namespace
}  // namespace semmap

#include "mapstore/semantic_octree.hpp"

#include <cmath>
#include <string>

namespace semmap {

std::istream& SemanticOcTreeNode::readData(std::istream& s) {
  s.read(reinterpret_cast<char*>(&value), sizeof(value));
  s.read(reinterpret_cast<char*>(&belief_.observations), sizeof(belief_.observations));
  s.read(reinterpret_cast<char*>(belief_.deficit.data()), static_cast<std::streamsize>(belief_.deficit.size()));
  return s;
}

std::ostream& SemanticOcTreeNode::writeData(std::ostream& s) const {
  s.write(reinterpret_cast<const char*>(&value), sizeof(value));
  s.write(reinterpret_cast<const char*>(&belief_.observations), sizeof(belief_.observations));
  s.write(reinterpret_cast<const char*>(belief_.deficit.data()), static_cast<std::streamsize>(belief_.deficit.size()));
  return s;
}

SemanticOcTree::SemanticOcTree(double resolution_m) : octomap::OccupancyOcTreeBase<SemanticOcTreeNode>(resolution_m) {
  semantic_octree_member_init_.ensureLinking();
}

bool SemanticOcTree::isNodeCollapsible(const SemanticOcTreeNode* node) const {
  if (!nodeChildExists(node, 0)) return false;
  const SemanticOcTreeNode* first = getNodeChild(node, 0);
  if (nodeHasChildren(first)) return false;
  for (unsigned int i = 1; i < 8; ++i) {
    if (!nodeChildExists(node, i)) return false;
    const SemanticOcTreeNode* child = getNodeChild(node, i);
    if (nodeHasChildren(child) || !(*child == *first)) return false;
  }
  return true;
}

bool SemanticOcTree::pruneNode(SemanticOcTreeNode* node) {
  if (!isNodeCollapsible(node)) return false;
  node->copyData(*getNodeChild(node, 0));
  for (unsigned int i = 0; i < 8; ++i) deleteNodeChild(node, i);
  delete[] node->children;
  node->children = nullptr;
  return true;
}

SemanticOcTreeNode* SemanticOcTree::leafAt(const octomap::OcTreeKey& key) {
  // OctoMap's updateNode may return a pruned ancestor for a clamped voxel; fusing a belief
  // into that would relabel eight voxels at once. Descend to full depth instead, expanding
  // pruned nodes and creating missing children exactly as updateNodeRecurs does.
  bool just_created = false;
  if (!root) {
    root = new SemanticOcTreeNode();
    ++tree_size;
    just_created = true;
  }
  SemanticOcTreeNode* node = root;
  for (unsigned int depth = 0; depth < tree_depth; ++depth) {
    const unsigned int pos = octomap::computeChildIdx(key, static_cast<int>(tree_depth - 1 - depth));
    if (!nodeChildExists(node, pos)) {
      if (!nodeHasChildren(node) && !just_created) {
        expandNode(node);
        just_created = false;
      } else {
        createNodeChild(node, pos);
        just_created = true;
      }
    } else {
      just_created = false;
    }
    node = getNodeChild(node, pos);
  }
  return node;
}

SemanticOcTreeNode* SemanticOcTree::integrateHit(const octomap::OcTreeKey& key, const FusionParams& fusion,
                                                 std::span<const float> posterior) {
  SemanticOcTreeNode* leaf = leafAt(key);
  updateNodeLogOdds(leaf, prob_hit_log);
  fuse(fusion, posterior, leaf->belief());
  return leaf;
}

SemanticOcTreeNode* SemanticOcTree::integrateMiss(const octomap::OcTreeKey& key) {
  SemanticOcTreeNode* leaf = leafAt(key);
  updateNodeLogOdds(leaf, prob_miss_log);
  return leaf;
}

namespace {

constexpr unsigned kMaxLabelledSpanLevels = 4;

bool readNodes(SemanticOcTree& tree, SemanticOcTreeNode* node, unsigned depth, std::istream& s, std::string* why) {
  node->readData(s);
  char children = 0;
  s.read(&children, 1);
  if (!s) return *why = "tree data ends early", false;
  if (!std::isfinite(node->getLogOdds())) return *why = "a node's occupancy is not finite", false;
  // A fused belief is normalised: an observed node has a most probable class (deficit 0).
  if (node->belief().observed() && node->belief().best().isIgnored())
    return *why = "an observed node without a most probable class", false;
  const auto bits = static_cast<unsigned char>(children);
  if (bits != 0 && depth == tree.getTreeDepth()) return *why = "nodes nested deeper than the tree depth", false;
  // Pruning merges identical children; lidar sees surfaces, so a labelled block merges a few
  // levels at most. A labelled leaf spanning more than kMaxLabelledSpanLevels levels (16 voxels
  // a side) is damage, and would make every reader visit billions of voxels.
  if (bits == 0 && node->belief().observed() && depth + kMaxLabelledSpanLevels < tree.getTreeDepth())
    return *why = "a labelled node spans more than 16 voxels a side", false;
  for (unsigned i = 0; i < 8; ++i)
    if (bits & (1u << i))
      if (!readNodes(tree, tree.createNodeChild(node, i), depth + 1, s, why)) return false;
  return true;
}

}  // namespace

bool SemanticOcTree::readDataChecked(std::istream& s, std::string* why) {
  clear();
  root = new SemanticOcTreeNode();
  tree_size = 1;
  size_changed = true;
  if (readNodes(*this, root, 0, s, why)) return true;
  clear();
  return false;
}

SemanticOcTree::StaticMemberInitializer::StaticMemberInitializer() {
  auto* tree = new SemanticOcTree(0.1);
  tree->clearKeyRays();
  octomap::AbstractOcTree::registerTreeType(tree);
}

SemanticOcTree::StaticMemberInitializer SemanticOcTree::semantic_octree_member_init_;

}  // namespace semmap

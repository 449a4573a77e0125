#pragma once
// SemanticOcTree: OctoMap's occupancy octree whose voxels also carry a fused class distribution
// and an observation count (OctoMap's node-extension pattern, as ColorOcTree does it).
//
// Node payload: occupancy log-odds (OctoMap's float) + ClassBelief (mapstore/fusion.hpp),
// 32 bytes a node on x86-64. Only leaves carry meaningful beliefs; inner nodes hold the maximum
// child occupancy after updateInnerOccupancy().
//
// Pruning is lossless: eight children collapse into their parent only when their occupancy
// *and* beliefs are identical, so pruning never merges voxels of different classes and an
// expanded node gives every child exactly the parent's payload back.
//
// Serialisation: the standard OctoMap binary-less ".ot" stream (AbstractOcTree::write/read),
// tree type "SemanticOcTree", registered with OctoMap's factory so that
// octomap::AbstractOcTree::read() returns a SemanticOcTree.
#include <octomap/OcTreeNode.h>
#include <octomap/OccupancyOcTreeBase.h>

#include <istream>
#include <ostream>
#include <string>

#include "mapstore/fusion.hpp"

namespace semmap {

class SemanticOcTree;

class SemanticOcTreeNode : public octomap::OcTreeNode {
 public:
  friend class SemanticOcTree;

  SemanticOcTreeNode() = default;
  SemanticOcTreeNode(const SemanticOcTreeNode& rhs) : octomap::OcTreeNode(rhs), belief_(rhs.belief_) {}
  SemanticOcTreeNode& operator=(const SemanticOcTreeNode&) = delete;

  /// Same occupancy and same belief (class distribution and observation count).
  bool operator==(const SemanticOcTreeNode& rhs) const { return rhs.value == value && rhs.belief_ == belief_; }
  /// Copies the payload (not the children), as OctoMap's expandNode/pruneNode expect.
  void copyData(const SemanticOcTreeNode& from) {
    octomap::OcTreeNode::copyData(from);
    belief_ = from.belief_;
  }

  const ClassBelief& belief() const { return belief_; }
  ClassBelief& belief() { return belief_; }

  /// Payload I/O for .ot streams: log-odds (float32), observations (uint16), 16 deficits.
  std::istream& readData(std::istream& s);
  std::ostream& writeData(std::ostream& s) const;

 private:
  ClassBelief belief_;
};

class SemanticOcTree : public octomap::OccupancyOcTreeBase<SemanticOcTreeNode> {
 public:
  explicit SemanticOcTree(double resolution_m);

  SemanticOcTree* create() const override { return new SemanticOcTree(resolution); }
  std::string getTreeType() const override { return "SemanticOcTree"; }

  /// All eight children exist, are leaves and are equal (occupancy and belief) to each other.
  bool isNodeCollapsible(const SemanticOcTreeNode* node) const override;
  /// Collapses only when isNodeCollapsible(); the parent takes the (common) child payload.
  bool pruneNode(SemanticOcTreeNode* node) override;

  /// Fuses one class observation into the full-depth leaf at `key` and applies an occupancy
  /// hit (log-odds += prob_hit, clamped). Creates the leaf if needed. Does not prune or update
  /// inner nodes (call updateInnerOccupancy() before writing or exporting).
  SemanticOcTreeNode* integrateHit(const octomap::OcTreeKey& key, const FusionParams& fusion,
                                   std::span<const float> posterior);
  /// Applies an occupancy miss (free space seen through the voxel) without touching the belief.
  SemanticOcTreeNode* integrateMiss(const octomap::OcTreeKey& key);
  /// The full-depth leaf at `key`, created (or expanded out of a pruned parent) if needed.
  SemanticOcTreeNode* leafAt(const octomap::OcTreeKey& key);

  /// Reads node data as written by writeData() (OctoMap's format), replacing the tree, but
  /// checked: no node deeper than the tree depth, every log-odds finite, no early end. OctoMap's
  /// own readData() recurses without a depth limit and trusts the values, so a hostile blob
  /// could overflow the stack. Returns false (tree left empty) and says why otherwise.
  bool readDataChecked(std::istream& s, std::string* why);

 private:
  /// Registers the tree type with OctoMap's factory once per process (see ColorOcTree).
  class StaticMemberInitializer {
   public:
    StaticMemberInitializer();
    void ensureLinking() {}
  };
  static StaticMemberInitializer semantic_octree_member_init_;
};

}  // namespace semmap

#pragma once
// One square tile of the map: its SemanticOcTree (tile-local float coordinates), the frame
// watermark it is valid up to, and a per-class voxel index for queries.
//
// Concurrency: a Tile is mutated only by the map's single writer while it holds the map's
// state lock exclusively; readers hold it shared. The index is rebuilt lazily by the first
// reader that needs it after a change (guarded by the tile's own mutex).
#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <mutex>
#include <span>
#include <vector>

#include "mapstore/frame_voxels.hpp"
#include "mapstore/fusion.hpp"
#include "mapstore/kd_tree.hpp"
#include "mapstore/semantic_octree.hpp"
#include "mapstore/voxel_grid.hpp"

namespace semmap {

/// A labelled, occupied voxel as queries see it: 20 bytes. `node` points into the tile's tree
/// and stays valid as long as the index does (any change to the tree drops the index, and
/// changes happen only under the map's exclusive lock, which no reader holds).
struct IndexedVoxel {
  VoxelIndex index;  // global voxel index
  const SemanticOcTreeNode* node = nullptr;
  const ClassBelief& belief() const { return node->belief(); }
  float occupancy() const { return static_cast<float>(node->getOccupancy()); }
};

/// Per leaf class: the tile's labelled voxels whose arg-max is that class, and a KD-tree over
/// their centres (tile-local, float).
struct TileIndex {
  std::vector<std::vector<IndexedVoxel>> voxels;  // [leaf]
  std::vector<KdTree3f> trees;                    // [leaf], same order
  std::size_t memoryBytes() const;
};

class Tile {
 public:
  Tile(std::int64_t id, TileKey key, const VoxelGrid& grid);

  /// Restores the tree from its stored blob (empty blob = empty tree). Throws Error(kCorrupt)
  /// naming `where` when the blob is malformed.
  void restore(std::span<const std::uint8_t> blob, const std::string& where);
  /// Serialised tree (inner occupancy updated, losslessly pruned) for the store.
  std::vector<std::uint8_t> serialise();
  /// Counts of labelled occupied voxels per class node (classCounts), as stored in tiles.stats.
  std::vector<std::uint8_t> statsBlob(const ClassSet& classes) const;
  static std::vector<std::int64_t> parseStats(std::span<const std::uint8_t> blob);

  /// Applies a frame's changes inside this tile: misses on its free voxels (sorted pack
  /// codes, any tile), then one hit + class observation on each of its occupied voxels.
  void apply(const FrameVoxels& frame, std::span<const std::uint64_t> free_voxels, const FusionParams& fusion,
             std::size_t num_classes, std::int64_t seq);

  /// The query index, rebuilt if the tree changed since it was last built.
  std::shared_ptr<const TileIndex> index(std::size_t num_classes) const;
  /// Visits every labelled occupied leaf voxel (global index, node).
  void forEachLabelled(const std::function<void(const VoxelIndex&, const SemanticOcTreeNode&)>& visit) const;
  /// Counts of labelled occupied voxels by the most specific class their belief supports
  /// (specificClass), indexed by class node id (classes.size() entries).
  std::vector<std::int64_t> classCounts(const ClassSet& classes) const;

  std::int64_t id() const { return id_; }
  const TileKey& key() const { return key_; }
  const Eigen::Vector3d& origin() const { return origin_; }
  const SemanticOcTree& tree() const { return *tree_; }
  std::int64_t appliedSeq() const { return applied_seq_; }
  void setAppliedSeq(std::int64_t seq) { applied_seq_ = seq; }
  bool dirty() const { return dirty_; }
  void markClean() { dirty_ = false; }
  std::size_t memoryBytes() const;

 private:
  std::int64_t id_;
  TileKey key_;
  const VoxelGrid& grid_;
  Eigen::Vector3d origin_;
  std::unique_ptr<SemanticOcTree> tree_;
  std::int64_t applied_seq_ = 0;
  bool dirty_ = false;
  mutable std::mutex index_mutex_;
  mutable std::shared_ptr<const TileIndex> index_;  // null when stale
};

}  // namespace semmap

#pragma once
// One square tile of the map as the writer holds it: its SemanticOcTree (tile-local float
// coordinates) and the frame watermark it is valid up to.
//
// Concurrency: a Tile belongs to the map's single writer (or to the one reader that loads it
// to build a snapshot, then drops it). Queries never read a Tile: they read its immutable
// TileSnapshot (tile_snapshot.hpp), which the writer republishes after every frame.
#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <functional>
#include <string>
#include <span>
#include <vector>

#include "mapstore/frame_voxels.hpp"
#include "mapstore/fusion.hpp"
#include "mapstore/semantic_octree.hpp"
#include "mapstore/voxel_grid.hpp"

namespace semmap {

class Tile {
 public:
  Tile(std::int64_t id, TileKey key, const VoxelGrid& grid);

  /// Restores the tree from its stored blob (empty blob = empty tree). Throws Error(kCorrupt)
  /// naming `where` when the blob is malformed.
  void restore(std::span<const std::uint8_t> blob, const std::string& where);
  /// Serialised tree (inner occupancy updated, losslessly pruned) for the store.
  std::vector<std::uint8_t> serialise();
  /// Counts of labelled occupied voxels per class node (classCounts), as stored in tiles.stats.
  std::vector<std::uint8_t> statsBlob(const ClassSet& classes) const { return statsBlob(classCounts(classes)); }
  /// The same from counts already known (a TileSnapshot's, which saves walking the tree).
  static std::vector<std::uint8_t> statsBlob(const std::vector<std::int64_t>& counts);
  static std::vector<std::int64_t> parseStats(std::span<const std::uint8_t> blob);

  /// A voxel the last apply() changed: its global index and its full-depth leaf now. The
  /// pointer stays valid until the tree is next pruned (serialise) or restored.
  struct Change {
    VoxelIndex index;
    const SemanticOcTreeNode* node;
  };

  /// Applies a frame's changes inside this tile: misses on its free voxels (sorted pack
  /// codes, any tile), then one hit + class observation on each of its occupied voxels.
  /// Appends every voxel it changed that carries a class to *changed (when given), each once
  /// (free space that was never labelled is left out: it cannot change what queries see).
  void apply(const FrameVoxels& frame, std::span<const std::uint64_t> free_voxels, const FusionParams& fusion,
             std::size_t num_classes, std::int64_t seq, std::vector<Change>* changed = nullptr);

  /// True when the voxel counts as labelled: observed and occupied.
  bool isLabelled(const SemanticOcTreeNode& node) const;
  /// Visits every labelled occupied leaf voxel (global index, node); pruned blocks voxel by voxel.
  void forEachLabelled(const std::function<void(const VoxelIndex&, const SemanticOcTreeNode&)>& visit) const;
  /// Counts of labelled occupied voxels by the most specific class their belief supports
  /// (specificClass), indexed by class node id (classes.size() entries). Walks the tree.
  std::vector<std::int64_t> classCounts(const ClassSet& classes) const;

  std::int64_t id() const { return id_; }
  const TileKey& key() const { return key_; }
  const VoxelGrid& grid() const { return grid_; }
  const Eigen::Vector3d& origin() const { return origin_; }
  const SemanticOcTree& tree() const { return *tree_; }
  std::int64_t appliedSeq() const { return applied_seq_; }
  void setAppliedSeq(std::int64_t seq) { applied_seq_ = seq; }
  bool dirty() const { return dirty_; }
  void markClean() { dirty_ = false; }
  /// Estimated size of the tree in memory [bytes].
  std::size_t memoryBytes() const;

 private:
  std::int64_t id_;
  TileKey key_;
  const VoxelGrid& grid_;
  Eigen::Vector3d origin_;
  std::unique_ptr<SemanticOcTree> tree_;
  std::int64_t applied_seq_ = 0;
  bool dirty_ = false;
};

}  // namespace semmap

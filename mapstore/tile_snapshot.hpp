#pragma once
// The read-only face of a tile: what queries read while the single writer changes the tile's
// SemanticOcTree (tile.hpp) behind them.
//
// A TileSnapshot holds every labelled, occupied voxel of a tile as a 28-byte record, grouped
// into cubic blocks of kBlockVoxels³ voxels (3.2 m at 0.1 m). Snapshots and blocks are
// immutable once built and shared through shared_ptr: applying a frame makes a new snapshot
// that shares every block the frame did not touch with the previous one and rebuilds only the
// touched blocks, by merging the frame's changed voxels into them. The cost is proportional to
// the frame's voxels plus the touched blocks, not to the tile, and a reader holding the old
// snapshot is never disturbed (copy-on-write). Per-block class masks let a nearest-class query
// skip every block without that class.
//
// Why not keep the tree for queries: readers would have to wait while a frame is applied, the
// tree costs about twice the memory of these records, and a tile's per-class KD-tree would
// have to be rebuilt from scratch after every frame (measured: tens of ms for a busy tile).
#include <Eigen/Geometry>
#include <array>
#include <atomic>
#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include "mapstore/fusion.hpp"
#include "mapstore/tile.hpp"
#include "mapstore/voxel_grid.hpp"
#include "pipeline/class_set.hpp"

namespace semmap {

/// One labelled, occupied voxel (28 bytes).
struct SnapshotVoxel {
  std::uint16_t x = 0, y = 0;       // tile-local voxel index, [0, voxels per tile)
  std::int16_t z = 0;               // global (= tile-local) z index
  std::int16_t log_odds_milli = 0;  // occupancy log-odds × 1000 (OctoMap clamps to a few nats)
  std::uint8_t best = 0;            // arg-max leaf (ClassBelief::best)
  std::uint8_t specific = 0;        // most specific supported class node (specificClass)
  ClassBelief belief;

  /// Sort key within a tile (x, then y, then z).
  std::uint64_t code() const {
    return (std::uint64_t(x) << 32) | (std::uint64_t(y) << 16) | std::uint64_t(std::uint16_t(z + 32768));
  }
  float occupancy() const;
};

/// A voxel whose payload a frame changed: its new record, or `labelled == false` when it is
/// no longer labelled and occupied (free space cleared it).
struct VoxelChange {
  SnapshotVoxel voxel;
  bool labelled = true;
};

inline constexpr int kBlockShift = 5;  // blocks of 32³ voxels
inline constexpr int kBlockVoxels = 1 << kBlockShift;

struct SnapshotBlock {
  std::uint64_t code = 0;           // (bx, by, bz) of the block in the tile, see blockCode()
  std::uint16_t leaf_mask = 0;      // bit c set: some voxel's best leaf is c
  std::vector<SnapshotVoxel> voxels;  // sorted by code(), never empty
  /// x_begin[i]: the first voxel whose x within the block (x mod 32) is ≥ i, so voxels of one
  /// x slice are [x_begin[i], x_begin[i + 1]) — a nearest query starts its sweep there without
  /// a binary search (whose probes are cache misses in a cold block).
  std::array<std::uint16_t, kBlockVoxels + 1> x_begin{};

  std::size_t memoryBytes() const { return sizeof(SnapshotBlock) + voxels.capacity() * sizeof(SnapshotVoxel); }
};

/// The block a voxel belongs to.
inline std::uint64_t blockCode(const SnapshotVoxel& v) {
  return (std::uint64_t(v.x >> kBlockShift) << 32) | (std::uint64_t(v.y >> kBlockShift) << 16) |
         std::uint64_t(std::uint16_t(v.z + 32768) >> kBlockShift);
}

/// Where a block is and what it holds, packed for scanning all of a tile's blocks per query
/// (16 bytes, contiguous: no pointer chase to skip a block).
struct BlockRef {
  float min_local_m[3];     // block's lower corner relative to the tile origin [m]
  std::uint16_t leaf_mask;  // SnapshotBlock::leaf_mask
  std::uint16_t pad = 0;
};

class TileSnapshot {
 public:
  /// Every labelled voxel of the tile's tree (walks the whole tree: a tile's first snapshot).
  static std::shared_ptr<const TileSnapshot> fromTile(const Tile& tile, const ClassSet& classes);
  /// The record of a changed voxel of `tile` (labelled or not, from Tile::isLabelled).
  static VoxelChange changeOf(const Tile& tile, const Tile::Change& change, const ClassSet& classes);
  /// This snapshot with `changes` merged in (any order, each voxel at most once); untouched
  /// blocks are shared with this one.
  std::shared_ptr<const TileSnapshot> patched(std::vector<VoxelChange> changes, const ClassSet& classes) const;

  TileSnapshot(TileKey key, const VoxelGrid& grid) : key_(key), grid_(&grid), origin_(grid.tileOrigin(key)) {}

  const TileKey& key() const { return key_; }
  const Eigen::Vector3d& origin() const { return origin_; }
  /// Blocks sorted by code; shared with other snapshots of the same tile.
  const std::vector<std::shared_ptr<const SnapshotBlock>>& blocks() const { return blocks_; }
  /// blocks()[i]'s position and class mask, same order.
  const std::vector<BlockRef>& blockRefs() const { return refs_; }
  /// Edge of a block [m].
  double blockSide_m() const { return grid_->resolution_m() * kBlockVoxels; }
  /// Labelled voxels by their specificClass node (classes.size() entries).
  const std::vector<std::int64_t>& classCounts() const { return class_counts_; }
  std::size_t voxelCount() const { return voxels_; }
  /// Memory of this snapshot's blocks [bytes] (blocks shared with an older snapshot counted
  /// here too: the older one is freed when its last reader lets go).
  std::size_t memoryBytes() const { return bytes_; }

  /// ENU box of a block (all of its voxel cells).
  Eigen::AlignedBox3d blockBox(const SnapshotBlock& b) const;
  VoxelIndex globalIndex(const SnapshotVoxel& v) const;
  Eigen::Vector3d centre(const SnapshotVoxel& v) const { return grid_->centre(globalIndex(v)); }
  /// The record at a global voxel index of this tile, or null.
  const SnapshotVoxel* find(const VoxelIndex& g) const;

  /// LRU bookkeeping for the map's memory budget (readers only touch an atomic).
  void touch(std::uint64_t tick) const { last_used_.store(tick, std::memory_order_relaxed); }
  std::uint64_t lastUsed() const { return last_used_.load(std::memory_order_relaxed); }

 private:
  TileKey key_;
  const VoxelGrid* grid_;
  Eigen::Vector3d origin_;
  std::vector<std::shared_ptr<const SnapshotBlock>> blocks_;
  std::vector<BlockRef> refs_;
  std::vector<std::int64_t> class_counts_;
  std::size_t voxels_ = 0;
  std::size_t bytes_ = 0;
  mutable std::atomic<std::uint64_t> last_used_{0};

  void finish(std::size_t num_class_nodes);
};

}  // namespace semmap

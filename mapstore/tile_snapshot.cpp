#include "mapstore/tile_snapshot.hpp"

#include <algorithm>
#include <cmath>

namespace semmap {
namespace {

std::int16_t milli(float log_odds) {
  return static_cast<std::int16_t>(std::clamp(std::lround(double(log_odds) * 1000.0), -32767L, 32767L));
}

SnapshotVoxel recordOf(const Tile& tile, const VoxelIndex& g, const SemanticOcTreeNode& node, const ClassSet& classes,
                       int voxels_per_tile) {
  SnapshotVoxel v;
  v.x = static_cast<std::uint16_t>(g.x() - tile.key().tx * voxels_per_tile);
  v.y = static_cast<std::uint16_t>(g.y() - tile.key().ty * voxels_per_tile);
  v.z = static_cast<std::int16_t>(g.z());
  v.log_odds_milli = milli(node.getLogOdds());
  v.belief = node.belief();
  v.best = v.belief.best().value;
  v.specific = specificClass(v.belief, classes).value;
  return v;
}

struct Keyed {
  std::uint64_t block, code;
  bool operator<(const Keyed& o) const { return block < o.block || (block == o.block && code < o.code); }
};

/// A block holding exactly `voxels` (sorted by code, not empty): one allocation of the exact
/// size, and one pass for the class mask and the x slice index.
std::shared_ptr<const SnapshotBlock> makeBlock(std::uint64_t code, std::span<const SnapshotVoxel> voxels) {
  auto b = std::make_shared<SnapshotBlock>();
  b->code = code;
  b->voxels.assign(voxels.begin(), voxels.end());
  // At most 32³ = 32768 voxels a block: every offset fits in 16 bits. Voxels are sorted by x
  // first, so slice x starts at the first voxel whose x within the block is ≥ x.
  std::size_t next = 0;  // the next x_begin entry to fill
  for (std::size_t k = 0; k < voxels.size(); ++k) {
    const SnapshotVoxel& v = voxels[k];
    b->leaf_mask = static_cast<std::uint16_t>(b->leaf_mask | (1u << v.best));
    const auto x = static_cast<std::size_t>(v.x & (kBlockVoxels - 1));
    while (next <= x) b->x_begin[next++] = static_cast<std::uint16_t>(k);
  }
  while (next < b->x_begin.size()) b->x_begin[next++] = static_cast<std::uint16_t>(voxels.size());
  return b;
}

/// The changes in snapshot order (block, then voxel code), through an index sorted on one
/// integer key: (block code, voxel within the block) packed into 58 bits.
std::vector<VoxelChange> sortedByBlock(std::vector<VoxelChange> changes) {
  struct Order {
    std::uint64_t key;
    std::uint32_t at;
  };
  std::vector<Order> order(changes.size());
  constexpr std::uint64_t kLocalMask = kBlockVoxels - 1;
  for (std::size_t i = 0; i < changes.size(); ++i) {
    const SnapshotVoxel& v = changes[i].voxel;
    const std::uint64_t local = ((std::uint64_t(v.x) & kLocalMask) << (2 * kBlockShift)) |
                                ((std::uint64_t(v.y) & kLocalMask) << kBlockShift) |
                                (std::uint64_t(std::uint16_t(v.z + 32768)) & kLocalMask);
    order[i] = {(blockCode(v) << (3 * kBlockShift)) | local, static_cast<std::uint32_t>(i)};
  }
  std::sort(order.begin(), order.end(), [](const Order& a, const Order& b) { return a.key < b.key; });
  std::vector<VoxelChange> sorted;
  sorted.reserve(changes.size());
  for (const Order& o : order) sorted.push_back(changes[o.at]);
  return sorted;
}

void count(const SnapshotBlock& b, std::vector<std::int64_t>& counts, std::int64_t sign) {
  for (const auto& v : b.voxels)
    if (v.specific < counts.size()) counts[v.specific] += sign;
}

}  // namespace

float SnapshotVoxel::occupancy() const {
  return static_cast<float>(1.0 / (1.0 + std::exp(-double(log_odds_milli) / 1000.0)));
}

VoxelIndex TileSnapshot::globalIndex(const SnapshotVoxel& v) const {
  const int n = grid_->voxelsPerTile();
  return {key_.tx * n + int(v.x), key_.ty * n + int(v.y), int(v.z)};
}

Eigen::AlignedBox3d TileSnapshot::blockBox(const SnapshotBlock& b) const {
  const double r = grid_->resolution_m(), side = r * kBlockVoxels;
  const auto bx = double(b.code >> 32), by = double((b.code >> 16) & 0xFFFF), bz = double(b.code & 0xFFFF);
  const Eigen::Vector3d lo = origin_ + Eigen::Vector3d(bx * side, by * side, bz * side - 32768.0 * r);
  return Eigen::AlignedBox3d(lo, lo + Eigen::Vector3d::Constant(side));
}

const SnapshotVoxel* TileSnapshot::find(const VoxelIndex& g) const {
  const int n = grid_->voxelsPerTile();
  const int lx = g.x() - key_.tx * n, ly = g.y() - key_.ty * n;
  if (lx < 0 || ly < 0 || lx >= n || ly >= n || g.z() < -32767 || g.z() > 32767) return nullptr;
  SnapshotVoxel probe;
  probe.x = static_cast<std::uint16_t>(lx);
  probe.y = static_cast<std::uint16_t>(ly);
  probe.z = static_cast<std::int16_t>(g.z());
  const std::uint64_t block = blockCode(probe), code = probe.code();
  auto b = std::lower_bound(blocks_.begin(), blocks_.end(), block, [](const auto& p, std::uint64_t c) { return p->code < c; });
  if (b == blocks_.end() || (*b)->code != block) return nullptr;
  const auto& vs = (*b)->voxels;
  auto v = std::lower_bound(vs.begin(), vs.end(), code, [](const SnapshotVoxel& x, std::uint64_t c) { return x.code() < c; });
  return v != vs.end() && v->code() == code ? &*v : nullptr;
}

std::shared_ptr<const TileSnapshot> TileSnapshot::fromTile(const Tile& tile, const ClassSet& classes) {
  auto s = std::make_shared<TileSnapshot>(tile.key(), tile.grid());
  const int n = tile.grid().voxelsPerTile();
  std::vector<std::pair<Keyed, SnapshotVoxel>> all;
  tile.forEachLabelled([&](const VoxelIndex& g, const SemanticOcTreeNode& node) {
    const SnapshotVoxel v = recordOf(tile, g, node, classes, n);
    all.push_back({{blockCode(v), v.code()}, v});
  });
  std::sort(all.begin(), all.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  s->class_counts_.assign(classes.size(), 0);
  for (std::size_t i = 0; i < all.size();) {
    std::size_t j = i;
    std::vector<SnapshotVoxel> voxels;
    while (j < all.size() && all[j].first.block == all[i].first.block) voxels.push_back(all[j++].second);
    s->blocks_.push_back(makeBlock(all[i].first.block, voxels));
    count(*s->blocks_.back(), s->class_counts_, +1);
    i = j;
  }
  s->finish(classes.size());
  return s;
}

VoxelChange TileSnapshot::changeOf(const Tile& tile, const Tile::Change& change, const ClassSet& classes) {
  return {recordOf(tile, change.index, *change.node, classes, tile.grid().voxelsPerTile()), tile.isLabelled(*change.node)};
}

std::shared_ptr<const TileSnapshot> TileSnapshot::patched(std::vector<VoxelChange> changes, const ClassSet& classes) const {
  auto s = std::make_shared<TileSnapshot>(key_, *grid_);
  s->class_counts_ = class_counts_;
  s->class_counts_.resize(classes.size(), 0);
  changes = sortedByBlock(std::move(changes));
  s->blocks_.reserve(blocks_.size() + 16);
  auto& counts = s->class_counts_;
  const auto count_one = [&](const SnapshotVoxel& v, std::int64_t sign) {
    if (v.specific < counts.size()) counts[v.specific] += sign;
  };
  // One scratch buffer for every merged block: each block is then allocated once, at its size.
  std::vector<SnapshotVoxel> merged;
  auto old = blocks_.begin();
  for (std::size_t i = 0; i < changes.size();) {
    const std::uint64_t block = blockCode(changes[i].voxel);
    std::size_t j = i;
    while (j < changes.size() && blockCode(changes[j].voxel) == block) ++j;
    // Untouched blocks before this one are shared as they are.
    while (old != blocks_.end() && (*old)->code < block) s->blocks_.push_back(*old++);
    const SnapshotBlock* before = (old != blocks_.end() && (*old)->code == block) ? (old++)->get() : nullptr;
    // Merge the block's sorted voxels with its sorted changes: the voxels between two changes
    // are copied as one run (a frame changes a small part of most blocks it touches), and the
    // class counts move by the voxels replaced, removed and added only.
    merged.clear();
    const SnapshotVoxel* k = before ? before->voxels.data() : nullptr;
    const SnapshotVoxel* const end = before ? k + before->voxels.size() : nullptr;
    for (std::size_t c = i; c < j; ++c) {
      const SnapshotVoxel& change = changes[c].voxel;
      const std::uint64_t code = change.code();
      // A forward scan, not a binary search: the block is cold in cache, the scan streams it
      // (and the copy then reads it from cache) where a search's probes would each miss.
      const SnapshotVoxel* run_end = k;
      while (run_end != end && run_end->code() < code) ++run_end;
      merged.insert(merged.end(), k, run_end);
      k = run_end;
      if (k != end && k->code() == code) count_one(*k++, -1);  // replaced or removed
      if (changes[c].labelled) {
        merged.push_back(change);
        count_one(change, +1);
      }
    }
    merged.insert(merged.end(), k, end);
    if (!merged.empty()) s->blocks_.push_back(makeBlock(block, merged));
    i = j;
  }
  while (old != blocks_.end()) s->blocks_.push_back(*old++);
  s->finish(classes.size());
  return s;
}

void TileSnapshot::finish(std::size_t num_class_nodes) {
  class_counts_.resize(num_class_nodes, 0);
  voxels_ = 0;
  refs_.clear();
  refs_.reserve(blocks_.size());
  for (const auto& b : blocks_) {
    voxels_ += b->voxels.size();
    const Eigen::Vector3d lo = blockBox(*b).min() - origin_;
    refs_.push_back({{float(lo.x()), float(lo.y()), float(lo.z())}, b->leaf_mask});
  }
  bytes_ = sizeof(TileSnapshot) + blocks_.capacity() * sizeof(blocks_[0]) + refs_.capacity() * sizeof(BlockRef);
  for (const auto& b : blocks_) bytes_ += b->memoryBytes() + 16;  // + shared_ptr control block
}

}  // namespace semmap

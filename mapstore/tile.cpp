#include "mapstore/tile.hpp"

#include <algorithm>
#include <cstring>
#include <sstream>

#include "pipeline/error.hpp"

namespace semmap {
namespace {

constexpr std::uint32_t kTreeMagic = 0x42544d53;  // "SMTB"
// Version 2: payload is OctoMap's node data only (writeData). Version 1 blobs held a whole .ot
// stream; store schema 2 discards them (tiles rebuild from their frames).
constexpr std::uint32_t kTreeVersion = 2;

std::uint64_t fnv1a(std::span<const std::uint8_t> bytes) {
  std::uint64_t h = 1469598103934665603ull;
  for (std::uint8_t b : bytes) {
    h ^= b;
    h *= 1099511628211ull;
  }
  return h;
}

/// The [first, last) range of sorted pack codes whose x index lies in [x0, x1): x is the
/// most significant field, so a tile's columns are one contiguous run of codes.
template <typename It, typename Code>
std::pair<It, It> xRange(It begin, It end, int x0, int x1, Code code_of) {
  const std::uint64_t lo = VoxelGrid::pack({x0, -(1 << 23), -(1 << 15)});
  const std::uint64_t hi = VoxelGrid::pack({x1, -(1 << 23), -(1 << 15)});
  auto first = std::lower_bound(begin, end, lo, [&](const auto& e, std::uint64_t v) { return code_of(e) < v; });
  auto last = std::lower_bound(first, end, hi, [&](const auto& e, std::uint64_t v) { return code_of(e) < v; });
  return {first, last};
}

}  // namespace

Tile::Tile(std::int64_t id, TileKey key, const VoxelGrid& grid)
    : id_(id), key_(key), grid_(grid), origin_(grid.tileOrigin(key)),
      tree_(std::make_unique<SemanticOcTree>(grid.resolution_m())) {}

void Tile::restore(std::span<const std::uint8_t> blob, const std::string& where) {
  tree_ = std::make_unique<SemanticOcTree>(grid_.resolution_m());
  if (blob.empty()) return;
  constexpr std::size_t kHeader = 4 + 4 + 8 + 8;
  std::uint32_t magic = 0, version = 0;
  std::uint64_t length = 0, hash = 0;
  if (blob.size() >= kHeader) {
    std::memcpy(&magic, blob.data(), 4);
    std::memcpy(&version, blob.data() + 4, 4);
    std::memcpy(&length, blob.data() + 8, 8);
    std::memcpy(&hash, blob.data() + 16, 8);
  }
  if (blob.size() < kHeader || magic != kTreeMagic) throw Error(ErrorKind::kCorrupt, where, "not a semmap tile tree");
  if (version != kTreeVersion) throw Error(ErrorKind::kUnsupported, where, "tile tree version " + std::to_string(version));
  const auto payload = blob.subspan(kHeader);
  if (payload.size() != length || fnv1a(payload) != hash)
    throw Error(ErrorKind::kCorrupt, where, "tile tree truncated or damaged (length / checksum mismatch)");
  if (payload.empty()) return;  // an empty tree
  // Node data only (OctoMap's readData): the header's checks are ours, and OctoMap's own .ot
  // reader would print to stderr.
  std::istringstream in(std::string(reinterpret_cast<const char*>(payload.data()), payload.size()));
  std::string why;
  if (!tree_->readDataChecked(in, &why)) throw Error(ErrorKind::kCorrupt, where, "tile tree: " + why);
  if (in.peek() != std::char_traits<char>::eof()) throw Error(ErrorKind::kCorrupt, where, "tile tree: bytes after the tree");
}

std::vector<std::uint8_t> Tile::serialise() {
  tree_->updateInnerOccupancy();
  tree_->prune();
  std::ostringstream out;
  tree_->writeData(out);
  const std::string payload = out.str();
  const auto* p = reinterpret_cast<const std::uint8_t*>(payload.data());
  const std::uint64_t length = payload.size(), hash = fnv1a({p, payload.size()});
  std::vector<std::uint8_t> blob(24 + payload.size());
  std::memcpy(blob.data(), &kTreeMagic, 4);
  std::memcpy(blob.data() + 4, &kTreeVersion, 4);
  std::memcpy(blob.data() + 8, &length, 8);
  std::memcpy(blob.data() + 16, &hash, 8);
  std::memcpy(blob.data() + 24, p, payload.size());
  return blob;
}

void Tile::apply(const FrameVoxels& frame, std::span<const std::uint64_t> free_voxels, const FusionParams& fusion,
                 std::size_t num_classes, std::int64_t seq, std::vector<Change>* changed) {
  const int n = grid_.voxelsPerTile();
  const int x0 = key_.tx * n, x1 = x0 + n;
  const int y0 = key_.ty * n, y1 = y0 + n;
  auto [fb, fe] = xRange(free_voxels.begin(), free_voxels.end(), x0, x1, [](std::uint64_t c) { return c; });
  for (auto it = fb; it != fe; ++it) {
    const VoxelIndex g = VoxelGrid::unpack(*it);
    if (g.y() < y0 || g.y() >= y1) continue;
    const SemanticOcTreeNode* node = tree_->integrateMiss(grid_.localKey(g, key_));
    // A miss never labels a voxel: only voxels that carry a class can change what queries see.
    if (changed && node->belief().observed()) changed->push_back({g, node});
  }
  auto [vb, ve] = xRange(frame.voxels.begin(), frame.voxels.end(), x0, x1,
                         [](const VoxelObservation& v) { return VoxelGrid::pack(v.index); });
  std::array<float, kMaxMapClasses> posterior{};
  const std::span<float> post(posterior.data(), num_classes);
  for (auto it = vb; it != ve; ++it) {
    if (it->index.y() < y0 || it->index.y() >= y1) continue;
    it->posterior(post);
    const SemanticOcTreeNode* node = tree_->integrateHit(grid_.localKey(it->index, key_), fusion, post);
    if (changed) changed->push_back({it->index, node});
  }
  applied_seq_ = std::max(applied_seq_, seq);
  dirty_ = true;
}

bool Tile::isLabelled(const SemanticOcTreeNode& node) const {
  return node.belief().observed() && tree_->isNodeOccupied(node);
}

void Tile::forEachLabelled(const std::function<void(const VoxelIndex&, const SemanticOcTreeNode&)>& visit) const {
  const unsigned max_depth = tree_->getTreeDepth();
  for (auto it = tree_->begin_leafs(), end = tree_->end_leafs(); it != end; ++it) {
    const SemanticOcTreeNode& node = *it;
    if (!isLabelled(node)) continue;
    if (it.getDepth() == max_depth) {
      visit(grid_.globalIndex(it.getKey(), key_), node);
      continue;
    }
    // A losslessly pruned block: every voxel inside carries the same payload.
    const octomap::OcTreeKey k0 = it.getIndexKey();
    const int side = 1 << (max_depth - it.getDepth());
    for (int i = 0; i < side; ++i)
      for (int j = 0; j < side; ++j)
        for (int l = 0; l < side; ++l) {
          const octomap::OcTreeKey k(static_cast<octomap::key_type>(k0[0] + i), static_cast<octomap::key_type>(k0[1] + j),
                                     static_cast<octomap::key_type>(k0[2] + l));
          visit(grid_.globalIndex(k, key_), node);
        }
  }
}

std::vector<std::int64_t> Tile::classCounts(const ClassSet& classes) const {
  std::vector<std::int64_t> counts(classes.size(), 0);
  forEachLabelled([&](const VoxelIndex&, const SemanticOcTreeNode& node) { ++counts[specificClass(node.belief(), classes).value]; });
  return counts;
}

std::vector<std::uint8_t> Tile::statsBlob(const std::vector<std::int64_t>& counts) {
  std::vector<std::uint8_t> out(counts.size() * 8);
  std::memcpy(out.data(), counts.data(), out.size());
  return out;
}

std::vector<std::int64_t> Tile::parseStats(std::span<const std::uint8_t> blob) {
  std::vector<std::int64_t> counts(blob.size() / 8);
  if (!counts.empty()) std::memcpy(counts.data(), blob.data(), counts.size() * 8);
  return counts;
}

std::size_t Tile::memoryBytes() const {
  // Per node: the node and its malloc header (48 B) plus, for the ~1 in 4 nodes that are inner
  // nodes of a surface-like tree, an 8-pointer child array and its header (80 B): ~74 B a node,
  // as measured against glibc's heap counters on a 1 km drive (bench/mapstore_bench.cpp).
  // The exact memoryUsage() walks the tree and is too slow to call after every frame.
  constexpr std::size_t kBytesPerNode = 74;
  return sizeof(Tile) + tree_->size() * kBytesPerNode;
}

}  // namespace semmap

#pragma once
// The map's global voxel lattice and its cut into square tiles.
//
// A voxel is addressed by its integer global index g = floor(p_enu / resolution) (ENU metres,
// computed in double). Tiles are tile_size_m squares in x/y (unbounded in z): tile (tx, ty)
// covers g.x in [tx·n, (tx+1)·n) with n = tile_size_m / resolution. Each tile's SemanticOcTree
// works in float coordinates relative to the tile origin (tx·tile_size_m, ty·tile_size_m, 0),
// so a map tens of kilometres across keeps sub-millimetre voxel centres; its OctoMap keys are
// the local indices + 32768, computed from integers (never through float coordinates).
#include <Eigen/Core>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>
// OcTreeKey.h uses uint16_t, size_t and std::vector without including them.
#include <octomap/OcTreeKey.h>

namespace semmap {

struct TileKey {
  std::int32_t tx = 0, ty = 0;
  bool operator==(const TileKey&) const = default;
  auto operator<=>(const TileKey&) const = default;
};

struct TileKeyHash {
  std::size_t operator()(const TileKey& k) const {
    return std::hash<std::uint64_t>()((static_cast<std::uint64_t>(static_cast<std::uint32_t>(k.tx)) << 32) |
                                      static_cast<std::uint32_t>(k.ty));
  }
};

using VoxelIndex = Eigen::Vector3i;

class VoxelGrid {
 public:
  /// Global x/y indices must stay within ±2^23 (±838 km at 0.1 m); z within ±32767 voxels
  /// (the OctoMap tree's half-extent at full depth).
  static constexpr std::int64_t kMaxXY = (1 << 23) - 1;
  static constexpr std::int64_t kMaxZ = 32767;

  /// Throws Error(kInvalidArgument) unless resolution_m in [0.005, 10] and tile_size_m is a
  /// whole multiple of it with at most 32768 voxels a side.
  VoxelGrid(double resolution_m, double tile_size_m);

  double resolution_m() const { return resolution_m_; }
  double tile_size_m() const { return tile_size_m_; }
  int voxelsPerTile() const { return voxels_per_tile_; }

  /// False when p is not finite or falls outside the addressable lattice.
  bool indexOf(const Eigen::Vector3d& p_enu, VoxelIndex* g) const;
  Eigen::Vector3d centre(const VoxelIndex& g) const { return (g.cast<double>().array() + 0.5).matrix() * resolution_m_; }

  TileKey tileOf(const VoxelIndex& g) const { return {floorDiv(g.x()), floorDiv(g.y())}; }
  Eigen::Vector3d tileOrigin(const TileKey& t) const {
    return {t.tx * tile_size_m_, t.ty * tile_size_m_, 0.0};
  }
  octomap::OcTreeKey localKey(const VoxelIndex& g, const TileKey& t) const {
    return octomap::OcTreeKey(static_cast<octomap::key_type>(g.x() - t.tx * voxels_per_tile_ + 32768),
                              static_cast<octomap::key_type>(g.y() - t.ty * voxels_per_tile_ + 32768),
                              static_cast<octomap::key_type>(g.z() + 32768));
  }
  VoxelIndex globalIndex(const octomap::OcTreeKey& k, const TileKey& t) const {
    return {int(k[0]) - 32768 + t.tx * voxels_per_tile_, int(k[1]) - 32768 + t.ty * voxels_per_tile_,
            int(k[2]) - 32768};
  }

  /// A 64-bit code of a global index (24 + 24 + 16 bits) for hashing and sorting.
  static std::uint64_t pack(const VoxelIndex& g) {
    return (static_cast<std::uint64_t>(g.x() + (1 << 23)) << 40) | (static_cast<std::uint64_t>(g.y() + (1 << 23)) << 16) |
           static_cast<std::uint64_t>(g.z() + (1 << 15));
  }
  static VoxelIndex unpack(std::uint64_t code) {
    return {static_cast<int>(code >> 40) - (1 << 23), static_cast<int>((code >> 16) & 0xFFFFFF) - (1 << 23),
            static_cast<int>(code & 0xFFFF) - (1 << 15)};
  }

 private:
  double resolution_m_;
  double tile_size_m_;
  int voxels_per_tile_;
  std::int32_t floorDiv(std::int32_t v) const {
    return v >= 0 ? v / voxels_per_tile_ : -((-v + voxels_per_tile_ - 1) / voxels_per_tile_);
  }
};

}  // namespace semmap

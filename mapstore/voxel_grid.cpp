#include "mapstore/voxel_grid.hpp"

#include "pipeline/error.hpp"

namespace semmap {

VoxelGrid::VoxelGrid(double resolution_m, double tile_size_m)
    : resolution_m_(resolution_m), tile_size_m_(tile_size_m), voxels_per_tile_(0) {
  if (!(resolution_m >= 0.005 && resolution_m <= 10.0))
    throw Error(ErrorKind::kInvalidArgument, "resolution_m", "must be in [0.005, 10] m");
  const double n = tile_size_m / resolution_m;
  if (!(std::isfinite(n) && n >= 1.0 && n <= 32768.0 && std::abs(n - std::round(n)) < 1e-6))
    throw Error(ErrorKind::kInvalidArgument, "tile_size_m",
                "must be a whole multiple of resolution_m with at most 32768 voxels a side");
  voxels_per_tile_ = static_cast<int>(std::round(n));
}

bool VoxelGrid::indexOf(const Eigen::Vector3d& p_enu, VoxelIndex* g) const {
  if (!p_enu.allFinite()) return false;
  const Eigen::Vector3d f = (p_enu / resolution_m_).array().floor();
  if (std::abs(f.x()) > kMaxXY || std::abs(f.y()) > kMaxXY || f.z() > kMaxZ || f.z() < -kMaxZ) return false;
  *g = f.cast<int>();
  return true;
}

}  // namespace semmap

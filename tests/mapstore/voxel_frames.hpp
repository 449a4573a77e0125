#pragma once
// FrameVoxels built by hand for tile tests: one confident observation per voxel.
#include <algorithm>
#include <utility>
#include <vector>

#include "mapstore/frame_voxels.hpp"

namespace semmap::test {

/// One observation per (voxel, leaf class) pair, 90 % on the class, sorted as the store sorts.
inline FrameVoxels frameOf(std::vector<std::pair<VoxelIndex, int>> voxels) {
  std::sort(voxels.begin(), voxels.end(),
            [](const auto& a, const auto& b) { return VoxelGrid::pack(a.first) < VoxelGrid::pack(b.first); });
  FrameVoxels f;
  for (const auto& [g, cls] : voxels) {
    VoxelObservation v;
    v.index = g;
    v.points = 1;
    v.cls[0] = static_cast<std::uint8_t>(cls);
    v.prob[0] = 230;
    f.voxels.push_back(v);
  }
  return f;
}

/// The same class for every voxel.
inline FrameVoxels frameOf(const std::vector<VoxelIndex>& voxels, int cls) {
  std::vector<std::pair<VoxelIndex, int>> v;
  for (const auto& g : voxels) v.emplace_back(g, cls);
  return frameOf(std::move(v));
}

}  // namespace semmap::test

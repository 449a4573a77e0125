#pragma once
// One frame as the map store keeps it: the labelled scan reduced to per-voxel observations in
// map ENU, plus the sensor origin for free-space ray casting.
//
// Why voxels and not points: points of one scan inside one voxel are one piece of evidence, not
// many (their class posteriors are averaged into one observation), the store keeps ~13 bytes
// per voxel instead of ~30 per point, and the same record replays bit-identically into a tile
// when the map is rebuilt (removeRun, lazy tile load after a crash). The live integration path
// integrates the *decoded* record, so replay and live updates can never disagree.
#include <Eigen/Geometry>
#include <cstdint>
#include <functional>
#include <span>
#include <string>
#include <vector>

#include "mapstore/voxel_grid.hpp"
#include "pipeline/labelled_scan.hpp"

namespace semmap {

/// One frame's observation of one voxel: the mean posterior of its points, kept as the three
/// most probable leaves (1/255 steps); the rest of the mass is spread evenly over the others.
struct VoxelObservation {
  VoxelIndex index = VoxelIndex::Zero();
  std::uint8_t points = 0;  // points that fell in the voxel (saturates at 255)
  std::uint8_t cls[3] = {255, 255, 255};
  std::uint8_t prob[3] = {0, 0, 0};

  /// Expands into a full posterior over `out.size()` leaves (sums to 1).
  void posterior(std::span<float> out) const;
};

struct FrameVoxels {
  Eigen::Vector3d sensor_enu = Eigen::Vector3d::Zero();  // lidar origin in map ENU [m]
  bool ray_cast = false;                                  // free space was (and is replayed) cast
  float max_range_m = 0;                                  // rays are not cast beyond this
  std::vector<VoxelObservation> voxels;                   // sorted by VoxelGrid::pack(index)
  std::size_t points_used = 0;                            // not stored: for the caller's statistics
};

/// The longest ray a frame may cast [m] (free space is cleared along it): far beyond any lidar.
inline constexpr double kMaxRayRangeM = 1000.0;

struct AggregateOptions {
  double min_range_m = 0.5;   // returns closer than this are the vehicle itself
  double max_range_m = 60.0;  // returns further than this are dropped
  bool ray_cast = false;
};

/// Groups the scan's points by voxel of `grid` (in map ENU through T_map_lidar), averaging
/// their posteriors. Points that are not finite, out of range, outside the lattice or whose
/// posterior row is not finite are skipped. Throws Error(kInvalidArgument) when the scan's
/// arrays disagree in size or its posterior does not have `num_classes` columns.
FrameVoxels aggregateScan(const LabelledScan& scan, const Eigen::Isometry3d& T_map_lidar, const VoxelGrid& grid,
                          std::size_t num_classes, const AggregateOptions& options);

/// Compact binary form (little-endian, versioned). decode() validates everything and throws
/// Error(kCorrupt, where) on a malformed blob.
std::vector<std::uint8_t> encode(const FrameVoxels& frame);
FrameVoxels decode(std::span<const std::uint8_t> blob, const std::string& where);

/// Voxels that the frame's rays pass through before their endpoints (3-D DDA from the sensor
/// to each voxel centre), minus the frame's occupied voxels: VoxelGrid::pack codes, sorted,
/// unique. Empty unless frame.ray_cast.
std::vector<std::uint64_t> freeVoxels(const FrameVoxels& frame, double resolution_m);

/// The tiles the frame changes (endpoints and free space), with the ENU bounds of the voxels
/// it changes in each tile, sorted by key.
struct TileTouch {
  TileKey key;
  Eigen::AlignedBox3d bounds_enu;
};
std::vector<TileTouch> touchedTiles(const FrameVoxels& frame, std::span<const std::uint64_t> free_voxels,
                                    const VoxelGrid& grid);

}  // namespace semmap

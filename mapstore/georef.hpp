#pragma once
// Georeferencing of a map: the world frame is local ENU (east, north, up) [m] at a geodetic
// origin, converted with GeographicLib (WGS84 ellipsoid, ellipsoidal heights).
#include <Eigen/Geometry>
#include <memory>

#include "pipeline/frame.hpp"
#include "pipeline/geo.hpp"

namespace semmap {

class GeoFrame {
 public:
  /// Throws Error(kInvalidArgument, "origin") when the origin is not a valid WGS84 position.
  explicit GeoFrame(const GeoPoint& origin);
  ~GeoFrame();
  GeoFrame(const GeoFrame&) = delete;
  GeoFrame& operator=(const GeoFrame&) = delete;

  const GeoPoint& origin() const { return origin_; }
  Eigen::Vector3d toEnu(const GeoPoint& p) const;
  GeoPoint toWgs84(const Eigen::Vector3d& enu) const;

  /// The rigid transform from the ENU frame at `other_origin` into this frame's ENU. Exact:
  /// both are rigid frames of ECEF, so T_this_other = T_ecef_this⁻¹ · T_ecef_other.
  Eigen::Isometry3d T_this_other(const GeoPoint& other_origin) const;

  /// The pose of the lidar in this map's ENU frame: `pose.T_world_lidar` as is when the pose
  /// has no ENU origin (already map-local) or the same origin, else converted through ECEF.
  Eigen::Isometry3d T_map_lidar(const Pose& pose) const;

 private:
  struct Impl;
  GeoPoint origin_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace semmap

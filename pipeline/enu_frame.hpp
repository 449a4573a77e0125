#pragma once
// The world frame of georeferenced data: local ENU (east, north, up) [m] at a geodetic origin,
// converted with GeographicLib (WGS84 ellipsoid, ellipsoidal heights). The one conversion
// between WGS84 and ENU: GPS/INS drivers, the map, the daemon and the API all use it, so the
// same origin gives the same metres everywhere.
#include <Eigen/Geometry>
#include <memory>

#include "pipeline/frame.hpp"
#include "pipeline/geo.hpp"

namespace semmap {

class EnuFrame {
 public:
  /// Throws Error(kInvalidArgument, "origin") when the origin is not a valid WGS84 position.
  explicit EnuFrame(const GeoPoint& origin);
  ~EnuFrame();
  EnuFrame(const EnuFrame&) = default;  // shares its immutable conversion state
  EnuFrame& operator=(const EnuFrame&) = default;

  const GeoPoint& origin() const { return origin_; }
  /// East, north, up [m] of a WGS84 position.
  Eigen::Vector3d toEnu(const GeoPoint& p) const;
  GeoPoint toWgs84(const Eigen::Vector3d& enu) const;

  /// The rigid transform from the ENU frame at `other_origin` into this frame's ENU. Exact:
  /// both are rigid frames of ECEF, so T_this_other = T_ecef_this⁻¹ · T_ecef_other.
  Eigen::Isometry3d T_this_other(const GeoPoint& other_origin) const;

  /// The pose of the lidar in this ENU frame: `pose.T_world_lidar` as is when the pose has no
  /// ENU origin (already local to this frame) or the same origin, else converted through ECEF.
  Eigen::Isometry3d T_map_lidar(const Pose& pose) const;

 private:
  struct Impl;
  GeoPoint origin_;
  std::shared_ptr<const Impl> impl_;  // immutable: safe to share between threads and copies
};

}  // namespace semmap

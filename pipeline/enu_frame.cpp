#include "pipeline/enu_frame.hpp"

#include <GeographicLib/Geocentric.hpp>
#include <GeographicLib/LocalCartesian.hpp>
#include <vector>

#include "pipeline/error.hpp"

namespace semmap {
namespace {

/// T_ecef_enu of the ENU frame at `origin`.
Eigen::Isometry3d ecefFromEnu(const GeoPoint& origin) {
  const auto& earth = GeographicLib::Geocentric::WGS84();
  double x = 0, y = 0, z = 0;
  std::vector<double> m(9);
  earth.Forward(origin.lat_deg, origin.lon_deg, origin.alt_m, x, y, z, m);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  // GeographicLib's M is row-major and maps ENU vectors at the point into ECEF.
  T.linear() << m[0], m[1], m[2], m[3], m[4], m[5], m[6], m[7], m[8];
  T.translation() << x, y, z;
  return T;
}

bool sameOrigin(const GeoPoint& a, const GeoPoint& b) {
  return a.lat_deg == b.lat_deg && a.lon_deg == b.lon_deg && a.alt_m == b.alt_m;
}

}  // namespace

struct EnuFrame::Impl {
  GeographicLib::LocalCartesian local;
  Eigen::Isometry3d T_ecef_enu;
};

EnuFrame::EnuFrame(const GeoPoint& origin) : origin_(origin) {
  if (!origin.isValid())
    throw Error(ErrorKind::kInvalidArgument, "origin",
                "not a valid WGS84 position (lat in [-90,90], lon in [-180,180], finite altitude)");
  impl_ = std::make_shared<const Impl>(
      Impl{GeographicLib::LocalCartesian(origin.lat_deg, origin.lon_deg, origin.alt_m), ecefFromEnu(origin)});
}

EnuFrame::~EnuFrame() = default;

Eigen::Vector3d EnuFrame::toEnu(const GeoPoint& p) const {
  Eigen::Vector3d enu;
  impl_->local.Forward(p.lat_deg, p.lon_deg, p.alt_m, enu.x(), enu.y(), enu.z());
  return enu;
}

GeoPoint EnuFrame::toWgs84(const Eigen::Vector3d& enu) const {
  GeoPoint p;
  impl_->local.Reverse(enu.x(), enu.y(), enu.z(), p.lat_deg, p.lon_deg, p.alt_m);
  return p;
}

Eigen::Isometry3d EnuFrame::T_this_other(const GeoPoint& other_origin) const {
  if (!other_origin.isValid())
    throw Error(ErrorKind::kInvalidArgument, "pose.enu_origin", "not a valid WGS84 position");
  if (sameOrigin(other_origin, origin_)) return Eigen::Isometry3d::Identity();
  return impl_->T_ecef_enu.inverse() * ecefFromEnu(other_origin);
}

Eigen::Isometry3d EnuFrame::T_map_lidar(const Pose& pose) const {
  if (!pose.enu_origin) return pose.T_world_lidar;
  return T_this_other(*pose.enu_origin) * pose.T_world_lidar;
}

}  // namespace semmap

#include "pipeline/projection.hpp"

#include <array>
#include <cassert>
#include <cmath>

namespace semmap {
namespace {

/// The four side planes of the viewing pyramid through the image corners (camera frame, through
/// the optical centre), as inward unit normals: n · p ≥ 0 inside.
std::array<Eigen::Vector3d, 4> frustumSideNormals(const CameraModel& camera) {
  const double w = camera.width - 0.5, h = camera.height - 0.5;
  const std::array<Eigen::Vector2d, 4> corners{Eigen::Vector2d(-0.5, -0.5), Eigen::Vector2d(w, -0.5),
                                               Eigen::Vector2d(w, h), Eigen::Vector2d(-0.5, h)};
  std::array<Eigen::Vector3d, 4> rays;
  for (int k = 0; k < 4; ++k) rays[k] = camera.unproject(corners[k], 1.0);
  const Eigen::Vector3d centre_ray = camera.unproject(
      Eigen::Vector2d(0.5 * (camera.width - 1), 0.5 * (camera.height - 1)), 1.0);
  std::array<Eigen::Vector3d, 4> normals;
  for (int k = 0; k < 4; ++k) {
    Eigen::Vector3d n = rays[k].cross(rays[(k + 1) % 4]).normalized();
    if (n.dot(centre_ray) < 0) n = -n;
    normals[k] = n;
  }
  return normals;
}

bool withinDepth(double z, const ProjectionOptions& o, double margin_m) {
  if (z < o.min_depth_m - margin_m) return false;
  return o.max_depth_m <= 0 || z <= o.max_depth_m + margin_m;
}

}  // namespace

bool ProjectionOptions::isValid(std::string* why) const {
  auto fail = [&](const char* m) {
    if (why) *why = m;
    return false;
  };
  if (!(std::isfinite(min_depth_m) && min_depth_m > 0)) return fail("min_depth_m must be positive");
  if (!(std::isfinite(max_depth_m) && max_depth_m >= 0)) return fail("max_depth_m must be >= 0 (0 = no limit)");
  if (max_depth_m > 0 && max_depth_m <= min_depth_m) return fail("max_depth_m must exceed min_depth_m");
  if (!(std::isfinite(image_margin_px) && image_margin_px >= 0)) return fail("image_margin_px must be >= 0");
  return true;
}

std::vector<std::uint32_t> cullToFrustum(const PointMatrix& points, const CameraModel& camera,
                                         const Eigen::Isometry3d& T_camera_lidar, const ProjectionOptions& options,
                                         double margin_m) {
  assert(camera.isValid() && margin_m >= 0);
  const auto normals = frustumSideNormals(camera);
  const Eigen::Matrix3f R = T_camera_lidar.linear().cast<float>();
  const Eigen::Vector3f t = T_camera_lidar.translation().cast<float>();
  std::array<Eigen::Vector3f, 4> n;
  for (int k = 0; k < 4; ++k) n[k] = normals[k].cast<float>();
  const float margin = static_cast<float>(margin_m);

  std::vector<std::uint32_t> kept;
  kept.reserve(static_cast<std::size_t>(points.rows()) / 3);
  for (Eigen::Index i = 0; i < points.rows(); ++i) {
    const Eigen::Vector3f p = R * points.row(i).head<3>().transpose() + t;
    if (!p.allFinite() || !withinDepth(p.z(), options, margin_m)) continue;
    if (n[0].dot(p) < -margin || n[1].dot(p) < -margin || n[2].dot(p) < -margin || n[3].dot(p) < -margin) continue;
    kept.push_back(static_cast<std::uint32_t>(i));
  }
  return kept;
}

ProjectedPoints projectToImage(const PointMatrix& points, const CameraModel& camera,
                               const Eigen::Isometry3d& T_camera_lidar, const ProjectionOptions& options) {
  assert(camera.isValid());
  ProjectedPoints out;
  const double lo = -0.5 + options.image_margin_px;
  const double hi_u = camera.width - 0.5 - options.image_margin_px;
  const double hi_v = camera.height - 0.5 - options.image_margin_px;
  for (Eigen::Index i = 0; i < points.rows(); ++i) {
    const Eigen::Vector3d p = T_camera_lidar * points.row(i).head<3>().transpose().cast<double>();
    if (!withinDepth(p.z(), options, 0.0)) continue;
    Eigen::Vector2d uv;
    if (!camera.project(p, &uv, options.min_depth_m)) continue;
    if (!(uv[0] >= lo && uv[0] < hi_u && uv[1] >= lo && uv[1] < hi_v)) continue;
    out.index.push_back(static_cast<std::uint32_t>(i));
    out.uv_px.emplace_back(uv.cast<float>());
    out.depth_m.push_back(static_cast<float>(p.z()));
  }
  return out;
}

}  // namespace semmap

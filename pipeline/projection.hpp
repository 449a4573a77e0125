#pragma once
// Frustum culling and projection of laser points into the image (Sec. 5.3, Fig. 4).
//
// Two steps because they serve two purposes:
//  - cullToFrustum() is a cheap conservative pre-filter in 3D: it keeps the points within
//    `margin_m` of the camera's viewing frustum, so plane segmentation can run on a fraction of
//    the cloud while patches at the image border still see their neighbours;
//  - projectToImage() is exact: it projects through CameraModel (with distortion) and keeps the
//    points whose pixel lies inside the image. These are the paper's points of interest (POI).
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <string>
#include <vector>

#include "pipeline/camera.hpp"
#include "pipeline/frame.hpp"

namespace semmap {

struct ProjectionOptions {
  /// Points closer to the camera than this (along its optical axis) are dropped [m]: the
  /// window and descriptor of a POI that close cover half the image.
  double min_depth_m = 0.5;
  /// Points farther than this are dropped [m]; 0 = no limit.
  double max_depth_m = 0.0;
  /// Shrink the image by this on every side when deciding "inside" [px].
  double image_margin_px = 0.0;

  bool isValid(std::string* why = nullptr) const;
};

/// Points of interest: laser points that project into the image.
struct ProjectedPoints {
  /// Row of each POI in the cloud passed to projectToImage, ascending.
  std::vector<std::uint32_t> index;
  /// Pixel position, (0,0) = centre of the top-left pixel.
  std::vector<Eigen::Vector2f> uv_px;
  /// Depth along the optical axis [m].
  std::vector<float> depth_m;

  std::size_t size() const { return index.size(); }
};

/// Rows of `points` within `margin_m` of the frustum of `camera` (the pyramid through the image
/// corners, undistorted, from min_depth_m - margin_m to max_depth_m + margin_m). Conservative:
/// every point projectToImage would keep is kept when margin_m ≥ 0 and distortion is modest.
/// Precondition: camera.isValid(), margin_m ≥ 0.
std::vector<std::uint32_t> cullToFrustum(const PointMatrix& points, const CameraModel& camera,
                                         const Eigen::Isometry3d& T_camera_lidar,
                                         const ProjectionOptions& options, double margin_m);

/// Projects every row of `points` (lidar frame) and keeps those inside the image.
/// ProjectedPoints::index holds rows of `points`, ascending.
ProjectedPoints projectToImage(const PointMatrix& points, const CameraModel& camera,
                               const Eigen::Isometry3d& T_camera_lidar,
                               const ProjectionOptions& options);

}  // namespace semmap

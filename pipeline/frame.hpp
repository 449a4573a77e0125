#pragma once
// A Frame: one image + the laser points gathered over the window before it + the camera model
// + the lidar→camera extrinsic + (optionally) the pose of the lidar in the world, and any
// ground truth the source carries. Every driver produces Frames; the pipeline consumes them.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "pipeline/camera.hpp"
#include "pipeline/class_set.hpp"
#include "pipeline/geo.hpp"

namespace semmap {

/// N×4 row-major float: x, y, z [m] in the lidar frame (x forward, y left, z up), intensity [0,1].
using PointMatrix = Eigen::Matrix<float, Eigen::Dynamic, 4, Eigen::RowMajor>;

/// Pose of the lidar in the world. World = local ENU (east, north, up) at `enu_origin`.
struct Pose {
  Eigen::Isometry3d T_world_lidar = Eigen::Isometry3d::Identity();
  /// 6×6 covariance of (x, y, z, roll, pitch, yaw) [m², rad²]; zero when unknown.
  Eigen::Matrix<double, 6, 6> covariance = Eigen::Matrix<double, 6, 6>::Zero();
  /// Where the pose came from: "oxts", "poses.txt", "sim-gps-ins", "http" ...
  std::string source;
  /// The geodetic origin of the ENU world frame; empty for purely local poses (odometry).
  std::optional<GeoPoint> enu_origin;
};

struct Frame {
  std::int64_t stamp_ns = 0;
  /// Human-readable id: the file stem ("0000000070"), "sim:street#3", ...
  std::string id;
  /// 8-bit BGR colour image; empty for scan-only sources.
  cv::Mat image_bgr;
  /// Laser points in the lidar frame; empty for image-only sources.
  PointMatrix points_lidar;
  /// Valid whenever image_bgr is non-empty.
  CameraModel camera;
  /// Maps lidar-frame points into the camera frame.
  Eigen::Isometry3d T_camera_lidar = Eigen::Isometry3d::Identity();
  std::optional<Pose> pose;

  // ---- ground truth, where the source has it ----
  /// One label per point (may name an inner node, e.g. wall) or kIgnored; empty if none.
  std::vector<ClassId> point_labels;
  /// CV_8UC1 image of ClassId values (255 = ignored); empty if none.
  cv::Mat pixel_labels;

  bool hasImage() const { return !image_bgr.empty(); }
  bool hasScan() const { return points_lidar.rows() > 0; }
};

}  // namespace semmap

#pragma once
// KITTI 3D object benchmark: `training/{image_2,velodyne,calib,label_2}/NNNNNN.*`.
//
// Camera: image_2, P2 = K·[I|t]; T_camera_lidar = [I|t]·R0_rect·Tr_velo_to_cam, so
// K·T_camera_lidar·X reproduces the devkit's P2·R0_rect·Tr_velo_to_cam·X. Images differ in size
// between frames (000000 is 1224×370), so each frame's camera takes its image's size.
// Point labels (when label_2/ exists): points inside a Car, Van or Truck 3D box are `vehicle`;
// every other point is kIgnored — the benchmark labels only objects, so "outside every box" does
// not mean "not a vehicle" (boxes can be missing), and Pedestrian / Cyclist / Tram / Misc / Person
// (sitting) are not classes of ours. DontCare regions are ignored.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "drivers/source.hpp"
#include "pipeline/camera.hpp"
#include "pipeline/frame.hpp"

namespace semmap {

/// One line of label_2/NNNNNN.txt.
struct ObjectBox {
  std::string type;  // "Car", "Van", "Truck", "Pedestrian", ..., "DontCare"
  double truncated = 0.0;
  int occluded = 0;
  double alpha_rad = 0.0;
  /// 2D box in image_2: left, top, right, bottom [px].
  Eigen::Vector4d box2d_px = Eigen::Vector4d::Zero();
  /// Height, width, length [m].
  Eigen::Vector3d dimensions_m = Eigen::Vector3d::Zero();
  /// Bottom-face centre in the rectified camera-0 frame (x right, y down, z forward) [m].
  Eigen::Vector3d location_rect_m = Eigen::Vector3d::Zero();
  /// Rotation about the rectified camera's y axis [rad]; 0 = length along +x.
  double rotation_y_rad = 0.0;

  bool isDontCare() const { return type == "DontCare"; }
  /// Car, Van or Truck: the types whose points we label `vehicle` (see kittiObjectClass()).
  bool isVehicle() const;
  /// True when a point of the rectified camera-0 frame lies inside the 3D box (faces included).
  bool contains(const Eigen::Vector3d& p_rect) const;
};

/// Reads label_2/NNNNNN.txt (15 fields a line; a 16th, the detection score, is accepted).
/// kCorrupt naming the line: wrong field count, non-numeric field, negative dimensions of a
/// non-DontCare box, a 2D box with right < left or bottom < top.
std::vector<ObjectBox> readKittiObjectLabels(const std::filesystem::path& path);

/// calib/NNNNNN.txt.
struct KittiObjectCalibration {
  Eigen::Matrix<double, 3, 4> P2 = Eigen::Matrix<double, 3, 4>::Zero();
  /// Velodyne → rectified camera 0 (R0_rect · Tr_velo_to_cam): the frame of the 3D boxes.
  Eigen::Isometry3d T_rect_velo = Eigen::Isometry3d::Identity();
  /// K of P2 (width / height 0: they come from each image).
  CameraModel camera;
  /// Velodyne → camera 2 with P2's translation folded in.
  Eigen::Isometry3d T_camera_lidar = Eigen::Isometry3d::Identity();
};
KittiObjectCalibration readKittiObjectCalibration(const std::filesystem::path& path);

/// Rows of `points_lidar` inside `box`.
std::vector<std::size_t> pointsInBox(const PointMatrix& points_lidar, const ObjectBox& box,
                                     const Eigen::Isometry3d& T_rect_velo);

/// Per-point labels as described at the top of this file.
std::vector<ClassId> labelPointsFromBoxes(const PointMatrix& points_lidar, const std::vector<ObjectBox>& boxes,
                                          const Eigen::Isometry3d& T_rect_velo);

/// The folder holding calib/ + image_2/ or velodyne/: `path` itself, `path/training` or
/// `path/object/training`; empty when none.
std::filesystem::path findKittiObjectSplit(const std::filesystem::path& path);

/// Opens the split (format "kitti-object").
std::unique_ptr<FrameSource> openKittiObject(const std::filesystem::path& path, const OpenOptions& options);

}  // namespace semmap

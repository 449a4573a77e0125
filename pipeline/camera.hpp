#pragma once
// Pinhole camera with optional radial-tangential distortion (OpenCV's k1 k2 p1 p2 k3).
//
// Frames: the camera frame has x right, y down, z forward (optical axis), metres. Pixels have
// (0,0) at the top-left pixel's centre. For KITTI's rectified images the projection matrix
// P = K [I | t] is split into K here and a translation that the driver folds into
// Frame::T_camera_lidar, so `K · T_camera_lidar · X` reproduces `P · R_rect · T_velo · X`.
#include <Eigen/Core>
#include <string>

namespace semmap {

struct CameraModel {
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();
  /// k1, k2, p1, p2, k3; all zero for rectified images.
  Eigen::Matrix<double, 5, 1> distortion = Eigen::Matrix<double, 5, 1>::Zero();
  int width = 0;   // [px]
  int height = 0;  // [px]

  /// True when K is finite with positive focal lengths and the image size is positive.
  bool isValid(std::string* why = nullptr) const;

  /// Projects a point in the camera frame. Returns false (and leaves uv untouched) when the
  /// point is behind the camera (z <= min_depth_m) or not finite. uv may lie outside the image.
  bool project(const Eigen::Vector3d& p_camera, Eigen::Vector2d* uv, double min_depth_m = 0.1) const;

  /// Ray through pixel uv at depth z (inverse of project for undistorted cameras).
  Eigen::Vector3d unproject(const Eigen::Vector2d& uv, double depth_m) const;

  /// True when the point is in front of the camera and projects inside the image,
  /// shrunk by margin_px on every side.
  bool inFrustum(const Eigen::Vector3d& p_camera, double margin_px = 0.0, double min_depth_m = 0.1) const;
};

}  // namespace semmap

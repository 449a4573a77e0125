#pragma once
// KITTI calibration text files: `key: v1 v2 ...` lines (calib_cam_to_cam.txt, calib_velo_to_cam.txt,
// calib_imu_to_velo.txt of the raw data; calib.txt of odometry; calib/NNNNNN.txt of object).
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

namespace semmap {

class KittiCalibFile {
 public:
  /// Reads and splits `path` into keys (kNotFound / kIo; kCorrupt for a line without ':' or a
  /// key given twice). Values are parsed only when asked for, so non-numeric entries such as
  /// `calib_time: 09-Jan-2012 13:57:47` are fine until someone asks for them as numbers.
  static KittiCalibFile read(const std::filesystem::path& path);
  static KittiCalibFile parse(const std::vector<std::string>& lines, const std::string& source_name);

  bool has(const std::string& key) const { return raw_.count(key) > 0; }
  const std::string& sourceName() const { return source_; }

  /// Exactly `count` finite numbers under `key`; kCorrupt naming file and key otherwise
  /// ("missing key", "expected 12 values, got 9", "not a number").
  std::vector<double> values(const std::string& key, std::size_t count) const;
  Eigen::Matrix3d matrix3x3(const std::string& key) const;
  Eigen::Matrix<double, 3, 4> matrix3x4(const std::string& key) const;
  Eigen::Vector3d vector3(const std::string& key) const;

  /// A rigid transform stored as one 3×4 [R|t] key (odometry `Tr`, object `Tr_velo_to_cam`).
  Eigen::Isometry3d rigid3x4(const std::string& key) const;
  /// A rigid transform stored as separate `R` (3×3) and `T` (3) keys (raw calib_*_to_*.txt).
  Eigen::Isometry3d rigidRT(const std::string& r_key, const std::string& t_key) const;

 private:
  std::map<std::string, std::string> raw_;
  std::string source_;
  std::string where(const std::string& key) const { return source_ + " [" + key + "]"; }
};

/// A rectified projection P = K · [I | t] split into the intrinsics and the translation that the
/// drivers fold into T_camera_lidar (see pipeline/camera.hpp).
struct SplitProjection {
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();  // [m]
};

/// Splits P. Precondition-free: throws kCorrupt naming `where` when P's left 3×3 is not an upper
/// triangular intrinsics matrix with positive focal lengths and last row (0, 0, 1).
SplitProjection splitProjection(const Eigen::Matrix<double, 3, 4>& P, const std::string& where);

/// Builds an isometry from [R|t], checking R is a rotation to 1e-4 (KITTI prints 7 digits):
/// kCorrupt naming `where` otherwise. R is kept as published (not re-orthonormalised) so that
/// projections reproduce the devkit's to the last digit.
Eigen::Isometry3d rigidFromRt(const Eigen::Matrix3d& R, const Eigen::Vector3d& t, const std::string& where);

}  // namespace semmap

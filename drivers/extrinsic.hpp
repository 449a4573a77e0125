#pragma once
// semmap's own calibration file: the lidar→camera extrinsic, optionally with the camera model.
//
// One small text format serves two uses:
//   * `semmap calibrate --out FILE` writes it (extrinsic only, or with the camera), and
//     OpenOptions::extrinsic_file overrides a dataset's extrinsic with it;
//   * `*.calib` files beside PCD / PLY clouds give their camera and extrinsic.
//
// Format (UTF-8 text, one key a line, `#` starts a comment, blank lines ignored, keys in any
// order, each at most once; numbers in C locale):
//
//   semmap_calibration 1                        # magic + version, must be the first key
//   T_camera_lidar r00 r01 r02 tx  r10 r11 r12 ty  r20 r21 r22 tz   # 3×4 row-major [R|t], metres
//   K fx 0 cx  0 fy cy  0 0 1                   # optional: 3×3 row-major intrinsics, pixels
//   distortion k1 k2 p1 p2 k3                   # optional (needs K): OpenCV radial-tangential
//   image_size width height                     # required with K: pixels
//
// T_camera_lidar maps lidar-frame points into the camera frame (x right, y down, z forward), as
// Frame::T_camera_lidar. Its rotation must be orthonormal (tolerance 1e-6) with determinant +1.
// The writer prints every double with 17 significant digits, so read(write(c)) == c bit for bit.
#include <Eigen/Geometry>
#include <iosfwd>
#include <optional>
#include <string>

#include "pipeline/camera.hpp"

namespace semmap {

struct CalibrationFile {
  Eigen::Isometry3d T_camera_lidar = Eigen::Isometry3d::Identity();
  /// The camera model, when the file carries one (K + image_size [+ distortion]).
  std::optional<CameraModel> camera;
};

/// Parses the text form. `source_name` names the file in errors. Throws semmap::Error
/// (kCorrupt) naming the line and key: unknown key, duplicate key, missing magic / version,
/// wrong number of values, non-finite value, non-orthonormal rotation, invalid camera.
CalibrationFile parseCalibration(std::istream& in, const std::string& source_name);

/// Reads a file (kNotFound when it does not exist, kIo when unreadable, else as parseCalibration).
CalibrationFile readCalibrationFile(const std::string& path);

/// Writes the text form (magic, T_camera_lidar, and the camera when present).
void writeCalibration(std::ostream& out, const CalibrationFile& calibration);

/// Writes to `path` atomically (temporary file + rename); throws Error kIo on failure.
void writeCalibrationFile(const std::string& path, const CalibrationFile& calibration);

/// Applies OpenOptions::extrinsic_file to a source's calibration: replaces T_camera_lidar, and
/// the camera too when the file carries one. No-op when `file` is empty.
void applyCalibrationOverride(const std::optional<std::string>& file, CameraModel* camera,
                              Eigen::Isometry3d* T_camera_lidar);
void applyCalibrationOverride(const CalibrationFile& calibration, CameraModel* camera, Eigen::Isometry3d* T_camera_lidar);

/// One line for SourceInfo::calibration_summary:
/// "fx=721.54 fy=721.54 cx=609.56 cy=172.85 1242x375 | T_camera_lidar |t|=0.327 m rot=90.8 deg".
std::string describeCalibration(const CameraModel& camera, const Eigen::Isometry3d& T_camera_lidar);

}  // namespace semmap

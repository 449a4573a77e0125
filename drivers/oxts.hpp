#pragma once
// OXTS RT3003 GPS/INS records of the KITTI raw data and their conversion to poses in a local
// ENU world frame (east, north, up at a geodetic origin; pipeline/enu_frame.hpp).
//
// Orientation: R_world_imu = Rz(yaw) · Ry(pitch) · Rx(roll) with the IMU frame x forward, y left,
// z up. KITTI's yaw is the heading measured from east (counter-clockwise), so the IMU frame at
// zero angles is aligned with ENU and no axis swap is needed. The tangent plane at the origin and
// the one at the vehicle differ by meridian convergence (≈ 1e-5 rad per 100 m at Karlsruhe),
// which we neglect, as the KITTI devkit does.
#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "pipeline/enu_frame.hpp"
#include "pipeline/frame.hpp"
#include "pipeline/geo.hpp"

namespace semmap {

/// One line of `oxts/data/NNNNNNNNNN.txt`: 30 numbers (see oxts/dataformat.txt).
struct OxtsRecord {
  static constexpr std::size_t kNumFields = 30;
  std::array<double, kNumFields> fields{};

  double lat_deg() const { return fields[0]; }
  double lon_deg() const { return fields[1]; }
  double alt_m() const { return fields[2]; }
  double roll_rad() const { return fields[3]; }
  double pitch_rad() const { return fields[4]; }
  double yaw_rad() const { return fields[5]; }
  double forward_velocity_mps() const { return fields[8]; }
  /// Position accuracy (1 σ, horizontal) reported by the receiver [m].
  double pos_accuracy_m() const { return fields[23]; }
  GeoPoint position() const { return {lat_deg(), lon_deg(), alt_m()}; }
};

/// Parses one record. kCorrupt naming `where` unless the text holds exactly 30 finite numbers with
/// a valid latitude / longitude.
OxtsRecord parseOxtsRecord(const std::string& text, const std::string& where);
/// Reads `oxts/data/NNNNNNNNNN.txt` (one record; a trailing newline is fine).
OxtsRecord readOxtsFile(const std::filesystem::path& path);

/// Rz(yaw) · Ry(pitch) · Rx(roll).
Eigen::Matrix3d rotationFromRollPitchYaw(double roll_rad, double pitch_rad, double yaw_rad);

/// Pose of the IMU in the ENU frame `world`: attitude from roll, pitch, yaw; position from the fix.
Eigen::Isometry3d imuPose(const OxtsRecord& record, const EnuFrame& world);

/// The lidar pose of a record: T_world_lidar = T_world_imu · inv(T_velo_imu), where T_velo_imu
/// maps IMU-frame points into the Velodyne frame (calib_imu_to_velo.txt). Covariance: position
/// variance pos_accuracy² on x, y, z; the rotation block is zero (unknown: OXTS records carry no
/// attitude accuracy). source = "oxts", enu_origin = frame.origin().
Pose poseFromOxts(const OxtsRecord& record, const EnuFrame& frame, const Eigen::Isometry3d& T_velo_imu);

/// The lidar poses of the frames `frame_numbers` of an OXTS folder (`oxts/data/NNNNNNNNNN.txt`,
/// 10-digit zero-padded numbers). World = ENU at `origin`, or at the drive's first fix (its
/// lowest-numbered record) when `origin` is empty. Throws kNotFound when the folder is missing
/// and kCorrupt naming the record file when a frame's record is missing or malformed.
std::vector<Pose> readOxtsPoses(const std::filesystem::path& oxts_dir, const std::vector<std::size_t>& frame_numbers,
                                const std::optional<GeoPoint>& origin, const Eigen::Isometry3d& T_velo_imu);

/// Parses `YYYY-MM-DD HH:MM:SS.fffffffff` (KITTI timestamps, taken as UTC) to ns since the Unix
/// epoch; kCorrupt naming `where` on anything else.
std::int64_t parseKittiTimestamp(const std::string& text, const std::string& where);
/// All lines of a timestamps.txt (blank trailing lines ignored).
std::vector<std::int64_t> readKittiTimestamps(const std::filesystem::path& path);

}  // namespace semmap

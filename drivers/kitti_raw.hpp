#pragma once
// KITTI raw drives: `DATE/DATE_drive_NNNN_sync/{image_02,velodyne_points,oxts}` with the day's
// calib_cam_to_cam.txt, calib_velo_to_cam.txt and calib_imu_to_velo.txt in DATE/ (each file is
// looked for in OpenOptions::calib_dir first, when given).
//
// A frame is one image_02 PNG and/or one Velodyne scan with the same number; a drive folder may
// hold any subset of the drive's frames (e.g. 70, 73, 76), each matched to its OXTS record and
// timestamp line by that number. Camera: rectified camera 2, P_rect_02 = K·[I|t];
// T_camera_lidar = [I|t] · R_rect_00 · T_cam0_velo, so K·T_camera_lidar·X = P_rect_02·R_rect_00·[R|T]·X.
// Poses (when oxts/ exists): T_world_lidar = T_world_imu · inv(T_velo_imu), world = ENU at the
// first OXTS fix of the drive (lowest-numbered oxts/data file) or OpenOptions::origin.
// Stamps: image_02/timestamps.txt, else velodyne_points/timestamps.txt, else oxts/timestamps.txt
// (line = frame number); 0 when the drive has none.
#include <Eigen/Geometry>
#include <filesystem>
#include <memory>

#include "drivers/source.hpp"
#include "pipeline/camera.hpp"

namespace semmap {

/// The calibration of one KITTI raw day, for camera 2.
struct KittiRawCalibration {
  /// K from P_rect_02, size from S_rect_02, no distortion (images are rectified).
  CameraModel camera;
  /// Velodyne → rectified camera 2, with P_rect_02's translation folded in.
  Eigen::Isometry3d T_camera_lidar = Eigen::Isometry3d::Identity();
};

/// Reads calib_cam_to_cam.txt and calib_velo_to_cam.txt (kNotFound / kCorrupt naming the file
/// and key).
KittiRawCalibration readKittiRawCalibration(const std::filesystem::path& cam_to_cam_file,
                                            const std::filesystem::path& velo_to_cam_file);

/// T_velo_imu (IMU → Velodyne) from a calib_imu_to_velo.txt.
Eigen::Isometry3d readKittiImuToVelo(const std::filesystem::path& imu_to_velo_file);

/// True when `dir` has image_02/data or velodyne_points/data.
bool isKittiRawDrive(const std::filesystem::path& dir);

/// The KITTI raw drive `dir` names: `dir` itself, or the one drive below it when it is a date
/// folder (`2011_09_26/`) or a dataset root (`kitti-raw/2011_09_26/...`), as the KITTI archive
/// unpacks. Empty when there is none. Throws Error(kInvalidArgument) listing them when there
/// are several (one drive is one rig, one calibration: open the one you mean).
std::filesystem::path findKittiRawDrive(const std::filesystem::path& dir);

/// Opens a drive folder. Throws Error: kNotFound (missing folder / calibration: names the path to
/// pass with --calib), kCorrupt (mismatched frame sets, missing OXTS record or timestamp line,
/// malformed files).
std::unique_ptr<FrameSource> openKittiRaw(const std::filesystem::path& drive_dir, const OpenOptions& options);

}  // namespace semmap

#pragma once
// KITTI odometry / SemanticKITTI sequences: `sequences/NN/{velodyne,labels,image_2}` with
// `calib.txt` (P0..P3, Tr), `poses.txt` (or `<root>/poses/NN.txt`) and `times.txt`.
//
// Frames are numbered by file name (velodyne/000012.bin is frame 12), and poses / times lines are
// indexed by that number, so a folder may hold any subset of a sequence. labels/ and image_2/ are
// optional but, when present, must hold exactly the frames of velodyne/ (an image-only sequence
// such as seq 15's image_2 is fine too).
//
// Camera: image_2, P2 = K·[I|t]; T_camera_lidar = [I|t]·Tr (odometry calib needs no R_rect).
// Poses: T_world_lidar(i) = inv(Tr)·P(i)·Tr (local frame of camera 0 at frame 0, source
// "poses.txt", no enu_origin). With OpenOptions::oxts_dir they are georeferenced: the whole
// odometry trajectory is moved by the one rigid transform that best fits it onto the raw drive's
// OXTS poses of the same frames (source "poses.txt+oxts", ENU at the drive's first fix or
// OpenOptions::origin). One rigid move keeps the odometry's local consistency — the OXTS records
// themselves are interpolated in places (the first frames of seq 00 advance a constant 0.83 m
// while the car accelerates from 0.67 m a frame), which would smear a map. Without poses.txt the
// OXTS poses are used frame by frame (source "oxts").
// Labels: semantic id = label & 0xFFFF mapped by semanticKittiClass() (drivers/label_maps.hpp);
// an id outside SemanticKITTI's list is an error naming the point.
#include <Eigen/Geometry>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <vector>

#include "drivers/label_maps.hpp"
#include "drivers/source.hpp"

namespace semmap {

/// Reads a poses file (one 3×4 row-major matrix a line) as 4×4 transforms; kCorrupt naming the
/// line when it does not hold 12 finite numbers or its rotation is not orthonormal.
std::vector<Eigen::Isometry3d> readOdometryPoses(const std::filesystem::path& path);

/// The rigid move of an odometry trajectory onto GPS/INS poses of the same frames.
struct OdometryGeoreference {
  /// Maps the odometry world (camera 0 of frame 0, as lidar poses) into ENU.
  Eigen::Isometry3d T_world_odom = Eigen::Isometry3d::Identity();
  /// RMS distance between the moved odometry positions and the GPS/INS positions [m].
  double rms_residual_m = 0.0;
};

/// Rotation: the chordal mean of R_gps(i) · R_odom(i)ᵀ (projected onto SO(3) by SVD), which uses the
/// orientations and so stays well-posed on a straight stretch; translation: least squares on the
/// positions given that rotation. Precondition: same non-zero length.
OdometryGeoreference georeferenceOdometry(const std::vector<Eigen::Isometry3d>& T_odom_lidar,
                                          const std::vector<Eigen::Isometry3d>& T_world_lidar_gps);

/// Camera-0 poses → lidar poses: inv(Tr) · P · Tr.
Eigen::Isometry3d lidarPoseFromCameraPose(const Eigen::Isometry3d& P_world_cam0, const Eigen::Isometry3d& T_cam0_velo);

/// True when `dir` is a sequence folder (calib.txt + velodyne/ or image_2/).
bool isOdometrySequence(const std::filesystem::path& dir);
/// The sequence folders that `path` names: itself, or every `sequences/NN` below it (sorted by
/// name). Empty when neither applies.
std::vector<std::filesystem::path> findOdometrySequences(const std::filesystem::path& path);

/// Opens a sequence, or a root holding several (format "semantic-kitti"). A root opens every
/// sequence below it, or those OpenOptions::sequences names (kNotFound for a name it does not
/// hold), as one source: frames in sequence order, ids "NN/<stem>", place(i) = "NN", each frame
/// with its own sequence's calibration and image size, and no poses (every sequence has its own
/// world frame: open sequences/NN to map one; OpenOptions::oxts_dir with several is
/// kUnsupported). Throws Error naming file and problem (scan / label count mismatch, missing
/// calibration key, poses.txt or times.txt shorter than the frames, ...).
std::unique_ptr<FrameSource> openKittiOdometry(const std::filesystem::path& path, const OpenOptions& options);

}  // namespace semmap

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
// "poses.txt", no enu_origin) — or, with OpenOptions::oxts_dir, georeferenced from the raw
// drive's OXTS record with the same number (source "oxts", ENU at the drive's first fix or
// OpenOptions::origin; see drivers/oxts.hpp).
// Labels: semantic id = label & 0xFFFF mapped by semanticKittiClass().
#include <Eigen/Geometry>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <vector>

#include "drivers/source.hpp"
#include "pipeline/class_set.hpp"

namespace semmap {

/// SemanticKITTI semantic id → node of ClassSet::defaultSet() (docs/DESIGN.md, Classes):
/// 40 road, 44 parking, 60 lane-marking → tarmac; 48 sidewalk → pavement; 72 terrain → grass
/// (SemanticKITTI's terrain is mostly grass verges; it does not separate dirt); 50 building,
/// 52 other-structure → wall (inner node: the material is unknown); 70 vegetation, 71 trunk →
/// foliage; 10 car, 13 bus, 15 motorcycle, 16 on-rails, 18 truck, 20 other-vehicle, 252 and
/// 256–259 (moving vehicles) → vehicle. Everything else (0 unlabeled, 1 outlier, 99 other-object,
/// people, bicycles, poles, signs, fences, other-ground, unknown ids) → kIgnored.
ClassId semanticKittiClass(std::uint32_t semantic_id);

/// Reads a poses file (one 3×4 row-major matrix a line) as 4×4 transforms; kCorrupt naming the
/// line when it does not hold 12 finite numbers or its rotation is not orthonormal.
std::vector<Eigen::Isometry3d> readOdometryPoses(const std::filesystem::path& path);

/// Camera-0 poses → lidar poses: inv(Tr) · P · Tr.
Eigen::Isometry3d lidarPoseFromCameraPose(const Eigen::Isometry3d& P_world_cam0, const Eigen::Isometry3d& T_cam0_velo);

/// True when `dir` is a sequence folder (calib.txt + velodyne/ or image_2/).
bool isOdometrySequence(const std::filesystem::path& dir);
/// The sequence folder that `path` names: itself, or the only `sequences/NN` below it (kUnsupported
/// when there are several: open one of them). Empty when neither applies.
std::filesystem::path findOdometrySequence(const std::filesystem::path& path);

/// Opens a sequence (format "semantic-kitti"). Throws Error naming file and problem (scan / label
/// count mismatch, missing calibration key, poses.txt or times.txt shorter than the frames, ...).
std::unique_ptr<FrameSource> openKittiOdometry(const std::filesystem::path& path, const OpenOptions& options);

}  // namespace semmap

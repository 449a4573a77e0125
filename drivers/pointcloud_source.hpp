#pragma once
// Point clouds of our own layout: `*.pcd` / `*.ply` scans, each optionally with a same-stem PNG
// image and a semmap calibration file (drivers/extrinsic.hpp) giving camera and T_camera_lidar.
//
// PATH is one cloud file (one frame) or a folder of them (one frame each, natural order of their
// stems; a stem present as both .pcd and .ply is an error). Calibration of a frame: `<stem>.calib`,
// else the folder's only `*.calib` (OpenOptions::calib_dir is searched first, then the cloud's
// folder), else none. A frame with an image must have a calibration with a camera whose
// image_size matches the image. No poses, stamps are 0.
#include <filesystem>
#include <memory>

#include "drivers/source.hpp"

namespace semmap {

/// True for a `*.pcd` / `*.ply` file or a folder holding at least one.
bool isPointCloudPath(const std::filesystem::path& path);

std::unique_ptr<FrameSource> openPointCloud(const std::filesystem::path& path, const OpenOptions& options);

}  // namespace semmap

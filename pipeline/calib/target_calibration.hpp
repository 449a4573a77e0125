#pragma once
// Camera–lidar cross-calibration with the 3D target (Sec. 5.1), end to end: for every frame
// (one stationary target pose: an image and the scans accumulated while standing), the eight
// corners are found in the laser data and in the image; all poses' corner pairs then determine
// T_camera_lidar (rigid_fit.hpp). Several poses at different distances and angles are
// recommended: one pose's eight corners lie on two close parallel planes and pin the rotation
// about their normal only weakly.
#include <string>
#include <vector>

#include "pipeline/calib/image_target.hpp"
#include "pipeline/calib/laser_target.hpp"
#include "pipeline/calib/rigid_fit.hpp"
#include "pipeline/calib/target.hpp"
#include "pipeline/frame.hpp"

namespace semmap::calib {

struct TargetCalibrationOptions {
  LaserTargetOptions laser;
  ImageTargetOptions image;
  RigidFitOptions fit;

  bool isValid(std::string* why = nullptr) const;
};

/// The target in one frame, seen by both sensors.
struct PoseObservation {
  std::string frame_id;
  bool ok = false;
  std::string failure;  // "laser: ...", "image: ..." or a missing modality
  LaserTargetResult laser;
  ImageTargetResult image;
};

struct TargetCalibrationResult {
  bool ok = false;
  std::string failure;
  std::vector<PoseObservation> poses;
  int poses_used = 0;
  RigidFitResult fit;  // T_camera_lidar, per-corner residuals (pose = index into `poses`)
};

/// Finds the target in one frame. Failures (no image, no scan, target not found) come back in
/// the observation; nothing throws.
PoseObservation observeTarget(const Frame& frame, const TargetSpec& spec, const TargetCalibrationOptions& options = {});

/// Fits the extrinsic to the successful observations. Fails when none succeeded or the corner
/// layout is degenerate; the reasons of failed poses are listed in `failure`.
TargetCalibrationResult solveTargetCalibration(std::vector<PoseObservation> poses, const CameraModel& camera,
                                               const TargetCalibrationOptions& options = {});

/// observeTarget on each frame, then solveTargetCalibration with the first frame's camera.
TargetCalibrationResult calibrateWithTarget(const std::vector<Frame>& frames, const TargetSpec& spec,
                                            const TargetCalibrationOptions& options = {});

}  // namespace semmap::calib

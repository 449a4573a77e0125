#include "pipeline/calib/target_calibration.hpp"

#include <cassert>

namespace semmap::calib {

bool TargetCalibrationOptions::isValid(std::string* why) const {
  return laser.isValid(why) && image.isValid(why) && fit.isValid(why);
}

PoseObservation observeTarget(const Frame& frame, const TargetSpec& spec, const TargetCalibrationOptions& options) {
  assert(options.isValid());
  PoseObservation obs;
  obs.frame_id = frame.id;
  if (!frame.hasScan()) {
    obs.failure = "frame has no laser scan";
    return obs;
  }
  if (!frame.hasImage()) {
    obs.failure = "frame has no image";
    return obs;
  }
  obs.laser = detectLaserTarget(frame.points_lidar, spec, options.laser);
  obs.image = detectImageTarget(frame.image_bgr, frame.camera, spec, options.image);
  if (!obs.laser.ok) obs.failure = obs.laser.failure;
  if (!obs.image.ok) obs.failure += (obs.failure.empty() ? "" : "; ") + obs.image.failure;
  obs.ok = obs.laser.ok && obs.image.ok;
  return obs;
}

TargetCalibrationResult solveTargetCalibration(std::vector<PoseObservation> poses, const CameraModel& camera,
                                               const TargetCalibrationOptions& options) {
  assert(options.isValid());
  TargetCalibrationResult result;
  result.poses = std::move(poses);
  std::vector<CornerCorrespondence> pairs;
  std::string failures;
  for (std::size_t i = 0; i < result.poses.size(); ++i) {
    const PoseObservation& p = result.poses[i];
    if (!p.ok) {
      failures += (failures.empty() ? "" : "; ") + p.frame_id + ": " + p.failure;
      continue;
    }
    ++result.poses_used;
    for (int k = 0; k < kNumCorners; ++k)
      pairs.push_back({p.laser.corners[k], p.image.corners[k], p.laser.refine.covariance[k],
                       p.image.refine.covariance[k], static_cast<int>(i), k});
  }
  if (result.poses_used == 0) {
    result.failure = result.poses.empty() ? "no frames" : "the target was not found in any frame (" + failures + ")";
    return result;
  }
  if (!camera.isValid()) {
    result.failure = "invalid camera model";
    return result;
  }
  result.fit = fitExtrinsic(pairs, camera, options.fit);
  if (!result.fit.ok) {
    result.failure = result.fit.failure;
    return result;
  }
  result.ok = true;
  return result;
}

TargetCalibrationResult calibrateWithTarget(const std::vector<Frame>& frames, const TargetSpec& spec,
                                            const TargetCalibrationOptions& options) {
  std::vector<PoseObservation> poses;
  for (const Frame& f : frames) poses.push_back(observeTarget(f, spec, options));
  const CameraModel camera = frames.empty() ? CameraModel{} : frames.front().camera;
  return solveTargetCalibration(std::move(poses), camera, options);
}

}  // namespace semmap::calib

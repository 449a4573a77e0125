#include "pipeline/calib/target_calibration.hpp"

#include <gtest/gtest.h>

#include "pipeline/calib/extrinsic_error.hpp"

namespace semmap::calib {
namespace {

CameraModel camera() {
  CameraModel c;
  c.K << 900, 0, 639.5, 0, 900, 359.5, 0, 0, 1;
  c.width = 1280;
  c.height = 720;
  return c;
}

Eigen::Isometry3d extrinsic() {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::Matrix3d{{0, -1, 0}, {0, 0, -1}, {1, 0, 0}} * Eigen::AngleAxisd(0.01, Eigen::Vector3d::UnitZ());
  T.translation() = Eigen::Vector3d(0.02, -0.08, -0.27);
  return T;
}

/// An observation as both detectors would report it for a target at T_lidar_target.
PoseObservation observation(const Eigen::Isometry3d& T_lidar_target, const std::string& id) {
  PoseObservation p;
  p.frame_id = id;
  p.ok = true;
  p.laser.ok = p.image.ok = true;
  p.laser.corners = transformCorners(T_lidar_target, modelCorners(TargetSpec{}));
  p.image.corners = transformCorners(extrinsic() * T_lidar_target, modelCorners(TargetSpec{}));
  for (int i = 0; i < kNumCorners; ++i) {
    p.laser.refine.covariance[i] = 1e-6 * Eigen::Matrix3d::Identity();
    p.image.refine.covariance[i] = 1e-6 * Eigen::Matrix3d::Identity();
  }
  return p;
}

Eigen::Isometry3d target(double x, double y, double yaw) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::Matrix3d{{0, 0, -1}, {-1, 0, 0}, {0, 1, 0}} * Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitY());
  T.translation() = Eigen::Vector3d(x, y, -0.5);
  return T;
}

TEST(CalibTargetCalibration, SolvesFromSeveralPosesAndSkipsFailedOnes) {
  std::vector<PoseObservation> poses = {observation(target(4, 0.5, 0.3), "a"), observation(target(6, -1, -0.4), "b")};
  PoseObservation failed;
  failed.frame_id = "c";
  failed.failure = "laser: target not found";
  poses.push_back(failed);
  const TargetCalibrationResult r = solveTargetCalibration(poses, camera());
  ASSERT_TRUE(r.ok) << r.failure;
  EXPECT_EQ(r.poses_used, 2);
  EXPECT_LT(rotationErrorDeg(r.fit.T_camera_lidar, extrinsic()), 1e-6);
  EXPECT_LT(translationErrorM(r.fit.T_camera_lidar, extrinsic()), 1e-6);
  EXPECT_EQ(r.fit.residuals.size(), 16u);
}

TEST(CalibTargetCalibration, NoUsablePoseListsTheReasons) {
  PoseObservation failed;
  failed.frame_id = "frame-7";
  failed.failure = "image: no region of the foreground colour";
  const TargetCalibrationResult r = solveTargetCalibration({failed}, camera());
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.failure.find("frame-7"), std::string::npos) << r.failure;
  EXPECT_NE(r.failure.find("foreground colour"), std::string::npos) << r.failure;
  EXPECT_FALSE(solveTargetCalibration({}, camera()).ok);
}

TEST(CalibTargetCalibration, FrameWithoutScanOrImageIsNotObserved) {
  Frame f;
  f.id = "empty";
  const PoseObservation o = observeTarget(f, TargetSpec{});
  EXPECT_FALSE(o.ok);
  EXPECT_NE(o.failure.find("no laser scan"), std::string::npos);
  f.points_lidar = PointMatrix::Zero(10, 4);
  EXPECT_NE(observeTarget(f, TargetSpec{}).failure.find("no image"), std::string::npos);
}

}  // namespace
}  // namespace semmap::calib

#include "pipeline/calib/rigid_fit.hpp"

#include <gtest/gtest.h>

#include "pipeline/calib/extrinsic_error.hpp"

namespace semmap::calib {
namespace {

CameraModel camera() {
  CameraModel c;
  c.K << 800, 0, 400, 0, 800, 300, 0, 0, 1;
  c.width = 800;
  c.height = 600;
  return c;
}

Eigen::Isometry3d trueExtrinsic() {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = (Eigen::AngleAxisd(0.02, Eigen::Vector3d::UnitX()) * Eigen::Matrix3d{{0, -1, 0}, {0, 0, -1}, {1, 0, 0}});
  T.translation() = Eigen::Vector3d(0.03, -0.07, -0.25);
  return T;
}

/// Corner-like points ahead of the lidar on three target poses at different ranges.
std::vector<CornerCorrespondence> correspondences(double noise_m) {
  std::vector<CornerCorrespondence> out;
  int k = 0;
  for (int pose = 0; pose < 3; ++pose)
    for (int c = 0; c < 8; ++c, ++k) {
      CornerCorrespondence cc;
      cc.p_lidar = Eigen::Vector3d(3.0 + 1.5 * pose + 0.2 * (c / 4), -0.6 + 0.4 * (c % 4) + 0.3 * pose, -0.5 + 0.3 * ((c + pose) % 3));
      // Deterministic pseudo-noise.
      const Eigen::Vector3d n(std::sin(1.3 * k), std::cos(2.1 * k), std::sin(0.7 * k + 1.0));
      cc.p_camera = trueExtrinsic() * cc.p_lidar + noise_m * n;
      cc.pose = pose;
      cc.corner = c;
      out.push_back(cc);
    }
  return out;
}

TEST(CalibRigidFit, KabschIsExactOnNoiseFreePoints) {
  std::vector<Eigen::Vector3d> from, to;
  for (const auto& c : correspondences(0.0)) from.push_back(c.p_lidar), to.push_back(c.p_camera);
  const auto T = kabsch(from, to);
  ASSERT_TRUE(T);
  EXPECT_LT(rotationErrorDeg(*T, trueExtrinsic()), 1e-6);
  EXPECT_LT(translationErrorM(*T, trueExtrinsic()), 1e-9);
  EXPECT_NEAR(T->linear().determinant(), 1.0, 1e-12);
}

TEST(CalibRigidFit, KabschRejectsCollinearAndTooFewPoints) {
  std::vector<Eigen::Vector3d> line, moved;
  for (int i = 0; i < 5; ++i) line.emplace_back(i, 2.0 * i, 0.5 * i), moved.push_back(line.back() + Eigen::Vector3d(1, 0, 0));
  EXPECT_FALSE(kabsch(line, moved));
  EXPECT_FALSE(kabsch({Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitX()}, {Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitX()}));
}

TEST(CalibRigidFit, RecoversTheExtrinsicFromNoisyCorners) {
  const RigidFitResult r = fitExtrinsic(correspondences(0.003), camera());
  ASSERT_TRUE(r.ok) << r.failure;
  EXPECT_LT(rotationErrorDeg(r.T_camera_lidar, trueExtrinsic()), 0.1);
  EXPECT_LT(translationErrorM(r.T_camera_lidar, trueExtrinsic()), 0.005);
  EXPECT_EQ(r.residuals.size(), 24u);
  EXPECT_GT(r.rms_residual_m, 0.0);
  EXPECT_LT(r.rms_residual_m, 0.01);
  EXPECT_GE(r.max_reprojection_px, r.rms_reprojection_px);
}

TEST(CalibRigidFit, OneBadCornerDoesNotDragTheFit) {
  auto c = correspondences(0.002);
  c[5].p_camera += Eigen::Vector3d(0.3, -0.2, 0.4);
  const RigidFitResult r = fitExtrinsic(c, camera());
  ASSERT_TRUE(r.ok);
  EXPECT_LT(translationErrorM(r.T_camera_lidar, trueExtrinsic()), 0.01);
  EXPECT_GT(r.max_residual_m, 0.3);  // the bad corner stands out in the report
}

TEST(CalibRigidFit, DegenerateLayoutIsAClearFailure) {
  auto c = correspondences(0.0);
  for (auto& x : c) x.p_lidar.z() = 0.0, x.p_camera = trueExtrinsic() * x.p_lidar;  // all coplanar
  const RigidFitResult r = fitExtrinsic(c, camera());
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.failure.find("degenerate"), std::string::npos) << r.failure;
  EXPECT_FALSE(fitExtrinsic({}, camera()).ok);
}

TEST(CalibRigidFit, IncrementOfZeroIsIdentity) {
  const Eigen::Isometry3d T = trueExtrinsic();
  EXPECT_TRUE(applyIncrement(T, Eigen::Matrix<double, 6, 1>::Zero()).isApprox(T));
}

}  // namespace
}  // namespace semmap::calib

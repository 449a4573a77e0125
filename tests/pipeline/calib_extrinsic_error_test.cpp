#include "pipeline/calib/extrinsic_error.hpp"

#include <gtest/gtest.h>

namespace semmap::calib {
namespace {

Eigen::Isometry3d someExtrinsic() {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() << 0, -1, 0, 0, 0, -1, 1, 0, 0;
  T.translation() = Eigen::Vector3d(0.01, -0.08, -0.27);
  return T;
}

TEST(CalibExtrinsicError, PerturbationSizesAreTheErrors) {
  const Eigen::Isometry3d T = someExtrinsic();
  EXPECT_NEAR(rotationErrorDeg(perturbExtrinsic(T, {2, 0, 0}, {0, 0.1, 0}), T), 2.0, 1e-9);
  EXPECT_NEAR(translationErrorM(perturbExtrinsic(T, {2, 0, 0}, {0, 0.1, 0}), T), 0.1, 1e-12);
  EXPECT_NEAR(rotationErrorDeg(perturbExtrinsic(T, {0, 0, -1.5}, Eigen::Vector3d::Zero()), T), 1.5, 1e-9);
  EXPECT_NEAR(translationErrorM(perturbExtrinsic(T, Eigen::Vector3d::Zero(), {0.03, 0.04, 0}), T), 0.05, 1e-12);
}

TEST(CalibExtrinsicError, IdentityAndSymmetry) {
  const Eigen::Isometry3d T = someExtrinsic();
  const Eigen::Isometry3d U = perturbExtrinsic(T, {0.4, -0.3, 0.7}, {0.02, 0.01, -0.05});
  EXPECT_NEAR(rotationErrorDeg(T, T), 0.0, 1e-9);
  EXPECT_NEAR(translationErrorM(T, T), 0.0, 1e-12);
  EXPECT_NEAR(rotationErrorDeg(T, U), rotationErrorDeg(U, T), 1e-9);
  EXPECT_NEAR(translationErrorM(T, U), translationErrorM(U, T), 1e-12);
}

TEST(CalibExtrinsicError, PerturbationAxesAreTheLidars) {
  // Yaw about the lidar's z moves a point ahead of the lidar sideways (to +y for positive yaw).
  const Eigen::Isometry3d d = perturbation({0, 0, 90}, Eigen::Vector3d::Zero());
  EXPECT_TRUE((d * Eigen::Vector3d(1, 0, 0)).isApprox(Eigen::Vector3d(0, 1, 0), 1e-12));
}

}  // namespace
}  // namespace semmap::calib

#include "pipeline/calib/corner_refine.hpp"

#include <gtest/gtest.h>

namespace semmap::calib {
namespace {

Eigen::Isometry3d pose() {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(0.4, Eigen::Vector3d(0.2, 1.0, 0.3).normalized()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(0.3, -0.2, 4.0);
  return T;
}

TEST(CalibCornerRefine, IdealCornersHaveZeroGeometryResiduals) {
  const TargetSpec spec;
  const TargetCorners c = transformCorners(pose(), modelCorners(spec));
  std::vector<double> r;
  appendGeometryResiduals(c, spec, GeometryTolerances{}, r);
  EXPECT_EQ(r.size(), 24u);
  for (double v : r) EXPECT_NEAR(v, 0.0, 1e-9);
  const GeometryDeviation d = geometryDeviation(c, spec);
  EXPECT_NEAR(d.max_side_error_m, 0.0, 1e-12);
  EXPECT_NEAR(d.max_angle_error_deg, 0.0, 1e-6);
  EXPECT_NEAR(d.standoff_error_m, 0.0, 1e-12);
}

TEST(CalibCornerRefine, RectangleFrameIsTheTargetFrame) {
  const TargetSpec spec;
  const TargetCorners c = transformCorners(pose(), modelCorners(spec));
  const Eigen::Isometry3d bg = rectangleFrame(c, 0);
  EXPECT_TRUE(bg.linear().isApprox(pose().linear(), 1e-9));
  EXPECT_TRUE(bg.translation().isApprox(pose().translation(), 1e-9));
}

TEST(CalibCornerRefine, PullsNoisyCornersOntoTheTargetsShape) {
  const TargetSpec spec;
  const TargetCorners truth = transformCorners(pose(), modelCorners(spec));
  TargetCorners noisy = truth;
  for (int i = 0; i < kNumCorners; ++i) noisy[i] += 0.01 * Eigen::Vector3d(std::sin(3.0 * i), std::cos(5.0 * i), std::sin(i + 0.5));
  // Measurements: each corner observed at its noisy position with σ = 1 cm.
  auto measure = [&](const TargetCorners& c, std::vector<double>& r) {
    for (int i = 0; i < kNumCorners; ++i)
      for (int k = 0; k < 3; ++k) r.push_back((c[i][k] - noisy[i][k]) / 0.01);
  };
  const CornerRefineResult res = refineCorners(noisy, spec, measure);
  EXPECT_GT(res.before.max_side_error_m, 0.005);
  EXPECT_LT(res.after.max_side_error_m, 0.002);
  EXPECT_LT(res.after.max_angle_error_deg, 0.3);
  double before = 0.0, after = 0.0;
  for (int i = 0; i < kNumCorners; ++i) before += (noisy[i] - truth[i]).norm(), after += (res.corners[i] - truth[i]).norm();
  EXPECT_LT(after, before);
  for (const auto& cov : res.covariance) {
    EXPECT_GT(cov.trace(), 0.0);
    EXPECT_GT(cov.determinant(), 0.0);  // positive definite: the refinement constrains every corner
  }
}

}  // namespace
}  // namespace semmap::calib

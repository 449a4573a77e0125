#include "pipeline/projection.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <limits>
#include <random>

namespace semmap {
namespace {

CameraModel camera700() {
  CameraModel c;
  c.K << 700, 0, 600, 0, 700, 180, 0, 0, 1;
  c.width = 1200;
  c.height = 360;
  return c;
}

/// KITTI-like mounting: camera z = lidar x (forward), camera x = -lidar y, camera y = -lidar z.
Eigen::Isometry3d cameraFromLidar(const Eigen::Vector3d& t = Eigen::Vector3d::Zero()) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() << 0, -1, 0, 0, 0, -1, 1, 0, 0;
  T.translation() = t;
  return T;
}

PointMatrix cloudOf(std::initializer_list<Eigen::Vector3f> pts) {
  PointMatrix m(static_cast<Eigen::Index>(pts.size()), 4);
  Eigen::Index i = 0;
  for (const auto& p : pts) m.row(i++) << p.transpose(), 1.0f;
  return m;
}

TEST(Projection, MatchesHandComputedPixels) {
  // (10, 1, 0.5) in the lidar frame is (-1, -0.5, 10) in the camera frame:
  // u = 700 · (-0.1) + 600 = 530, v = 700 · (-0.05) + 180 = 145.
  // With t = (0.2, 0.1, 0): camera (-0.8, -0.4, 10): u = 544, v = 152.
  const PointMatrix cloud = cloudOf({{10, 1, 0.5f}});
  ProjectedPoints p = projectToImage(cloud, camera700(), cameraFromLidar(), ProjectionOptions{});
  ASSERT_EQ(p.size(), 1u);
  EXPECT_NEAR(p.uv_px[0].x(), 530.0f, 1e-3f);
  EXPECT_NEAR(p.uv_px[0].y(), 145.0f, 1e-3f);
  EXPECT_NEAR(p.depth_m[0], 10.0f, 1e-5f);
  p = projectToImage(cloud, camera700(), cameraFromLidar({0.2, 0.1, 0}), ProjectionOptions{});
  ASSERT_EQ(p.size(), 1u);
  EXPECT_NEAR(p.uv_px[0].x(), 544.0f, 1e-3f);
  EXPECT_NEAR(p.uv_px[0].y(), 152.0f, 1e-3f);
}

TEST(Projection, DropsPointsBehindOutsideTooNearOrNotFinite) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const PointMatrix cloud = cloudOf({{10, 1, 0.5f},    // in view
                                     {-10, 1, 0.5f},   // behind
                                     {10, -20, 0},     // far right of the image
                                     {0.3f, 0, 0},     // nearer than min_depth_m
                                     {nan, 0, 0},      // not finite
                                     {20, -2, -1}});   // in view
  ProjectionOptions options;
  const ProjectedPoints p = projectToImage(cloud, camera700(), cameraFromLidar(), options);
  ASSERT_EQ(p.size(), 2u);
  EXPECT_EQ(p.index, (std::vector<std::uint32_t>{0, 5}));
  options.max_depth_m = 15;
  EXPECT_EQ(projectToImage(cloud, camera700(), cameraFromLidar(), options).index, (std::vector<std::uint32_t>{0}));
}

TEST(Projection, CullingIsConservativeAndDropsFarOutsidePoints) {
  std::mt19937 rng(2);
  std::uniform_real_distribution<float> xy(-40, 40), z(-3, 3);
  PointMatrix cloud(20000, 4);
  for (Eigen::Index i = 0; i < cloud.rows(); ++i) cloud.row(i) << xy(rng), xy(rng), z(rng), 0.0f;
  const auto T = cameraFromLidar({0.05, -0.08, -0.27});
  const ProjectionOptions options;
  const ProjectedPoints visible = projectToImage(cloud, camera700(), T, options);
  for (const double margin : {0.0, 2.0}) {
    const auto kept = cullToFrustum(cloud, camera700(), T, options, margin);
    EXPECT_TRUE(std::is_sorted(kept.begin(), kept.end()));
    EXPECT_TRUE(std::includes(kept.begin(), kept.end(), visible.index.begin(), visible.index.end()))
        << "margin " << margin;
    // Every kept point lies within `margin` of the frustum: behind the camera means z > -margin.
    for (const auto r : kept) {
      const Eigen::Vector3d p = T * cloud.row(r).head<3>().transpose().cast<double>();
      EXPECT_GT(p.z(), options.min_depth_m - margin - 1e-6);
    }
    if (margin == 0.0) {
      EXPECT_EQ(kept.size(), visible.size());
    }
  }
  EXPECT_LT(cullToFrustum(cloud, camera700(), T, options, 2.0).size(), static_cast<std::size_t>(cloud.rows()) / 2);
}

TEST(Projection, OptionsValidation) {
  ProjectionOptions o;
  std::string why;
  EXPECT_TRUE(o.isValid(&why));
  o.min_depth_m = -1;
  EXPECT_FALSE(o.isValid(&why));
  EXPECT_NE(why.find("min_depth_m"), std::string::npos);
  o = ProjectionOptions{};
  o.max_depth_m = 0.2;
  EXPECT_FALSE(o.isValid(&why));
  EXPECT_NE(why.find("max_depth_m"), std::string::npos);
}

}  // namespace
}  // namespace semmap

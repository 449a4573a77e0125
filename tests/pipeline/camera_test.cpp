#include "pipeline/camera.hpp"

#include <gtest/gtest.h>

#include <random>

namespace semmap {
namespace {

CameraModel kittiLike() {
  CameraModel c;
  c.K << 721.5377, 0, 609.5593, 0, 721.5377, 172.854, 0, 0, 1;
  c.width = 1242;
  c.height = 375;
  return c;
}

TEST(CameraModel, ProjectUnprojectRoundTrip) {
  const CameraModel cam = kittiLike();
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> u(0, 1242), v(0, 375), z(0.5, 80);
  for (int i = 0; i < 1000; ++i) {
    const Eigen::Vector2d uv(u(rng), v(rng));
    const double depth = z(rng);
    Eigen::Vector2d back;
    ASSERT_TRUE(cam.project(cam.unproject(uv, depth), &back));
    EXPECT_NEAR((back - uv).norm(), 0.0, 1e-9);
  }
}

TEST(CameraModel, BehindOrNanIsNotProjected) {
  const CameraModel cam = kittiLike();
  Eigen::Vector2d uv(-1, -1);
  EXPECT_FALSE(cam.project({0, 0, -1}, &uv));
  EXPECT_FALSE(cam.project({0, 0, 0.05}, &uv));
  EXPECT_FALSE(cam.project({std::nan(""), 0, 5}, &uv));
  EXPECT_EQ(uv, Eigen::Vector2d(-1, -1));
}

TEST(CameraModel, FrustumMatchesImageBounds) {
  const CameraModel cam = kittiLike();
  EXPECT_TRUE(cam.inFrustum({0, 0, 10}));
  EXPECT_FALSE(cam.inFrustum({100, 0, 10}));
  EXPECT_FALSE(cam.inFrustum({0, 0, -10}));
  // Margin shrinks the accepted area.
  const Eigen::Vector3d near_edge = cam.unproject({2.0, 100.0}, 10.0);
  EXPECT_TRUE(cam.inFrustum(near_edge));
  EXPECT_FALSE(cam.inFrustum(near_edge, 7.0));
}

TEST(CameraModel, ValidityNamesTheProblem) {
  CameraModel c = kittiLike();
  std::string why;
  EXPECT_TRUE(c.isValid(&why));
  c.K(0, 0) = -1;
  EXPECT_FALSE(c.isValid(&why));
  EXPECT_NE(why.find("focal"), std::string::npos);
  c = kittiLike();
  c.width = 0;
  EXPECT_FALSE(c.isValid(&why));
}

TEST(CameraModel, DistortionMovesOffAxisPointsOnly) {
  CameraModel c = kittiLike();
  c.distortion << -0.3, 0.1, 0, 0, 0;
  Eigen::Vector2d centre, off, off_undist;
  ASSERT_TRUE(c.project({0, 0, 10}, &centre));
  EXPECT_NEAR(centre.x(), c.K(0, 2), 1e-9);
  ASSERT_TRUE(c.project({3, 1, 10}, &off));
  ASSERT_TRUE(kittiLike().project({3, 1, 10}, &off_undist));
  EXPECT_GT((off - off_undist).norm(), 1.0);
}

}  // namespace
}  // namespace semmap

#include "drivers/overlay.hpp"

#include <gtest/gtest.h>

#include "drivers/source.hpp"
#include "tests/common/test_data.hpp"
#include "tests/drivers/fixture_files.hpp"

namespace semmap {
namespace {
using test::expectError;

/// A 40×30 grey image seen by a camera looking along the lidar's +x, one point straight ahead.
Frame oneAheadPoint(float x_m) {
  Frame f;
  f.id = "synthetic";
  f.image_bgr = cv::Mat(30, 40, CV_8UC3, cv::Scalar(0, 0, 0));
  f.camera.K << 20, 0, 19.5, 0, 20, 14.5, 0, 0, 1;
  f.camera.width = 40;
  f.camera.height = 30;
  // Camera (x right, y down, z forward) from lidar (x forward, y left, z up).
  Eigen::Matrix3d R;
  R << 0, -1, 0, 0, 0, -1, 1, 0, 0;
  f.T_camera_lidar.linear() = R;
  f.points_lidar.resize(2, 4);
  f.points_lidar << x_m, 0, 0, 0.5f, -5, 0, 0, 0.5f;  // second point is behind the camera
  f.point_labels = {ClassSet::defaultSet().find("vehicle").value(), kIgnored};
  return f;
}

TEST(Overlay, ParsesColourModes) {
  EXPECT_EQ(parseDotColor("depth", "--color"), DotColor::kDepth);
  EXPECT_EQ(parseDotColor("label", "--color"), DotColor::kLabel);
  EXPECT_EQ(parseDotColor("intensity", "--color"), DotColor::kIntensity);
  expectError([] { parseDotColor("rainbow", "--color"); }, ErrorKind::kInvalidArgument, "--color");
}

TEST(Overlay, ProjectionDrawsThePointAtItsPixelInItsClassColour) {
  const Frame f = oneAheadPoint(10.0f);
  OverlayOptions options;
  options.color = DotColor::kLabel;
  options.dot_radius_px = 0;
  const Rendering r = renderProjection(f, options, ClassSet::defaultSet());
  EXPECT_EQ(r.kind, "projection");
  EXPECT_EQ(r.points_drawn, 1u);  // the one behind the camera is culled
  const Rgb c = ClassSet::defaultSet().info(f.point_labels[0]).color;
  // The principal point (19.5, 14.5) rounds to pixel (20, 15) — rounding half away from zero.
  EXPECT_EQ(r.image_bgr.at<cv::Vec3b>(15, 20), cv::Vec3b(c.b, c.g, c.r));
  EXPECT_EQ(cv::countNonZero(r.image_bgr.reshape(1)), 3 - (c.b == 0) - (c.g == 0) - (c.r == 0));
}

TEST(Overlay, DepthColourRunsFromNearRedToFarBlue) {
  OverlayOptions options;
  options.dot_radius_px = 0;
  const cv::Vec3b near = renderProjection(oneAheadPoint(2.0f), options, ClassSet::defaultSet()).image_bgr.at<cv::Vec3b>(15, 20);
  const cv::Vec3b far = renderProjection(oneAheadPoint(45.0f), options, ClassSet::defaultSet()).image_bgr.at<cv::Vec3b>(15, 20);
  EXPECT_GT(near[2], near[0]);  // BGR: red dominates near
  EXPECT_GT(far[0], far[2]);    // blue dominates far
}

TEST(Overlay, LabelModeNeedsLabels) {
  Frame f = oneAheadPoint(10.0f);
  f.point_labels.clear();
  OverlayOptions options;
  options.color = DotColor::kLabel;
  expectError([&] { renderProjection(f, options, ClassSet::defaultSet()); }, ErrorKind::kInvalidArgument, "no point labels");
}

TEST(Overlay, BirdsEyePutsForwardUp) {
  Frame f = oneAheadPoint(10.0f);
  f.image_bgr.release();
  OverlayOptions options;
  options.birdseye_range_m = 20.0;
  options.birdseye_m_per_px = 0.5;
  const Rendering r = renderFrame(f, options, ClassSet::defaultSet());
  EXPECT_EQ(r.kind, "birdseye");
  EXPECT_EQ(r.image_bgr.cols, 81);
  EXPECT_EQ(r.points_drawn, 2u);
  // 10 m ahead = 20 px above the centre (40, 40); 5 m behind = 10 px below.
  EXPECT_NE(r.image_bgr.at<cv::Vec3b>(20, 40), r.image_bgr.at<cv::Vec3b>(21, 41));
  const cv::Vec3b background = r.image_bgr.at<cv::Vec3b>(3, 3);
  EXPECT_NE(r.image_bgr.at<cv::Vec3b>(20, 40), background);
  EXPECT_NE(r.image_bgr.at<cv::Vec3b>(50, 40), background);
}

TEST(Overlay, RendersEveryTinyFixture) {
  for (const char* path : {"kitti-raw/2011_09_26/2011_09_26_drive_0052_sync", "semantic-kitti", "kitti-object", "camvid",
                           "label-images", "pointcloud"}) {
    const Frame f = openSource(test::fixture(path))->frame(0);
    const Rendering r = renderFrame(f, OverlayOptions{}, ClassSet::defaultSet());
    EXPECT_FALSE(r.image_bgr.empty()) << path;
    EXPECT_GT(r.points_drawn, 0u) << path << " (" << r.kind << ")";
  }
}

}  // namespace
}  // namespace semmap

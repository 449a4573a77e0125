#include "pipeline/calib/image_target.hpp"

#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

namespace semmap::calib {
namespace {

CameraModel camera() {
  CameraModel c;
  c.K << 450, 0, 319.5, 0, 450, 179.5, 0, 0, 1;
  c.width = 640;
  c.height = 360;
  return c;
}

Eigen::Isometry3d targetPose(double roll_deg, double yaw_deg) {
  // In the camera frame: x right, y down, z forward; the target faces the camera (its z to −z).
  Eigen::Matrix3d base;
  base << 1, 0, 0, 0, -1, 0, 0, 0, -1;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = base * Eigen::AngleAxisd(yaw_deg * M_PI / 180, Eigen::Vector3d::UnitY()).toRotationMatrix() *
               Eigen::AngleAxisd(roll_deg * M_PI / 180, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(0.3, 0.1, 4.5);
  return T;
}

/// The target drawn 8× supersampled (polygons with sub-pixel vertices), box-filtered down,
/// blurred and noisy. A low-resolution pixel centre u sits at 8u + 3.5 in the fine image.
cv::Mat render(const TargetSpec& spec, const Eigen::Isometry3d& T_camera_target, const CameraModel& cam, bool with_target) {
  constexpr int kSuper = 8;
  cv::Mat fine(cam.height * kSuper, cam.width * kSuper, CV_8UC3,
               cv::Scalar(spec.surround_colour.b, spec.surround_colour.g, spec.surround_colour.r));
  if (with_target) {
    const TargetCorners c = transformCorners(T_camera_target, modelCorners(spec));
    for (int rect = 0; rect < 2; ++rect) {
      std::vector<cv::Point> poly;
      for (int k = 0; k < 4; ++k) {
        Eigen::Vector2d uv;
        cam.project(c[cornerIndex(rect, k)], &uv);
        const Eigen::Vector2d f = kSuper * uv + Eigen::Vector2d::Constant(0.5 * (kSuper - 1));
        poly.emplace_back(static_cast<int>(std::lround(f.x() * 16)), static_cast<int>(std::lround(f.y() * 16)));
      }
      const Bgr col = rect == 0 ? spec.background_colour : spec.foreground_colour;
      cv::fillConvexPoly(fine, poly, cv::Scalar(col.b, col.g, col.r), cv::LINE_8, 4);
    }
  }
  cv::Mat img;
  cv::resize(fine, img, cv::Size(cam.width, cam.height), 0, 0, cv::INTER_AREA);
  cv::GaussianBlur(img, img, cv::Size(0, 0), 0.6);
  cv::Mat noise(img.size(), CV_16SC3);
  cv::randn(noise, 0, 2);
  cv::Mat out;
  img.convertTo(out, CV_16SC3);
  out += noise;
  out.convertTo(out, CV_8UC3);
  return out;
}

TEST(CalibImageTarget, FindsSubPixelCornersAndTheirPose) {
  const TargetSpec spec;
  const CameraModel cam = camera();
  for (const auto& T : {targetPose(15, 20), targetPose(-25, -30), targetPose(0, 0)}) {
    const ImageTargetResult r = detectImageTarget(render(spec, T, cam, true), cam, spec);
    ASSERT_TRUE(r.ok) << r.failure;
    const TargetCorners truth = transformCorners(T, modelCorners(spec));
    for (int i = 0; i < kNumCorners; ++i) {
      Eigen::Vector2d uv;
      cam.project(truth[i], &uv);
      EXPECT_LT((r.corners_px[i] - uv).norm(), 0.3) << "corner " << i;
      // Depth comes from the apparent size (~120 px here): 0.1 px of size is ~4 mm of depth.
      EXPECT_LT((r.corners[i] - truth[i]).norm(), 0.02) << "corner " << i;
    }
    EXPECT_GT(r.edge_samples, 200);
    EXPECT_LT(r.reprojection_rms_px, 0.5);
  }
}

TEST(CalibImageTarget, NoTargetIsAClearFailure) {
  const TargetSpec spec;
  const ImageTargetResult r = detectImageTarget(render(spec, targetPose(10, 0), camera(), false), camera(), spec);
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.failure.find("image:"), std::string::npos);
  EXPECT_FALSE(detectImageTarget(cv::Mat(), camera(), spec).ok);
}

TEST(CalibImageTarget, TargetCutByTheImageBorderIsRejected) {
  const TargetSpec spec;
  Eigen::Isometry3d T = targetPose(10, 0);
  T.translation().x() = 3.6;  // partly out of view
  const ImageTargetResult r = detectImageTarget(render(spec, T, camera(), true), camera(), spec);
  EXPECT_FALSE(r.ok);
}

TEST(CalibImageTarget, HomographyPoseRoundTrip) {
  const Eigen::Isometry3d T = targetPose(12, -18);
  const Eigen::Vector2d size(1.2, 0.9);
  const Eigen::Vector3d local[4] = {{-0.6, 0.45, 0}, {0.6, 0.45, 0}, {0.6, -0.45, 0}, {-0.6, -0.45, 0}};
  std::array<Eigen::Vector2d, 4> x;
  for (int k = 0; k < 4; ++k) x[k] = (T * local[k]).hnormalized();
  Eigen::Isometry3d est;
  ASSERT_TRUE(rectanglePoseFromHomography(x, size, &est));
  EXPECT_TRUE(est.isApprox(T, 1e-9));
}

TEST(CalibImageTarget, UndistortInvertsProjection) {
  CameraModel cam = camera();
  cam.distortion << -0.3, 0.1, 0.001, -0.0005, 0.0;
  const Eigen::Vector3d p(0.4, -0.25, 1.0);
  Eigen::Vector2d uv;
  ASSERT_TRUE(cam.project(p, &uv));
  EXPECT_LT((undistortPixel(cam, uv) - p.head<2>()).norm(), 1e-7);
}

}  // namespace
}  // namespace semmap::calib

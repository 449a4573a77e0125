#include "drivers/sim/render.hpp"

#include <gtest/gtest.h>

#include "drivers/sim/materials.hpp"

namespace semmap::sim {
namespace {

CameraModel smallCamera() {
  CameraModel c;
  c.width = 160;
  c.height = 120;
  c.K << 100, 0, 79.5, 0, 100, 59.5, 0, 0, 1;
  return c;
}

/// Camera 1.5 m above the origin looking along world +x (camera z), image right = world -y.
Eigen::Isometry3d cameraLookingEast() {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  Eigen::Matrix3d R;
  R.col(0) = Eigen::Vector3d(0, -1, 0);  // camera x (right)
  R.col(1) = Eigen::Vector3d(0, 0, -1);  // camera y (down)
  R.col(2) = Eigen::Vector3d(1, 0, 0);   // camera z (forward)
  T.linear() = R;
  T.translation() = Eigen::Vector3d(0, 0, 1.5);
  return T;
}

Scene wallAhead() {
  std::vector<Primitive> prims{makeBox({10, 0, 1.5}, {0.5, 2, 1}, 0.0, Material::kBrick)};
  prims[0].tint = Eigen::Vector3f(0.56f, 0.26f, 0.18f);
  prims[0].u_offset = 2.0;
  return Scene(std::move(prims));
}

TEST(SimRender, LabelsFollowTheGeometry) {
  const Scene scene = wallAhead();
  RenderParams params;
  params.image_noise = 0.0;
  Rng rng(1);
  const RenderedImage img = renderCamera(scene, 3, smallCamera(), cameraLookingEast(), params, rng);
  ASSERT_EQ(img.bgr.type(), CV_8UC3);
  ASSERT_EQ(img.labels.type(), CV_8UC1);
  ASSERT_EQ(img.bgr.rows, 120);
  ASSERT_EQ(img.bgr.cols, 160);
  // The wall (9.5 m away, 4 m wide, from 0.5 m to 2.5 m) covers ±21 px around the centre
  // horizontally and from 10.5 px above to 10.5 px below it.
  EXPECT_EQ(img.labels.at<std::uint8_t>(60, 80), materialClass(Material::kBrick).value);
  EXPECT_EQ(img.labels.at<std::uint8_t>(52, 62), materialClass(Material::kBrick).value);
  EXPECT_EQ(img.labels.at<std::uint8_t>(5, 80), kIgnored.value) << "sky";
  EXPECT_EQ(img.labels.at<std::uint8_t>(115, 80), materialClass(Material::kField).value) << "ground";
  EXPECT_EQ(img.labels.at<std::uint8_t>(50, 10), kIgnored.value) << "beside the wall, above the horizon";
  EXPECT_EQ(img.labels.at<std::uint8_t>(61, 10), materialClass(Material::kField).value) << "just below it";
  // Brick is redder than the sky is.
  const cv::Vec3b brick = img.bgr.at<cv::Vec3b>(60, 80), sky = img.bgr.at<cv::Vec3b>(5, 80);
  EXPECT_GT(brick[2], brick[0]);
  EXPECT_GT(sky[0], sky[2]);
}

TEST(SimRender, NoiseChangesPixelsButNotLabelsAndIsReproducible) {
  const Scene scene = wallAhead();
  RenderParams clean, noisy;
  clean.image_noise = 0.0;
  noisy.image_noise = 5.0;
  Rng r1(9), r2(9), r3(9);
  const RenderedImage a = renderCamera(scene, 3, smallCamera(), cameraLookingEast(), clean, r1);
  const RenderedImage b = renderCamera(scene, 3, smallCamera(), cameraLookingEast(), noisy, r2);
  const RenderedImage c = renderCamera(scene, 3, smallCamera(), cameraLookingEast(), noisy, r3);
  EXPECT_EQ(cv::norm(a.labels, b.labels, cv::NORM_INF), 0.0);
  EXPECT_GT(cv::norm(a.bgr, b.bgr, cv::NORM_L1), 0.0);
  EXPECT_EQ(cv::norm(b.bgr, c.bgr, cv::NORM_INF), 0.0) << "same random state, same image";
  // The noise has about the requested spread.
  cv::Mat diff;
  cv::Mat af, bf;
  a.bgr.convertTo(af, CV_32F);
  b.bgr.convertTo(bf, CV_32F);
  cv::subtract(bf, af, diff);
  cv::Scalar mean, stddev;
  cv::meanStdDev(diff.reshape(1), mean, stddev);
  EXPECT_NEAR(stddev[0], 5.0, 0.5);
}

TEST(SimRender, ShadowsDarkenTheGround) {
  // A tall wall to the north-west of a patch of ground with the sun behind it.
  std::vector<Primitive> prims{makeBox({8, 3, 5}, {0.5, 3, 5}, 0.0, Material::kConcrete)};
  const Scene scene(std::move(prims));
  RenderParams params;
  params.image_noise = 0.0;
  params.sun_dir_world = Eigen::Vector3d(1, 0, 1).normalized();  // low in the east, behind the wall
  Rng rng(1);
  const RenderedImage lit = [&] {
    RenderParams p = params;
    p.shadows = false;
    Rng r(1);
    return renderCamera(scene, 3, smallCamera(), cameraLookingEast(), p, r);
  }();
  const RenderedImage shaded = renderCamera(scene, 3, smallCamera(), cameraLookingEast(), params, rng);
  // Ground just in front of the wall (right of the image centre is world -y; the wall spans
  // y ∈ [0, 6], the left half of the image) is in its shadow.
  const int u = 55, v = 100;
  ASSERT_EQ(shaded.labels.at<std::uint8_t>(v, u), materialClass(Material::kField).value);
  const cv::Vec3b a = lit.bgr.at<cv::Vec3b>(v, u), b = shaded.bgr.at<cv::Vec3b>(v, u);
  EXPECT_LT(b[0] + b[1] + b[2], 0.8 * (a[0] + a[1] + a[2]));
}

TEST(SimRender, SkyIsBlueAboveAndPaleAtTheHorizon) {
  const Eigen::Vector3d sun = Eigen::Vector3d(0, 1, 1).normalized();
  const Eigen::Vector3f zenith = skyColour(Eigen::Vector3d(0.01, 0, 1).normalized(), sun);
  const Eigen::Vector3f horizon = skyColour(Eigen::Vector3d(1, 0, 0.001).normalized(), sun);
  EXPECT_GT(zenith.z(), zenith.x());
  EXPECT_GT(horizon.x(), 0.7f);
  EXPECT_TRUE((zenith.array() <= 1.0f).all() && (horizon.array() >= 0.0f).all());
}

}  // namespace
}  // namespace semmap::sim

#include "drivers/kitti_object.hpp"

#include <gtest/gtest.h>

#include "tests/common/test_data.hpp"
#include "tests/drivers/fixture_files.hpp"

namespace semmap {
namespace {
namespace fs = std::filesystem;
using test::expectError;

ClassId vehicle() { return ClassSet::defaultSet().find("vehicle").value(); }

TEST(KittiObject, BoxContainmentGeometry) {
  ObjectBox box;
  box.type = "Car";
  box.dimensions_m = {1.5, 1.8, 4.0};  // h, w, l
  box.location_rect_m = {2.0, 1.6, 20.0};
  box.rotation_y_rad = M_PI / 2;  // length along the camera's −z / +z axis
  EXPECT_TRUE(box.contains({2.0, 1.0, 20.0}));
  EXPECT_TRUE(box.contains({2.0, 1.0, 21.9}));   // along the length (rotated onto z)
  EXPECT_FALSE(box.contains({2.0, 1.0, 22.1}));
  EXPECT_FALSE(box.contains({3.5, 1.0, 20.0}));  // beyond half the width (rotated onto x)
  EXPECT_FALSE(box.contains({2.0, 1.7, 20.0}));  // below the bottom face (y down)
  EXPECT_FALSE(box.contains({2.0, 0.0, 20.0}));  // above the roof
  EXPECT_TRUE(box.isVehicle());
  box.type = "Cyclist";
  EXPECT_FALSE(box.isVehicle());
}

TEST(KittiObject, TinyFrameLabelsCarPointsAsVehicle) {
  const auto source = openKittiObject(test::fixture("kitti-object"), {});
  const SourceInfo& info = source->info();
  EXPECT_EQ(info.format, "kitti-object");
  ASSERT_EQ(info.frames, 1u);
  EXPECT_TRUE(info.has_point_labels);
  const Frame f = source->frame(0);
  EXPECT_EQ(f.id, "000002");
  EXPECT_EQ(f.camera.width, 64);
  const fs::path split = test::fixture("kitti-object/training");
  const auto boxes = readKittiObjectLabels(split / "label_2/000002.txt");
  ASSERT_EQ(boxes.size(), 2u);
  EXPECT_TRUE(boxes[1].isDontCare());
  const auto calib = readKittiObjectCalibration(split / "calib/000002.txt");
  const auto inside = pointsInBox(f.points_lidar, boxes[0], calib.T_rect_velo);
  ASSERT_FALSE(inside.empty());
  std::size_t vehicles = 0;
  for (const ClassId c : f.point_labels) {
    vehicles += c == vehicle() ? 1 : 0;
    EXPECT_TRUE(c == vehicle() || c == kIgnored);
  }
  EXPECT_EQ(vehicles, inside.size());
  for (const std::size_t i : inside) EXPECT_EQ(f.point_labels[i], vehicle());
}

TEST(KittiObject, ProjectionEqualsDevkitFormula) {
  const fs::path split = test::fixture("kitti-object/training");
  const Frame f = openKittiObject(split, {})->frame(0);
  const auto calib = readKittiObjectCalibration(split / "calib/000002.txt");
  for (Eigen::Index i = 0; i < f.points_lidar.rows(); ++i) {
    const Eigen::Vector3d X = f.points_lidar.row(i).head<3>().cast<double>().transpose();
    const Eigen::Vector3d devkit = calib.P2 * (calib.T_rect_velo * X).homogeneous();
    const Eigen::Vector3d ours = f.camera.K * (f.T_camera_lidar * X);
    EXPECT_LT((ours - devkit).norm(), 1e-9 * (1.0 + devkit.norm()));
  }
}

TEST(KittiObject, RealCarPointsProjectInsideTheirBoxes) {
  SEMMAP_SHARED_OR_SKIP(root, "kitti-object");
  const auto source = openKittiObject(root, {});
  const fs::path split = source->info().path;
  ASSERT_EQ(source->size(), 3u);
  constexpr double kMarginPx = 3.0;  // label boxes are hand-drawn
  std::size_t cars = 0;
  for (std::size_t i = 0; i < source->size(); ++i) {
    const Frame f = source->frame(i);
    const auto calib = readKittiObjectCalibration(split / "calib" / (f.id + ".txt"));
    for (const ObjectBox& box : readKittiObjectLabels(split / "label_2" / (f.id + ".txt"))) {
      if (box.type != "Car") continue;
      const auto inside = pointsInBox(f.points_lidar, box, calib.T_rect_velo);
      if (inside.empty()) continue;  // far or occluded cars may carry no returns
      std::size_t in_2d = 0;
      for (const std::size_t k : inside) {
        Eigen::Vector2d uv;
        const Eigen::Vector3d X = f.points_lidar.row(static_cast<Eigen::Index>(k)).head<3>().cast<double>().transpose();
        if (!f.camera.project(f.T_camera_lidar * X, &uv)) continue;
        in_2d += uv.x() >= box.box2d_px[0] - kMarginPx && uv.x() <= box.box2d_px[2] + kMarginPx &&
                 uv.y() >= box.box2d_px[1] - kMarginPx && uv.y() <= box.box2d_px[3] + kMarginPx;
      }
      EXPECT_GE(static_cast<double>(in_2d), 0.95 * static_cast<double>(inside.size()))
          << f.id << " car at " << box.location_rect_m.transpose() << ": " << in_2d << " of " << inside.size();
      ++cars;
    }
  }
  EXPECT_EQ(cars, 2u);  // 000001 and 000002 each hold one Car with returns
}

TEST(KittiObject, RealImagesKeepTheirOwnSize) {
  SEMMAP_SHARED_OR_SKIP(root, "kitti-object");
  const auto source = openKittiObject(root, {});
  const Frame f0 = source->frame(0), f1 = source->frame(1);
  EXPECT_EQ(f0.camera.width, 1224);  // SOURCE.md: 000000 is 1224×370
  EXPECT_EQ(f0.camera.height, 370);
  EXPECT_EQ(f1.camera.width, 1242);
  EXPECT_EQ(f1.camera.height, 375);
  EXPECT_EQ(f1.points_lidar.rows(), 120268);
}

TEST(KittiObject, MalformedLabelsAndLayouts) {
  const fs::path root = test::copyFixture("kitti-object", "object-bad");
  const fs::path label = root / "training/label_2/000002.txt";
  test::writeText(label, "Car 0.00 0 -1.67 10.39 7.13 53.07 40.39 1.41 1.58 4.36 3.18 2.27\n");
  expectError([&] { readKittiObjectLabels(label); }, ErrorKind::kCorrupt, "000002.txt:1");
  test::writeText(label, "Car 0.00 0 -1.67 10.39 7.13 53.07 40.39 -1.41 1.58 4.36 3.18 2.27 34.38 -1.58\n");
  expectError([&] { readKittiObjectLabels(label); }, ErrorKind::kCorrupt, "negative 3D box");
  test::writeText(label, "Car 0.00 0 -1.67 53.07 7.13 10.39 40.39 1.41 1.58 4.36 3.18 2.27 34.38 -1.58\n");
  expectError([&] { readKittiObjectLabels(label); }, ErrorKind::kCorrupt, "right < left");
  test::writeText(label, "Car 0.00 0 -1.67 ten 7.13 53.07 40.39 1.41 1.58 4.36 3.18 2.27 34.38 -1.58\n");
  const auto source = openKittiObject(root, {});
  expectError([&] { source->frame(0); }, ErrorKind::kCorrupt, "'ten' is not a number");
  fs::remove(root / "training/calib/000002.txt");
  expectError([&] { openKittiObject(root, {}); }, ErrorKind::kCorrupt, "mismatched frames");
}

}  // namespace
}  // namespace semmap

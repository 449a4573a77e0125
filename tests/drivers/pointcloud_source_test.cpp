#include "drivers/pointcloud_source.hpp"

#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>

#include "drivers/extrinsic.hpp"
#include "tests/common/test_data.hpp"
#include "tests/drivers/fixture_files.hpp"

namespace semmap {
namespace {
namespace fs = std::filesystem;
using test::expectError;

TEST(PointCloudSource, FolderOfClouds) {
  const auto source = openPointCloud(test::fixture("pointcloud"), {});
  EXPECT_EQ(source->info().format, "pointcloud");
  ASSERT_EQ(source->size(), 2u);
  EXPECT_TRUE(source->info().has_images);  // of the first frame
  const Frame scan = source->frame(0), second = source->frame(1);
  EXPECT_EQ(scan.id, "scan");
  EXPECT_EQ(second.id, "second");
  EXPECT_TRUE(scan.hasImage());
  EXPECT_FALSE(second.hasImage());
  const CalibrationFile calibration = readCalibrationFile(test::fixture("pointcloud/scan.calib"));
  EXPECT_TRUE(scan.T_camera_lidar.matrix() == calibration.T_camera_lidar.matrix());
  EXPECT_EQ(scan.camera.width, 64);
  EXPECT_FALSE(source->pose(0));
  // Most of the fixture's points are in view of its camera.
  std::size_t visible = 0;
  for (Eigen::Index i = 0; i < scan.points_lidar.rows(); ++i)
    visible += scan.camera.inFrustum(scan.T_camera_lidar * Eigen::Vector3d(scan.points_lidar.row(i).head<3>().cast<double>().transpose()));
  EXPECT_GT(visible, static_cast<std::size_t>(scan.points_lidar.rows()) / 2);
}

TEST(PointCloudSource, SingleFile) {
  const auto source = openPointCloud(test::fixture("pointcloud/scan.pcd"), {});
  ASSERT_EQ(source->size(), 1u);
  EXPECT_TRUE(source->frame(0).hasImage());
}

TEST(PointCloudSource, CalibrationRules) {
  {
    const fs::path dir = test::copyFixture("pointcloud", "pc-no-calib");
    fs::remove(dir / "scan.calib");
    expectError([&] { openPointCloud(dir, {}); }, ErrorKind::kNotFound, "no calibration");
    OpenOptions options;
    options.calib_dir = test::fixture("pointcloud");
    EXPECT_TRUE(openPointCloud(dir, options)->frame(0).hasImage());
  }
  {
    const fs::path dir = test::copyFixture("pointcloud", "pc-two-calib");
    fs::copy_file(dir / "scan.calib", dir / "other.calib");
    EXPECT_NO_THROW(openPointCloud(dir / "scan.pcd", {}));  // same-stem file wins
    expectError([&] { openPointCloud(dir / "second.ply", {}); }, ErrorKind::kCorrupt, "several *.calib");
  }
  {
    const fs::path dir = test::copyFixture("pointcloud", "pc-size");
    cv::imwrite((dir / "scan.png").string(), cv::Mat(10, 12, CV_8UC3, cv::Scalar::all(9)));
    expectError([&] { openPointCloud(dir, {}); }, ErrorKind::kCorrupt, "image_size is 64x48");
  }
  {
    const fs::path dir = test::copyFixture("pointcloud", "pc-dup");
    fs::copy_file(dir / "second.ply", dir / "scan.ply");
    expectError([&] { openPointCloud(dir, {}); }, ErrorKind::kCorrupt, "share the stem");
  }
  expectError([&] { openPointCloud(test::tempDir("pc-empty"), {}); }, ErrorKind::kNotFound, "no .pcd");
}

}  // namespace
}  // namespace semmap

#include "drivers/kitti_raw.hpp"

#include <gtest/gtest.h>

#include "drivers/dataset_files.hpp"
#include "drivers/extrinsic.hpp"
#include "drivers/kitti_calib.hpp"
#include "drivers/oxts.hpp"
#include "drivers/source.hpp"
#include "tests/common/test_data.hpp"
#include "tests/drivers/fixture_files.hpp"

namespace semmap {
namespace {
namespace fs = std::filesystem;
using test::expectError;

const char* kTinyDay = "kitti-raw/2011_09_26";
const char* kTinyDrive = "kitti-raw/2011_09_26/2011_09_26_drive_0052_sync";

/// The devkit's projection P_rect_02 · R_rect_00 · [R|T] · X, computed from the files' raw numbers.
Eigen::Vector2d devkitPixel(const fs::path& day, const Eigen::Vector3d& X_velo) {
  const KittiCalibFile cam = KittiCalibFile::read(day / "calib_cam_to_cam.txt");
  const KittiCalibFile velo = KittiCalibFile::read(day / "calib_velo_to_cam.txt");
  Eigen::Matrix4d R_rect = Eigen::Matrix4d::Identity();
  R_rect.topLeftCorner<3, 3>() = cam.matrix3x3("R_rect_00");
  Eigen::Matrix4d Rt = Eigen::Matrix4d::Identity();
  Rt.topLeftCorner<3, 3>() = velo.matrix3x3("R");
  Rt.topRightCorner<3, 1>() = velo.vector3("T");
  const Eigen::Vector3d u = cam.matrix3x4("P_rect_02") * R_rect * Rt * X_velo.homogeneous();
  return u.hnormalized();
}

TEST(KittiRaw, TinyDriveFramesByFileNumber) {
  const auto source = openKittiRaw(test::fixture(kTinyDrive), {});
  const SourceInfo& info = source->info();
  EXPECT_EQ(info.format, "kitti-raw");
  ASSERT_EQ(info.frames, 2u);
  EXPECT_TRUE(info.has_images && info.has_scans && info.has_poses);
  EXPECT_EQ(info.pose_source, "oxts");
  EXPECT_EQ(info.image_width, 64);
  EXPECT_EQ(info.image_height, 48);

  const auto stamps = readKittiTimestamps(test::fixture(kTinyDrive) + "/oxts/timestamps.txt");
  const Frame f0 = source->frame(0), f1 = source->frame(1);
  EXPECT_EQ(f0.id, "0000000000");
  EXPECT_EQ(f1.id, "0000000003");  // the drive holds frames 0 and 3: line 3 of the timestamps
  EXPECT_EQ(f0.stamp_ns, stamps[0]);
  EXPECT_EQ(f1.stamp_ns, stamps[3]);
  EXPECT_EQ(f0.image_bgr.size(), cv::Size(64, 48));
  EXPECT_EQ(f0.camera.width, 64);
  std::string why;
  EXPECT_TRUE(f0.camera.isValid(&why)) << why;
  EXPECT_EQ(static_cast<std::uintmax_t>(f0.points_lidar.rows()) * 16u,
            fs::file_size(test::fixture(kTinyDrive) + "/velodyne_points/data/0000000000.bin"));
  ASSERT_TRUE(f0.pose && f1.pose);
  EXPECT_TRUE(f0.pose->enu_origin.has_value());
  EXPECT_TRUE(source->pose(1)->T_world_lidar.isApprox(f1.pose->T_world_lidar));
  expectError([&] { source->frame(2); }, ErrorKind::kNotFound, "out of range");
}

TEST(KittiRaw, ProjectionEqualsDevkitFormula) {
  const auto source = openKittiRaw(test::fixture(kTinyDrive), {});
  const Frame f = source->frame(0);
  std::size_t in_view = 0;
  for (Eigen::Index i = 0; i < f.points_lidar.rows(); ++i) {
    const Eigen::Vector3d X = f.points_lidar.row(i).head<3>().cast<double>().transpose();
    Eigen::Vector2d uv;
    if (!f.camera.project(f.T_camera_lidar * X, &uv)) continue;
    EXPECT_LT((uv - devkitPixel(test::fixture(kTinyDay), X)).norm(), 1e-6) << "point " << i;
    in_view += f.camera.inFrustum(f.T_camera_lidar * X) ? 1 : 0;
  }
  // The fixture was cut so that most of its points lie in the 64×48 crop.
  EXPECT_GT(in_view, static_cast<std::size_t>(f.points_lidar.rows()) / 2);
}

TEST(KittiRaw, CalibDirOverridesAndMissingCalibrationIsNamed) {
  const fs::path day = test::copyFixture(kTinyDay, "raw-calib");
  const fs::path elsewhere = test::tempDir("raw-calib-elsewhere");
  for (const char* name : {"calib_cam_to_cam.txt", "calib_velo_to_cam.txt", "calib_imu_to_velo.txt"})
    fs::rename(day / name, elsewhere / name);
  const fs::path drive = day / "2011_09_26_drive_0052_sync";
  expectError([&] { openKittiRaw(drive, {}); }, ErrorKind::kNotFound, "--calib");
  OpenOptions options;
  options.calib_dir = elsewhere.string();
  EXPECT_EQ(openKittiRaw(drive, options)->size(), 2u);
}

TEST(KittiRaw, ExtrinsicFileOverridesTheCalibration) {
  CalibrationFile calibration;
  calibration.T_camera_lidar = Eigen::Translation3d(0.1, 0.2, 0.3) * Eigen::Isometry3d::Identity();
  const std::string path = test::tempDir("raw-extrinsic") + "/e.calib";
  writeCalibrationFile(path, calibration);
  OpenOptions options;
  options.extrinsic_file = path;
  const Frame f = openKittiRaw(test::fixture(kTinyDrive), options)->frame(0);
  EXPECT_TRUE(f.T_camera_lidar.matrix() == calibration.T_camera_lidar.matrix());
  EXPECT_EQ(f.camera.width, 64);  // the file has no camera: the drive's is kept
}

TEST(KittiRaw, FindsTheOneDriveBelowADateFolderOrDatasetRoot) {
  const fs::path day = test::copyFixture(kTinyDay, "raw-find");
  const fs::path drive = day / "2011_09_26_drive_0052_sync";
  EXPECT_EQ(findKittiRawDrive(drive), drive);
  EXPECT_EQ(findKittiRawDrive(day), drive);
  EXPECT_EQ(findKittiRawDrive(day.parent_path()), drive);  // the copy's root holds only this day
  EXPECT_EQ(openSource(day.string())->size(), openSource(drive.string())->size());
  fs::create_directories(day / "2011_09_26_drive_0099_sync" / "velodyne_points" / "data");
  expectError([&] { findKittiRawDrive(day); }, ErrorKind::kInvalidArgument, "holds 2 KITTI raw drives");
  EXPECT_TRUE(findKittiRawDrive(drive / "oxts").empty());
}

TEST(KittiRaw, InconsistentDrivesAreErrors) {
  {
    const fs::path day = test::copyFixture(kTinyDay, "raw-mismatch");
    fs::remove(day / "2011_09_26_drive_0052_sync/velodyne_points/data/0000000003.bin");
    expectError([&] { openKittiRaw(day / "2011_09_26_drive_0052_sync", {}); }, ErrorKind::kCorrupt, "mismatched frames");
  }
  {
    const fs::path day = test::copyFixture(kTinyDay, "raw-no-oxts");
    fs::remove(day / "2011_09_26_drive_0052_sync/oxts/data/0000000003.txt");
    expectError([&] { openKittiRaw(day / "2011_09_26_drive_0052_sync", {}); }, ErrorKind::kCorrupt, "no OXTS record for frame 3");
  }
  {
    const fs::path day = test::copyFixture(kTinyDay, "raw-short-stamps");
    test::writeText(day / "2011_09_26_drive_0052_sync/oxts/timestamps.txt", "2011-09-26 14:19:35.668269525\n");
    expectError([&] { openKittiRaw(day / "2011_09_26_drive_0052_sync", {}); }, ErrorKind::kCorrupt, "has 1 lines");
  }
  {
    const fs::path day = test::copyFixture(kTinyDay, "raw-size");
    const std::string c2c = "calib_cam_to_cam.txt";
    auto lines = readTextLines(day / c2c);
    std::string text;
    for (auto& l : lines) text += (l.rfind("S_rect_02:", 0) == 0 ? "S_rect_02: 1242 375" : l) + "\n";
    test::writeText(day / c2c, text);
    const auto source = openKittiRaw(day / "2011_09_26_drive_0052_sync", {});
    expectError([&] { source->frame(0); }, ErrorKind::kCorrupt, "calibration says 1242x375");
  }
  {
    const fs::path day = test::copyFixture(kTinyDay, "raw-missing-key");
    auto lines = readTextLines(day / "calib_cam_to_cam.txt");
    std::string text;
    for (auto& l : lines)
      if (l.rfind("P_rect_02:", 0) != 0) text += l + "\n";
    test::writeText(day / "calib_cam_to_cam.txt", text);
    expectError([&] { openKittiRaw(day / "2011_09_26_drive_0052_sync", {}); }, ErrorKind::kCorrupt, "'P_rect_02'");
  }
}

TEST(KittiRaw, ScanOnlyDriveNeedsNoCameraCalibration) {
  const fs::path day = test::copyFixture(kTinyDay, "raw-scans-only");
  fs::remove_all(day / "2011_09_26_drive_0052_sync/image_02");
  fs::remove(day / "calib_cam_to_cam.txt");
  const auto source = openKittiRaw(day / "2011_09_26_drive_0052_sync", {});
  EXPECT_FALSE(source->info().has_images);
  EXPECT_TRUE(source->frame(1).hasScan());
  EXPECT_FALSE(source->frame(1).hasImage());
}

TEST(KittiRaw, ShippedSampleIsTheRealDrive) {
  // data/sample ships frames 0–2 of drive 0052 for clones without ../shared.
  const fs::path sample = fs::path(test::sourceDir()) / "data/sample/kitti-raw/2011_09_26/2011_09_26_drive_0052_sync";
  const auto source = openKittiRaw(sample, {});
  ASSERT_EQ(source->size(), 3u);
  EXPECT_TRUE(source->info().has_images && source->info().has_scans && source->info().has_poses);
  EXPECT_EQ(source->frame(2).id, "0000000002");
  SEMMAP_SHARED_OR_SKIP(drive, "kitti-raw/2011_09_26/2011_09_26_drive_0052_sync");
  const auto real = openKittiRaw(drive, {});
  for (std::size_t i = 0; i < source->size(); ++i) {
    EXPECT_TRUE(source->pose(i)->T_world_lidar.isApprox(real->pose(i)->T_world_lidar, 1e-12)) << i;
    EXPECT_EQ(source->frame(i).stamp_ns, real->frame(i).stamp_ns) << i;
  }
  EXPECT_TRUE(source->frame(0).T_camera_lidar.isApprox(real->frame(0).T_camera_lidar, 1e-15));
}

TEST(KittiRaw, RealDrive0052) {
  SEMMAP_SHARED_OR_SKIP(drive, "kitti-raw/2011_09_26/2011_09_26_drive_0052_sync");
  const auto source = openKittiRaw(drive, {});
  const SourceInfo& info = source->info();
  ASSERT_EQ(info.frames, 6u);
  EXPECT_EQ(info.image_width, 1242);  // SOURCE.md: 1242×375
  EXPECT_EQ(info.image_height, 375);
  EXPECT_EQ(info.points_per_scan, 114278u);  // SOURCE.md: 114278…113459 points a scan
  const Frame f = source->frame(5);
  EXPECT_EQ(f.points_lidar.rows(), 113459);
  // Every in-view point agrees with the devkit formula, and a good share of the scan is in view.
  const fs::path day = fs::path(drive).parent_path();
  std::size_t visible = 0;
  for (Eigen::Index i = 0; i < f.points_lidar.rows(); i += 97) {
    const Eigen::Vector3d X = f.points_lidar.row(i).head<3>().cast<double>().transpose();
    if (!f.camera.inFrustum(f.T_camera_lidar * X)) continue;
    Eigen::Vector2d uv;
    ASSERT_TRUE(f.camera.project(f.T_camera_lidar * X, &uv));
    EXPECT_LT((uv - devkitPixel(day, X)).norm(), 1e-6);
    ++visible;
  }
  EXPECT_GT(visible, 50u);
  // The car drives forward (lidar +x) between frames 0 and 5.
  const Eigen::Vector3d step_world = source->pose(5)->T_world_lidar.translation() - source->pose(0)->T_world_lidar.translation();
  const Eigen::Vector3d step_lidar0 = source->pose(0)->T_world_lidar.linear().transpose() * step_world;
  EXPECT_GT(step_lidar0.x(), 0.9 * step_world.norm());
}

}  // namespace
}  // namespace semmap

#include "drivers/extrinsic.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <sstream>

#include "tests/common/test_data.hpp"
#include "tests/drivers/fixture_files.hpp"

namespace semmap {
namespace {
using test::expectError;

CalibrationFile sampleCalibration(bool with_camera) {
  CalibrationFile c;
  c.T_camera_lidar = Eigen::Translation3d(0.06, -0.0755, -0.2694) *
                     Eigen::AngleAxisd(1.2345678901234567, Eigen::Vector3d(0.3, -0.5, 0.8).normalized());
  if (with_camera) {
    CameraModel cam;
    cam.K << 721.5377, 0, 609.5593, 0, 721.5377, 172.854, 0, 0, 1;
    cam.distortion << -0.3691481, 0.1968681, 0.001353473, 0.0005677587, -0.06770705;
    cam.width = 1242;
    cam.height = 375;
    c.camera = cam;
  }
  return c;
}

CalibrationFile parseText(const std::string& text) {
  std::istringstream in(text);
  return parseCalibration(in, "test.calib");
}

TEST(Extrinsic, RoundTripIsBitExact) {
  for (const bool with_camera : {false, true}) {
    const CalibrationFile c = sampleCalibration(with_camera);
    std::ostringstream out;
    writeCalibration(out, c);
    const CalibrationFile back = parseText(out.str());
    EXPECT_TRUE(back.T_camera_lidar.matrix() == c.T_camera_lidar.matrix());
    ASSERT_EQ(back.camera.has_value(), with_camera);
    if (with_camera) {
      EXPECT_TRUE(back.camera->K == c.camera->K);
      EXPECT_TRUE(back.camera->distortion == c.camera->distortion);
      EXPECT_EQ(back.camera->width, 1242);
      EXPECT_EQ(back.camera->height, 375);
    }
  }
}

TEST(Extrinsic, FileWriteIsAtomicAndReadable) {
  const std::string path = test::tempDir("extrinsic") + "/out.calib";
  writeCalibrationFile(path, sampleCalibration(true));
  EXPECT_FALSE(std::filesystem::exists(path + ".tmp"));
  EXPECT_TRUE(readCalibrationFile(path).camera.has_value());
  expectError([] { readCalibrationFile("/nonexistent/x.calib"); }, ErrorKind::kNotFound, "x.calib");
  expectError([] { writeCalibrationFile("/nonexistent/dir/x.calib", CalibrationFile{}); }, ErrorKind::kIo, "x.calib");
}

TEST(Extrinsic, AcceptsCommentsBlankLinesAnyOrder) {
  const CalibrationFile c = parseText(
      "# header\n\nsemmap_calibration 1   # version\nimage_size 64 48\nK 100 0 32 0 100 24 0 0 1\n"
      "T_camera_lidar 1 0 0 0.5 0 1 0 0 0 0 1 0\n");
  EXPECT_DOUBLE_EQ(c.T_camera_lidar.translation().x(), 0.5);
  ASSERT_TRUE(c.camera);
  EXPECT_TRUE(c.camera->distortion.isZero());
}

TEST(Extrinsic, RejectsMalformedFiles) {
  const std::string T = "T_camera_lidar 1 0 0 0 0 1 0 0 0 0 1 0\n";
  expectError([&] { parseText(T); }, ErrorKind::kCorrupt, "first key must be");
  expectError([&] { parseText("semmap_calibration 2\n" + T); }, ErrorKind::kUnsupported, "version");
  expectError([&] { parseText("semmap_calibration 1\n"); }, ErrorKind::kCorrupt, "missing key 'T_camera_lidar'");
  expectError([&] { parseText("semmap_calibration 1\n" + T + T); }, ErrorKind::kCorrupt, "given twice");
  expectError([&] { parseText("semmap_calibration 1\n" + T + "colour 1\n"); }, ErrorKind::kCorrupt, "unknown key 'colour'");
  expectError([&] { parseText("semmap_calibration 1\nT_camera_lidar 1 0 0 0\n"); }, ErrorKind::kCorrupt, "needs 12 values");
  expectError([&] { parseText("semmap_calibration 1\nT_camera_lidar 1 0 0 0 0 1 0 0 0 0 nan 0\n"); }, ErrorKind::kCorrupt,
              "non-finite");
  expectError([&] { parseText("semmap_calibration 1\nT_camera_lidar 2 0 0 0 0 1 0 0 0 0 1 0\n"); }, ErrorKind::kCorrupt,
              "orthonormal");
  expectError([&] { parseText("semmap_calibration 1\n" + T + "K 1 0 0 0 1 0 0 0 1\n"); }, ErrorKind::kCorrupt,
              "without 'image_size'");
  expectError([&] { parseText("semmap_calibration 1\n" + T + "image_size 64 48\n"); }, ErrorKind::kCorrupt, "without 'K'");
  expectError([&] { parseText("semmap_calibration 1\n" + T + "K 1 0 0 0 1 0 0 0 1\nimage_size 64.5 48\n"); },
              ErrorKind::kCorrupt, "positive integers");
  expectError([&] { parseText("semmap_calibration 1\n" + T + "K -5 0 0 0 1 0 0 0 1\nimage_size 64 48\n"); },
              ErrorKind::kCorrupt, "invalid camera");
  const auto garbage = test::garbageBytes(300);
  expectError([&] { parseText(std::string(garbage.begin(), garbage.end())); }, ErrorKind::kCorrupt, "test.calib");
}

TEST(Extrinsic, OverrideReplacesExtrinsicAndCameraWhenGiven) {
  const std::string path = test::tempDir("override") + "/e.calib";
  writeCalibrationFile(path, sampleCalibration(false));
  CameraModel camera;
  camera.width = 10;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  applyCalibrationOverride(std::optional<std::string>(path), &camera, &T);
  EXPECT_TRUE(T.matrix() == sampleCalibration(false).T_camera_lidar.matrix());
  EXPECT_EQ(camera.width, 10);  // file has no camera: kept
  writeCalibrationFile(path, sampleCalibration(true));
  applyCalibrationOverride(std::optional<std::string>(path), &camera, &T);
  EXPECT_EQ(camera.width, 1242);
}

TEST(Extrinsic, TinyPointCloudCalibrationParses) {
  const CalibrationFile c = readCalibrationFile(test::fixture("pointcloud/scan.calib"));
  ASSERT_TRUE(c.camera);
  EXPECT_EQ(c.camera->width, 64);
  EXPECT_EQ(c.camera->height, 48);
}

}  // namespace
}  // namespace semmap

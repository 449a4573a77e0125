#include "drivers/oxts.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <ctime>

#include "drivers/dataset_files.hpp"
#include "drivers/kitti_raw.hpp"
#include "tests/common/test_data.hpp"
#include "tests/drivers/fixture_files.hpp"

namespace semmap {
namespace {
namespace fs = std::filesystem;
using test::expectError;

const char* kTinyDrive = "kitti-raw/2011_09_26/2011_09_26_drive_0052_sync";

double pathLength(const std::vector<Pose>& poses) {
  double length = 0;
  for (std::size_t i = 1; i < poses.size(); ++i)
    length += (poses[i].T_world_lidar.translation() - poses[i - 1].T_world_lidar.translation()).norm();
  return length;
}

TEST(Oxts, ParsesARecordAndRejectsBadOnes) {
  const OxtsRecord r = readOxtsFile(test::fixture(kTinyDrive) + "/oxts/data/0000000000.txt");
  EXPECT_TRUE(r.position().isValid());
  EXPECT_GT(r.pos_accuracy_m(), 0.0);
  expectError([] { parseOxtsRecord("49.0 8.3 110", "x.txt"); }, ErrorKind::kCorrupt, "30 numbers, got 3");
  std::string line;
  for (int i = 0; i < 30; ++i) line += (i == 0 ? "95 " : "1 ");
  expectError([&] { parseOxtsRecord(line, "x.txt"); }, ErrorKind::kCorrupt, "out of range");
  const fs::path dir = test::tempDir("oxts");
  test::writeText(dir / "two.txt", line + "\n" + line + "\n");
  expectError([&] { readOxtsFile(dir / "two.txt"); }, ErrorKind::kCorrupt, "more than one record");
  test::writeText(dir / "empty.txt", "\n");
  expectError([&] { readOxtsFile(dir / "empty.txt"); }, ErrorKind::kCorrupt, "empty");
}

TEST(Oxts, RollPitchYawConvention) {
  // Yaw is heading from east: +90° turns the IMU's forward axis to north.
  const Eigen::Matrix3d R = rotationFromRollPitchYaw(0, 0, M_PI / 2);
  EXPECT_LT((R * Eigen::Vector3d::UnitX() - Eigen::Vector3d::UnitY()).norm(), 1e-12);
  // Positive pitch tips the nose down (right-handed about y, which points left).
  const Eigen::Matrix3d P = rotationFromRollPitchYaw(0, 0.1, 0);
  EXPECT_LT((P * Eigen::Vector3d::UnitX()).z(), 0.0);
  // Composition order Rz·Ry·Rx.
  const double r = 0.03, p = -0.02, y = 1.1;
  const Eigen::Matrix3d expected = Eigen::AngleAxisd(y, Eigen::Vector3d::UnitZ()).toRotationMatrix() *
                                   Eigen::AngleAxisd(p, Eigen::Vector3d::UnitY()).toRotationMatrix() *
                                   Eigen::AngleAxisd(r, Eigen::Vector3d::UnitX()).toRotationMatrix();
  EXPECT_LT((rotationFromRollPitchYaw(r, p, y) - expected).norm(), 1e-12);
}

TEST(Oxts, EnuRoundTripToMillimetres) {
  SEMMAP_SHARED_OR_SKIP(drive, "kitti-raw/2011_10_03/2011_10_03_drive_0027_sync");
  // The seq-00 drive spans kilometres: a fair test of the local tangent plane both ways.
  const auto files = listFrameFiles(drive + "/oxts/data", ".txt");
  ASSERT_GT(files.size(), 4000u);
  const EnuFrame world(readOxtsFile(files.front().path).position());
  double max_error_m = 0, max_range_m = 0;
  for (std::size_t i = 0; i < files.size(); i += 37) {
    const GeoPoint p = readOxtsFile(files[i].path).position();
    const Eigen::Vector3d enu = world.toEnu(p);
    const Eigen::Vector3d back = world.toEnu(world.toWgs84(enu));
    max_error_m = std::max(max_error_m, (back - enu).norm());
    const GeoPoint q = world.toWgs84(enu);
    // Geodetic difference in metres (1e-8 deg ≈ 1 mm).
    max_error_m = std::max(max_error_m, std::abs(q.lat_deg - p.lat_deg) * 111e3 + std::abs(q.lon_deg - p.lon_deg) * 73e3 +
                                            std::abs(q.alt_m - p.alt_m));
    max_range_m = std::max(max_range_m, enu.head<2>().norm());
  }
  EXPECT_LT(max_error_m, 1e-3);
  EXPECT_GT(max_range_m, 100.0);  // the check did leave the origin
}

TEST(Oxts, PoseCompositionIdentities) {
  const fs::path drive = test::fixture(kTinyDrive);
  const Eigen::Isometry3d T_velo_imu = readKittiImuToVelo(drive.parent_path() / "calib_imu_to_velo.txt");
  const OxtsRecord r = readOxtsFile(drive / "oxts/data/0000000003.txt");
  const EnuFrame world(readOxtsFile(drive / "oxts/data/0000000000.txt").position());
  const Pose pose = poseFromOxts(r, world, T_velo_imu);
  const Eigen::Isometry3d T_world_imu = imuPose(r, world);
  // T_a_b · T_b_a = I (to 1e-6: KITTI prints rotations with 7 digits, so they are orthonormal
  // only to ~1e-7), and the lidar pose composed with the extrinsic gives the IMU pose back.
  EXPECT_TRUE((pose.T_world_lidar * pose.T_world_lidar.inverse()).matrix().isIdentity(1e-6));
  EXPECT_TRUE((T_velo_imu * T_velo_imu.inverse()).matrix().isIdentity(1e-6));
  EXPECT_TRUE((pose.T_world_lidar * T_velo_imu).matrix().isApprox(T_world_imu.matrix(), 1e-6));
  // The IMU sits at the ENU position of its fix.
  EXPECT_LT((T_world_imu.translation() - world.toEnu(r.position())).norm(), 1e-9);
  EXPECT_EQ(pose.source, "oxts");
  ASSERT_TRUE(pose.enu_origin);
  EXPECT_DOUBLE_EQ(pose.covariance(0, 0), r.pos_accuracy_m() * r.pos_accuracy_m());
  EXPECT_DOUBLE_EQ(pose.covariance(3, 3), 0.0);
}

TEST(Oxts, PosesByFrameNumber) {
  const fs::path drive = test::fixture(kTinyDrive);
  const Eigen::Isometry3d T_velo_imu = readKittiImuToVelo(drive.parent_path() / "calib_imu_to_velo.txt");
  const auto poses = readOxtsPoses(drive / "oxts", {0, 3}, std::nullopt, T_velo_imu);
  ASSERT_EQ(poses.size(), 2u);
  // Origin = first fix: the IMU of frame 0 is at the ENU origin.
  EXPECT_LT((poses[0].T_world_lidar * T_velo_imu).translation().norm(), 1e-9);
  expectError([&] { readOxtsPoses(drive / "oxts", {0, 1}, std::nullopt, T_velo_imu); }, ErrorKind::kCorrupt,
              "no OXTS record for frame 1");
  expectError([&] { readOxtsPoses(drive / "nothing", {0}, std::nullopt, T_velo_imu); }, ErrorKind::kNotFound, "nothing");
  // An explicit origin moves the world, not the trajectory's shape.
  const GeoPoint shifted = EnuFrame(poses[0].enu_origin.value()).toWgs84({10.0, -5.0, 1.0});
  const auto moved = readOxtsPoses(drive / "oxts", {0, 3}, shifted, T_velo_imu);
  EXPECT_NEAR((moved[0].T_world_lidar * T_velo_imu).translation().x(), -10.0, 1e-3);
  EXPECT_NEAR((moved[1].T_world_lidar.translation() - moved[0].T_world_lidar.translation()).norm(),
              (poses[1].T_world_lidar.translation() - poses[0].T_world_lidar.translation()).norm(), 1e-4);
}

TEST(Oxts, Drive0052TravelsAbout123mOverFrames0To5) {
  SEMMAP_SHARED_OR_SKIP(day, "kitti-raw/2011_09_26");
  const Eigen::Isometry3d T_velo_imu = readKittiImuToVelo(day + "/calib_imu_to_velo.txt");
  const auto poses = readOxtsPoses(day + "/2011_09_26_drive_0052_sync/oxts", {0, 1, 2, 3, 4, 5}, std::nullopt, T_velo_imu);
  // SOURCE.md: 1.23 m travelled from frame 0 to 5 (v_f 2.50 → 2.30 m/s over 0.5 s).
  EXPECT_NEAR(pathLength(poses), 1.23, 0.01);
}

TEST(Oxts, TimestampsParseAsUtcNanoseconds) {
  const std::int64_t a = parseKittiTimestamp("2011-09-26 14:19:35.668269525", "t");
  const std::int64_t b = parseKittiTimestamp("2011-09-26 14:19:35.768277195", "t");
  EXPECT_EQ(b - a, 100007670);
  const std::time_t seconds = static_cast<std::time_t>(a / 1000000000);
  std::tm tm{};
  gmtime_r(&seconds, &tm);
  EXPECT_EQ(tm.tm_year + 1900, 2011);
  EXPECT_EQ(tm.tm_mon + 1, 9);
  EXPECT_EQ(tm.tm_mday, 26);
  EXPECT_EQ(tm.tm_hour, 14);
  EXPECT_EQ(tm.tm_sec, 35);
  EXPECT_EQ(a % 1000000000, 668269525);
  EXPECT_EQ(parseKittiTimestamp("2011-09-26 14:19:35", "t") % 1000000000, 0);
  expectError([] { parseKittiTimestamp("26/09/2011 14:19", "ts.txt:3"); }, ErrorKind::kCorrupt, "ts.txt:3");
  expectError([] { parseKittiTimestamp("2011-13-26 14:19:35.5", "t"); }, ErrorKind::kCorrupt, "out of range");
  expectError([] { parseKittiTimestamp("2011-09-26 14:19:35.5xyz", "t"); }, ErrorKind::kCorrupt, "trailing");
}

TEST(Oxts, TimestampsOutsideTheInt64NanosecondSpanAreRefused) {
  // Found by tests/fuzz/fuzz_oxts: a timestamps.txt whose third line says year 6011 overflowed
  // the nanoseconds (signed overflow, undefined behaviour) instead of being refused.
  const std::string crash = test::sourceDir() + "/tests/fuzz/regressions/oxts/timestamp_year_6011.txt";
  expectError([&] { readKittiTimestamps(crash); }, ErrorKind::kCorrupt, "timestamp_year_6011.txt:3");
  expectError([&] { readKittiTimestamps(crash); }, ErrorKind::kCorrupt, "year outside 1678..2261");
  expectError([] { parseKittiTimestamp("-999-09-26 14:19:35", "t"); }, ErrorKind::kCorrupt, "year outside");
  // The ends of the span still parse, to the nanosecond.
  EXPECT_EQ(parseKittiTimestamp("2261-12-31 23:59:59.999999999", "t"), 9214646399999999999LL);
  EXPECT_EQ(parseKittiTimestamp("1678-01-01 00:00:00", "t"), -9214560000000000000LL);
}

}  // namespace
}  // namespace semmap

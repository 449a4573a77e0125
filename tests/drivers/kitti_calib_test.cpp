#include "drivers/kitti_calib.hpp"

#include <gtest/gtest.h>

#include "tests/common/test_data.hpp"
#include "tests/drivers/fixture_files.hpp"

namespace semmap {
namespace {
using test::expectError;

const std::vector<std::string> kCalib = {
    "calib_time: 09-Jan-2012 13:57:47",
    "P2: 700 0 600 45 0 710 170 0.2 0 0 1 0.003",
    "R: 1 0 0 0 1 0 0 0 1",
    "T: 0.1 -0.2 0.3",
    "",
    "Tr: 0 -1 0 0.1 0 0 -1 0.2 1 0 0 0.3",
    "short: 1 2",
};

TEST(KittiCalib, ReadsMatricesAndTolerantKeys) {
  const KittiCalibFile file = KittiCalibFile::parse(kCalib, "calib.txt");
  EXPECT_TRUE(file.has("calib_time"));  // non-numeric values are fine until asked for
  const auto P = file.matrix3x4("P2");
  EXPECT_DOUBLE_EQ(P(0, 0), 700);
  EXPECT_DOUBLE_EQ(P(1, 3), 0.2);
  const Eigen::Isometry3d T = file.rigidRT("R", "T");
  EXPECT_TRUE(T.linear().isIdentity());
  EXPECT_DOUBLE_EQ(T.translation().y(), -0.2);
  const Eigen::Isometry3d Tr = file.rigid3x4("Tr");
  EXPECT_NEAR(Tr.linear().determinant(), 1.0, 1e-12);
}

TEST(KittiCalib, NamesFileAndKeyInErrors) {
  const KittiCalibFile file = KittiCalibFile::parse(kCalib, "calib.txt");
  expectError([&] { file.matrix3x4("P3"); }, ErrorKind::kCorrupt, "missing calibration key 'P3'");
  expectError([&] { file.matrix3x4("short"); }, ErrorKind::kCorrupt, "expected 12 values, got 2");
  expectError([&] { file.vector3("calib_time"); }, ErrorKind::kCorrupt, "calib.txt [calib_time]");
  expectError([] { KittiCalibFile::parse({"P2 1 2 3"}, "x.txt"); }, ErrorKind::kCorrupt, "x.txt:1");
  expectError([] { KittiCalibFile::parse({"A: 1", "A: 2"}, "x.txt"); }, ErrorKind::kCorrupt, "appears twice");
  expectError([] { KittiCalibFile::parse({"", " "}, "x.txt"); }, ErrorKind::kCorrupt, "empty");
  const KittiCalibFile bent = KittiCalibFile::parse({"R: 1 0 0 0 1 0 0 0.1 1", "T: 0 0 0"}, "bent.txt");
  expectError([&] { bent.rigidRT("R", "T"); }, ErrorKind::kCorrupt, "not orthonormal");
}

TEST(KittiCalib, SplitProjectionReproducesP) {
  const KittiCalibFile file = KittiCalibFile::parse(kCalib, "calib.txt");
  const Eigen::Matrix<double, 3, 4> P = file.matrix3x4("P2");
  const SplitProjection split = splitProjection(P, "P2");
  Eigen::Matrix<double, 3, 4> rebuilt;
  rebuilt << split.K, split.K * split.t;
  EXPECT_LT((rebuilt - P).cwiseAbs().maxCoeff(), 1e-12);
  // For every point, K·(X + t) is P·[X; 1].
  const Eigen::Vector3d X(1.5, -0.3, 12.0);
  EXPECT_LT((split.K * (X + split.t) - P * X.homogeneous()).norm(), 1e-9);

  Eigen::Matrix<double, 3, 4> skewed = P;
  skewed(2, 0) = 0.5;
  expectError([&] { splitProjection(skewed, "P_bad"); }, ErrorKind::kCorrupt, "P_bad");
  Eigen::Matrix<double, 3, 4> negative = P;
  negative(0, 0) = -700;
  expectError([&] { splitProjection(negative, "P_neg"); }, ErrorKind::kCorrupt, "positive focal");
}

TEST(KittiCalib, RealFilesParse) {
  SEMMAP_SHARED_OR_SKIP(day, "kitti-raw/2011_09_26");
  const KittiCalibFile cam = KittiCalibFile::read(day + "/calib_cam_to_cam.txt");
  for (const char* key : {"P_rect_00", "P_rect_01", "P_rect_02", "P_rect_03"})
    EXPECT_NO_THROW(splitProjection(cam.matrix3x4(key), key)) << key;
  EXPECT_NO_THROW(KittiCalibFile::read(day + "/calib_velo_to_cam.txt").rigidRT("R", "T"));
  EXPECT_NO_THROW(KittiCalibFile::read(day + "/calib_imu_to_velo.txt").rigidRT("R", "T"));
}

}  // namespace
}  // namespace semmap

#include "drivers/pointcloud_io.hpp"

#include <gtest/gtest.h>

#include <cstring>

#include "drivers/kitti_scan.hpp"
#include "tests/common/test_data.hpp"
#include "tests/drivers/fixture_files.hpp"

namespace semmap {
namespace {
namespace fs = std::filesystem;
using test::expectError;

PointMatrix samplePoints() {
  const PointMatrix tiny =
      readVelodyneScan(test::fixture("kitti-raw/2011_09_26/2011_09_26_drive_0052_sync/velodyne_points/data/0000000000.bin"));
  return tiny;
}

TEST(PointCloudIo, BinaryPcdAndPlyRoundTripExactly) {
  const PointMatrix points = samplePoints();
  const fs::path dir = test::tempDir("pcio");
  for (const char* name : {"a.pcd", "a.ply", "UPPER.PCD"}) {
    savePointCloud(dir / name, points);
    const PointMatrix back = loadPointCloud(dir / name);
    ASSERT_EQ(back.rows(), points.rows()) << name;
    EXPECT_EQ(std::memcmp(back.data(), points.data(), sizeof(float) * static_cast<std::size_t>(points.size())), 0) << name;
  }
}

TEST(PointCloudIo, AsciiPcdWithIntegerIntensityIsScaled) {
  const fs::path file = fs::path(test::tempDir("pcio-ascii")) / "c.pcd";
  test::writeText(file,
                  "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z intensity\nSIZE 4 4 4 1\nTYPE F F F U\nCOUNT 1 1 1 1\n"
                  "WIDTH 2\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 2\nDATA ascii\n1 2 3 255\n-1 0.5 2 51\n");
  const PointMatrix p = loadPointCloud(file);
  ASSERT_EQ(p.rows(), 2);
  EXPECT_FLOAT_EQ(p(0, 3), 1.0f);
  EXPECT_FLOAT_EQ(p(1, 3), 0.2f);
  EXPECT_FLOAT_EQ(p(1, 1), 0.5f);
}

TEST(PointCloudIo, CloudWithoutIntensityGetsZero) {
  const fs::path file = fs::path(test::tempDir("pcio-xyz")) / "c.ply";
  test::writeText(file, "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\n"
                        "end_header\n1 2 3\n4 5 6\n");
  const PointMatrix p = loadPointCloud(file);
  ASSERT_EQ(p.rows(), 2);
  EXPECT_FLOAT_EQ(p(1, 2), 6.0f);
  EXPECT_FLOAT_EQ(p(1, 3), 0.0f);
}

TEST(PointCloudIo, MalformedClouds) {
  const fs::path dir = test::tempDir("pcio-bad");
  const PointMatrix points = samplePoints();
  savePointCloud(dir / "t.pcd", points);
  test::truncateTo(dir / "t.pcd", fs::file_size(dir / "t.pcd") - 100);
  expectError([&] { loadPointCloud(dir / "t.pcd"); }, ErrorKind::kCorrupt, "t.pcd");
  savePointCloud(dir / "t.ply", points);
  test::truncateTo(dir / "t.ply", fs::file_size(dir / "t.ply") - 100);
  expectError([&] { loadPointCloud(dir / "t.ply"); }, ErrorKind::kCorrupt, "t.ply");
  test::writeBytes(dir / "g.pcd", test::garbageBytes(2000));
  expectError([&] { loadPointCloud(dir / "g.pcd"); }, ErrorKind::kCorrupt, "g.pcd");
  test::writeBytes(dir / "g.ply", test::garbageBytes(2000));
  expectError([&] { loadPointCloud(dir / "g.ply"); }, ErrorKind::kCorrupt, "g.ply");
  test::writeBytes(dir / "e.pcd", {});
  expectError([&] { loadPointCloud(dir / "e.pcd"); }, ErrorKind::kCorrupt, "empty");
  test::writeText(dir / "nan.pcd",
                  "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 2\nHEIGHT 1\nPOINTS 2\nDATA ascii\n"
                  "1 2 3\nnan 0 0\n");
  expectError([&] { loadPointCloud(dir / "nan.pcd"); }, ErrorKind::kCorrupt, "point 1");
  test::writeText(dir / "noxyz.pcd",
                  "VERSION 0.7\nFIELDS a b\nSIZE 4 4\nTYPE F F\nCOUNT 1 1\nWIDTH 1\nHEIGHT 1\nPOINTS 1\nDATA ascii\n1 2\n");
  expectError([&] { loadPointCloud(dir / "noxyz.pcd"); }, ErrorKind::kCorrupt, "no x, y, z");
  test::writeText(dir / "huge.pcd",
                  "VERSION 0.7\nFIELDS x y z intensity\nSIZE 4 4 4 4\nTYPE F F F F\nCOUNT 1 1 1 1\nWIDTH 1\nHEIGHT 1\n"
                  "POINTS 1\nDATA ascii\n1 2 3 100000\n");
  expectError([&] { loadPointCloud(dir / "huge.pcd"); }, ErrorKind::kCorrupt, "intensity beyond 65535");
  // A list property in the vertex element made PCL abort the process; a false vertex count made it
  // allocate gigabytes before failing.
  const std::string ply = "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\n";
  test::writeText(dir / "list.ply", ply + "property list uint int idx\nend_header\n1 2 3 1 7\n4 5 6 1 8\n");
  expectError([&] { loadPointCloud(dir / "list.ply"); }, ErrorKind::kUnsupported, "list property ('idx')");
  test::writeText(dir / "face-list.ply",
                  ply + "element face 1\nproperty list uchar int vertex_indices\nend_header\n1 2 3\n4 5 6\n2 0 1\n");
  EXPECT_EQ(loadPointCloud(dir / "face-list.ply").rows(), 2);  // lists elsewhere are fine
  const auto fixture_bytes = test::readBytes(test::fixture("pointcloud/second.ply"));
  std::string huge(fixture_bytes.begin(), fixture_bytes.end());
  const std::size_t at = huge.find("element vertex 200");
  ASSERT_NE(at, std::string::npos);
  huge.replace(at, std::string("element vertex 200").size(), "element vertex 400000000");
  test::writeBytes(dir / "huge.ply", std::vector<std::uint8_t>(huge.begin(), huge.end()));
  expectError([&] { loadPointCloud(dir / "huge.ply"); }, ErrorKind::kCorrupt, "announces records of at least");
  test::writeText(dir / "type.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty quad x\nend_header\n1\n");
  expectError([&] { loadPointCloud(dir / "type.ply"); }, ErrorKind::kCorrupt, "unknown property type");
  expectError([&] { loadPointCloud(dir / "missing.pcd"); }, ErrorKind::kNotFound, "missing.pcd");
  expectError([&] { loadPointCloud(dir / "cloud.xyz"); }, ErrorKind::kUnsupported, ".pcd or .ply");
}

TEST(PointCloudIo, TinyFixturesLoad) {
  EXPECT_EQ(loadPointCloud(test::fixture("pointcloud/scan.pcd")).rows(), samplePoints().rows());
  EXPECT_GT(loadPointCloud(test::fixture("pointcloud/second.ply")).rows(), 0);
}

}  // namespace
}  // namespace semmap

#include "drivers/pointcloud_io.hpp"

#include <gtest/gtest.h>

#include <cstring>
#include <limits>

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

TEST(PointCloudIo, PcdHeadersThatPclWouldReadDifferentlyAreRefused) {
  // Found by tests/fuzz/fuzz_pcd. PCL ends a header at the first line it does not know
  // ("VERsION") and then crashed (SEGV) reading the half-parsed header our check had passed.
  const std::string regressions = test::sourceDir() + "/tests/fuzz/regressions/pcd/";
  expectError([&] { loadPointCloud(regressions + "pcl_segv_unknown_header_line.pcd"); }, ErrorKind::kCorrupt,
              "unknown line 'VERsION 0.7'");
  // A key without its value made our own check throw std::out_of_range.
  expectError([&] { loadPointCloud(regressions + "width_without_value.pcd"); }, ErrorKind::kCorrupt, "WIDTH needs one value");

  const fs::path dir = test::tempDir("pcio-pcl-header");
  const std::string fields = "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n";
  test::writeText(dir / "blank.pcd", fields + "WIDTH 1\n\nHEIGHT 1\nPOINTS 1\nDATA ascii\n1 2 3\n");
  expectError([&] { loadPointCloud(dir / "blank.pcd"); }, ErrorKind::kCorrupt, "blank line");
  test::writeText(dir / "twice.pcd", fields + "WIDTH 1\nHEIGHT 1\nPOINTS 1\nWIDTH 9\nDATA ascii\n1 2 3\n");
  expectError([&] { loadPointCloud(dir / "twice.pcd"); }, ErrorKind::kCorrupt, "WIDTH given twice");
  // PCL reads on after DATA while lines look like header lines: this one would make it allocate
  // 100 million points.
  test::writeText(dir / "after-data.pcd",
                  fields + "WIDTH 1\nHEIGHT 1\nPOINTS 1\nDATA binary\nPOINTS 100000000\n" + std::string(12, '\0'));
  expectError([&] { loadPointCloud(dir / "after-data.pcd"); }, ErrorKind::kCorrupt, "PCL reads as header ('POINTS')");
  // Comments and CRLF line ends stay fine.
  test::writeText(dir / "crlf.pcd", "# a comment\r\n" + fields + "WIDTH 1\r\nHEIGHT 1\r\nPOINTS 1\r\nDATA ascii\r\n1 2 3\r\n");
  EXPECT_EQ(loadPointCloud(dir / "crlf.pcd").rows(), 1);
}

TEST(PointCloudIo, PlyHeadersThatPclWouldReadDifferentlyAreRefused) {
  // Found by tests/fuzz/fuzz_ply: our check ended the header at "end_headerce 1", PCL read on,
  // met a list property in the vertex element and aborted the process (an assert).
  const std::string crash = test::sourceDir() + "/tests/fuzz/regressions/ply/pcl_assert_header_past_end_headerce.ply";
  expectError([&] { loadPointCloud(crash); }, ErrorKind::kCorrupt, "PLY header: unknown line 'commentPC L generated'");
  const fs::path dir = test::tempDir("pcio-ply-header");
  const std::string vertex = "element vertex 1\nproperty float x\nproperty float y\nproperty float z\n";
  test::writeText(dir / "end.ply", "ply\nformat ascii 1.0\n" + vertex + "end_headerX\nproperty list uchar int i\nend_header\n1 2 3 0\n");
  expectError([&] { loadPointCloud(dir / "end.ply"); }, ErrorKind::kCorrupt, "unknown line 'end_headerX'");
  test::writeText(dir / "first.ply", "plyX\nformat ascii 1.0\n" + vertex + "end_header\n1 2 3\n");
  expectError([&] { loadPointCloud(dir / "first.ply"); }, ErrorKind::kCorrupt, "first line is not 'ply'");
  // Found by tests/fuzz/fuzz_ply (a timeout): 6e18 vertices without properties take no bytes,
  // passed the body-size check and kept PCL's parser looping.
  const std::string hang = test::sourceDir() + "/tests/fuzz/regressions/ply/pcl_hang_element_without_properties.ply";
  expectError([&] { loadPointCloud(hang); }, ErrorKind::kCorrupt, "element vertex announces 6148914691236517204 records but has no properties");
  test::writeText(dir / "comments.ply", "ply\nformat ascii 1.0\ncomment made by hand\nobj_info scanner 1\n" + vertex +
                                            "end_header\n1 2 3\n");
  EXPECT_EQ(loadPointCloud(dir / "comments.ply").rows(), 1);
}

TEST(PointCloudIo, APointCountWhoseSizeOverflowsIsRefusedBeforeAllocating) {
  // Found by tests/fuzz/fuzz_ply (std::bad_alloc): a camera element's viewport sets the cloud's
  // width x height in PCL, and their product times the point size overflowed past the
  // "data shorter than announced" check.
  const std::string ply = test::sourceDir() + "/tests/fuzz/regressions/ply/camera_viewport_overflows_point_count.ply";
  expectError([&] { loadPointCloud(ply); }, ErrorKind::kCorrupt, "point data shorter than its header announces");
}

TEST(PointCloudIo, DoubleCoordinatesBeyondFloatRangeAreRefused) {
  // Found by tests/fuzz/fuzz_ply's check that accepted clouds are finite: a finite double
  // coordinate (4e300) became an infinite float in the returned points.
  const std::string ply = test::sourceDir() + "/tests/fuzz/regressions/ply/double_beyond_float_range.ply";
  expectError([&] { loadPointCloud(ply); }, ErrorKind::kCorrupt, "point 1 has a NaN or infinite coordinate, or one beyond float range");
  const fs::path dir = test::tempDir("pcio-double");
  test::writeText(dir / "max.pcd", "VERSION 0.7\nFIELDS x y z\nSIZE 8 8 8\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 1\nHEIGHT 1\n"
                                   "POINTS 1\nDATA ascii\n3.4028234663852886e38 -1 0\n");
  EXPECT_EQ(loadPointCloud(dir / "max.pcd")(0, 0), std::numeric_limits<float>::max());  // the largest float still fits
}

TEST(PointCloudIo, TinyFixturesLoad) {
  EXPECT_EQ(loadPointCloud(test::fixture("pointcloud/scan.pcd")).rows(), samplePoints().rows());
  EXPECT_GT(loadPointCloud(test::fixture("pointcloud/second.ply")).rows(), 0);
}

}  // namespace
}  // namespace semmap

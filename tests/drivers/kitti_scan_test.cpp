#include "drivers/kitti_scan.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>

#include "tests/common/test_data.hpp"
#include "tests/drivers/fixture_files.hpp"

namespace semmap {
namespace {
namespace fs = std::filesystem;
using test::expectError;

PointMatrix threePoints() {
  PointMatrix p(3, 4);
  p << 1, 2, 3, 0.5f, -4, 5.5f, 0.25f, 0, 10, -10, 1, 1;
  return p;
}

TEST(KittiScan, WriteReadRoundTripIsExact) {
  const fs::path file = fs::path(test::tempDir("scan")) / "s.bin";
  const PointMatrix p = threePoints();
  writeVelodyneScan(file, p);
  EXPECT_EQ(fs::file_size(file), 3u * 16u);
  const PointMatrix q = readVelodyneScan(file);
  ASSERT_EQ(q.rows(), 3);
  EXPECT_EQ(std::memcmp(p.data(), q.data(), sizeof(float) * 12), 0);
}

TEST(KittiScan, RejectsBadSizesAndValues) {
  const fs::path dir = test::tempDir("scan-bad");
  writeVelodyneScan(dir / "s.bin", threePoints());
  test::appendBytes(dir / "s.bin", 5);
  expectError([&] { readVelodyneScan(dir / "s.bin"); }, ErrorKind::kCorrupt, "not a multiple of 16");
  test::writeBytes(dir / "empty.bin", {});
  expectError([&] { readVelodyneScan(dir / "empty.bin"); }, ErrorKind::kCorrupt, "empty");
  PointMatrix p = threePoints();
  p(1, 2) = std::numeric_limits<float>::quiet_NaN();
  writeVelodyneScan(dir / "nan.bin", p);
  expectError([&] { readVelodyneScan(dir / "nan.bin"); }, ErrorKind::kCorrupt, "point 1");
  p(1, 2) = 0;
  p(2, 3) = std::numeric_limits<float>::infinity();
  writeVelodyneScan(dir / "inf.bin", p);
  expectError([&] { readVelodyneScan(dir / "inf.bin"); }, ErrorKind::kCorrupt, "point 2");
  expectError([&] { readVelodyneScan(dir / "none.bin"); }, ErrorKind::kNotFound, "none.bin");
}

TEST(KittiScan, LabelsMustMatchTheirScan) {
  const fs::path dir = test::tempDir("labels");
  const std::vector<std::uint32_t> raw = {40u | (7u << 16), 48u, 0u};
  test::writeBytes(dir / "l.label", std::vector<std::uint8_t>(reinterpret_cast<const std::uint8_t*>(raw.data()),
                                                             reinterpret_cast<const std::uint8_t*>(raw.data() + raw.size())));
  const auto labels = readSemanticKittiLabels(dir / "l.label", 3);
  ASSERT_EQ(labels.size(), 3u);
  EXPECT_EQ(labels[0] & 0xFFFFu, 40u);
  EXPECT_EQ(labels[0] >> 16, 7u);
  expectError([&] { readSemanticKittiLabels(dir / "l.label", 4); }, ErrorKind::kCorrupt, "holds 3 labels but its scan has 4");
  test::appendBytes(dir / "l.label", 2);
  expectError([&] { readSemanticKittiLabels(dir / "l.label", 3); }, ErrorKind::kCorrupt, "multiple of 4");
}

TEST(KittiScan, TinyFixtureIsAWholeScan) {
  const fs::path file = test::fixture("kitti-raw/2011_09_26/2011_09_26_drive_0052_sync/velodyne_points/data/0000000000.bin");
  const PointMatrix p = readVelodyneScan(file);
  EXPECT_EQ(static_cast<std::uintmax_t>(p.rows()) * 16u, fs::file_size(file));
  EXPECT_TRUE(p.allFinite());
}

TEST(KittiScan, RealScanSizesMatchSourceMd) {
  SEMMAP_SHARED_OR_SKIP(object, "kitti-object/object/training/velodyne");
  // SOURCE.md: 115384, 120268, 126891 points.
  EXPECT_EQ(readVelodyneScan(object + "/000000.bin").rows(), 115384);
  EXPECT_EQ(readVelodyneScan(object + "/000001.bin").rows(), 120268);
  EXPECT_EQ(readVelodyneScan(object + "/000002.bin").rows(), 126891);
}

}  // namespace
}  // namespace semmap

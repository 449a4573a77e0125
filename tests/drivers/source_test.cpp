// openSource(): format detection on every layout, and the malformed-input suite — truncated,
// oversized, NaN-filled and garbage variants of every format, each giving a clear error.
#include "drivers/source.hpp"

#include <gtest/gtest.h>

#include <limits>

#include "drivers/kitti_scan.hpp"
#include "drivers/pointcloud_io.hpp"
#include "tests/common/test_data.hpp"
#include "tests/drivers/fixture_files.hpp"

namespace semmap {
namespace {
namespace fs = std::filesystem;
using test::expectError;

const char* kTinyDrive = "kitti-raw/2011_09_26/2011_09_26_drive_0052_sync";

/// Opens `path` and reads every frame (where most content errors surface).
void openAndReadAll(const fs::path& path) {
  const auto source = openSource(path.string());
  for (std::size_t i = 0; i < source->size(); ++i) source->frame(i);
}

TEST(Source, DetectsEveryTinyLayout) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {kTinyDrive, "kitti-raw"},
      {"semantic-kitti", "semantic-kitti"},
      {"semantic-kitti/sequences/00", "semantic-kitti"},
      {"kitti-object", "kitti-object"},
      {"kitti-object/training", "kitti-object"},
      {"camvid", "camvid"},
      {"camvid/CamVid", "camvid"},
      {"label-images", "label-images"},
      {"label-images/sequences/15", "semantic-kitti"},  // the sequence itself: all its images, no labels
      {"pointcloud", "pointcloud"},
      {"pointcloud/scan.pcd", "pointcloud"},
      {"pointcloud/second.ply", "pointcloud"},
  };
  for (const auto& [path, format] : cases) {
    EXPECT_EQ(detectFormat(test::fixture(path)), format) << path;
    const auto source = openSource(test::fixture(path));
    EXPECT_EQ(source->info().format, format) << path;
    EXPECT_GT(source->size(), 0u) << path;
  }
}

TEST(Source, UnknownPathsAreClearErrors) {
  expectError([] { openSource("/nonexistent/dataset"); }, ErrorKind::kNotFound, "/nonexistent/dataset");
  const fs::path empty = test::tempDir("source-empty");
  expectError([&] { openSource(empty.string()); }, ErrorKind::kUnsupported, "unrecognised dataset layout");
  test::writeBytes(empty / "blob.dat", test::garbageBytes(100));
  expectError([&] { openSource((empty / "blob.dat").string()); }, ErrorKind::kUnsupported, "unrecognised file");
  EXPECT_EQ(detectFormat((empty / "blob.dat").string()), "");
  EXPECT_EQ(detectFormat("sim:street?seed=1"), "sim");
  expectError([] { openSource("sim:moon"); }, ErrorKind::kUnsupported, "sim:");
}

TEST(Source, RealDatasetsDetect) {
  SEMMAP_SHARED_OR_SKIP(root, "");
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"kitti-raw/2011_09_26/2011_09_26_drive_0052_sync", "kitti-raw"},
      {"semantic-kitti", "semantic-kitti"},
      {"kitti-object", "kitti-object"},
      {"kitti-odometry-seq15", "label-images"},
      {"kitti-odometry-seq15/sequences/15", "semantic-kitti"},
      {"camvid", "camvid"},
  };
  for (const auto& [path, format] : cases) EXPECT_EQ(openSource(root + "/" + path)->info().format, format) << path;
}

// ---- malformed-input suite --------------------------------------------------------------------

TEST(MalformedInput, VelodyneScans) {
  for (const auto& [fixture, scan] : std::vector<std::pair<std::string, std::string>>{
           {"kitti-raw", "2011_09_26/2011_09_26_drive_0052_sync/velodyne_points/data/0000000003.bin"},
           {"semantic-kitti", "sequences/00/velodyne/000001.bin"},
           {"kitti-object", "training/velodyne/000002.bin"}}) {
    SCOPED_TRACE(fixture);
    const fs::path root = test::copyFixture(fixture, "bad-scan-" + fixture);
    const fs::path dataset = fixture == "kitti-raw" ? root / "2011_09_26/2011_09_26_drive_0052_sync" : root;
    const fs::path file = root / scan;
    const auto original = test::readBytes(file);

    test::truncateTo(file, original.size() - 7);
    expectError([&] { openAndReadAll(dataset); }, ErrorKind::kCorrupt, "not a multiple of 16");
    test::writeBytes(file, original);
    test::appendBytes(file, 3);  // oversized by a partial point
    expectError([&] { openAndReadAll(dataset); }, ErrorKind::kCorrupt, "not a multiple of 16");
    PointMatrix points = decodeVelodyneScan(original, "x");
    points.col(1).setConstant(std::numeric_limits<float>::quiet_NaN());
    writeVelodyneScan(file, points);
    expectError([&] { openAndReadAll(dataset); }, ErrorKind::kCorrupt, "NaN or infinite");
    test::writeBytes(file, {});
    expectError([&] { openAndReadAll(dataset); }, ErrorKind::kCorrupt, "empty");
  }
}

TEST(MalformedInput, CalibrationAndTextFiles) {
  const std::vector<std::pair<std::string, std::string>> files = {
      {"kitti-raw", "2011_09_26/calib_cam_to_cam.txt"},
      {"kitti-raw", "2011_09_26/calib_velo_to_cam.txt"},
      {"kitti-raw", "2011_09_26/calib_imu_to_velo.txt"},
      {"kitti-raw", "2011_09_26/2011_09_26_drive_0052_sync/oxts/data/0000000003.txt"},
      {"kitti-raw", "2011_09_26/2011_09_26_drive_0052_sync/oxts/timestamps.txt"},
      {"semantic-kitti", "sequences/00/calib.txt"},
      {"semantic-kitti", "sequences/00/poses.txt"},
      {"semantic-kitti", "sequences/00/times.txt"},
      {"kitti-object", "training/calib/000002.txt"},
      {"kitti-object", "training/label_2/000002.txt"},
      {"label-images", "sequences/15/calib.txt"},
      {"pointcloud", "scan.calib"},
  };
  for (const auto& [fixture, relative] : files) {
    SCOPED_TRACE(fixture + "/" + relative);
    const fs::path root = test::copyFixture(fixture, "bad-text");
    const fs::path dataset = fixture == "kitti-raw" ? root / "2011_09_26/2011_09_26_drive_0052_sync" : root;
    const fs::path file = root / relative;
    const auto original = test::readBytes(file);
    test::writeBytes(file, test::garbageBytes(original.size()));
    try {
      openAndReadAll(dataset);
      ADD_FAILURE() << "garbage accepted";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(file.filename().string()), std::string::npos) << e.what();
    }
    // Truncated to about half, at a space inside a line: a cut line, missing keys or too few
    // lines. (A cut at a line end, or inside the last number of a line, leaves a shorter file
    // that is still well-formed: no text parser can tell.)
    std::size_t cut = original.size() / 2;
    while (cut > 1 && original[cut - 1] != ' ') --cut;
    while (cut > 1 && original[cut - 1] == ' ') --cut;
    test::writeBytes(file, std::vector<std::uint8_t>(original.begin(), original.begin() + static_cast<long>(cut)));
    EXPECT_THROW(openAndReadAll(dataset), Error);
    // NaN-filled: every number replaced.
    std::string text(original.begin(), original.end());
    std::string nan_text;
    for (std::size_t i = 0; i < text.size(); ++i) {
      const bool digit = (text[i] >= '0' && text[i] <= '9');
      if (digit && (i == 0 || !(text[i - 1] >= '0' && text[i - 1] <= '9') )) nan_text += "nan";
      else if (!digit) nan_text += text[i];
    }
    test::writeText(file, nan_text);
    EXPECT_THROW(openAndReadAll(dataset), Error);
  }
}

TEST(MalformedInput, ImagesAndLabels) {
  const std::vector<std::pair<std::string, std::string>> files = {
      {"kitti-raw", "2011_09_26/2011_09_26_drive_0052_sync/image_02/data/0000000003.png"},
      {"kitti-object", "training/image_2/000002.png"},
      {"camvid", "CamVid/train/0001TP_006690.png"},
      {"camvid", "CamVid/trainannot/0001TP_006690.png"},
      {"label-images", "gt_label/kitti_15/000000.png"},
      {"label-images", "sequences/15/image_2/000000.png"},
      {"pointcloud", "scan.png"},
      {"semantic-kitti", "sequences/00/labels/000000.label"},
  };
  for (const auto& [fixture, relative] : files) {
    SCOPED_TRACE(fixture + "/" + relative);
    const fs::path root = test::copyFixture(fixture, "bad-image");
    const fs::path dataset = fixture == "kitti-raw" ? root / "2011_09_26/2011_09_26_drive_0052_sync" : root;
    const fs::path file = root / relative;
    const auto original = test::readBytes(file);
    for (const auto& variant : {std::vector<std::uint8_t>(original.begin(), original.begin() + static_cast<long>(original.size() / 3)),
                                test::garbageBytes(original.size()), std::vector<std::uint8_t>{}}) {
      test::writeBytes(file, variant);
      try {
        openAndReadAll(dataset);
        ADD_FAILURE() << "accepted a variant of " << variant.size() << " bytes";
      } catch (const Error& e) {
        EXPECT_EQ(e.kind(), ErrorKind::kCorrupt) << e.what();
        EXPECT_NE(std::string(e.what()).find(file.filename().string()), std::string::npos) << e.what();
      }
    }
  }
}

TEST(MalformedInput, PointClouds) {
  for (const char* name : {"scan.pcd", "second.ply"}) {
    SCOPED_TRACE(name);
    const fs::path root = test::copyFixture("pointcloud", "bad-cloud");
    const fs::path file = root / name;
    const auto original = test::readBytes(file);
    test::truncateTo(file, original.size() * 2 / 3);
    expectError([&] { openAndReadAll(root); }, ErrorKind::kCorrupt, name);
    test::writeBytes(file, test::garbageBytes(original.size()));
    expectError([&] { openAndReadAll(root); }, ErrorKind::kCorrupt, name);
    PointMatrix points = loadPointCloud(test::fixture(std::string("pointcloud/") + name));
    points(points.rows() / 2, 0) = std::numeric_limits<float>::infinity();
    savePointCloud(file, points);
    expectError([&] { openAndReadAll(root); }, ErrorKind::kCorrupt, "NaN or infinite");
  }
}

}  // namespace
}  // namespace semmap

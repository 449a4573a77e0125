#include "drivers/dataset_files.hpp"

#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>

#include "tests/common/test_data.hpp"
#include "tests/drivers/fixture_files.hpp"

namespace semmap {
namespace {
namespace fs = std::filesystem;
using test::expectError;

TEST(DatasetFiles, StemsSortNumericallyWhenAllDigits) {
  EXPECT_TRUE(stemLess("2", "10"));
  EXPECT_TRUE(stemLess("0000000070", "0000000073"));
  EXPECT_TRUE(stemLess("09", "10"));
  EXPECT_FALSE(stemLess("10", "2"));
  EXPECT_TRUE(stemLess("0001TP_006690", "0006R0_f00930"));  // lexicographic otherwise
  EXPECT_FALSE(stemLess("5", "5"));
}

TEST(DatasetFiles, ListsFramesByExtensionInNaturalOrder) {
  const fs::path dir = test::tempDir("list");
  for (const char* name : {"10.bin", "2.bin", "1.bin", "2.txt", "notes.bin.bak"}) test::writeText(dir / name, "x");
  fs::create_directory(dir / "3.bin");  // a folder is not a frame file
  const auto files = listFrameFiles(dir, ".bin");
  ASSERT_EQ(files.size(), 3u);
  EXPECT_EQ(files[0].stem, "1");
  EXPECT_EQ(files[1].stem, "2");
  EXPECT_EQ(files[2].stem, "10");
  expectError([&] { listFrameFiles(dir / "missing", ".bin"); }, ErrorKind::kNotFound, "missing");
}

TEST(DatasetFiles, FrameNumbersAndNames) {
  EXPECT_EQ(parseFrameNumber("0000000070"), 70u);
  EXPECT_EQ(parseFrameNumber("0"), 0u);
  EXPECT_FALSE(parseFrameNumber("12a"));
  EXPECT_FALSE(parseFrameNumber(""));
  EXPECT_FALSE(parseFrameNumber("1234567890123456789012"));
  EXPECT_EQ(frameFileName(73, ".txt"), "0000000073.txt");
}

TEST(DatasetFiles, ParsesNumbersAndRejectsJunk) {
  const auto v = parseNumbers(" 1.5e+00\t-2 +3 4.25\r\n", "here");
  ASSERT_EQ(v.size(), 4u);
  EXPECT_DOUBLE_EQ(v[0], 1.5);
  EXPECT_DOUBLE_EQ(v[1], -2.0);
  EXPECT_DOUBLE_EQ(v[2], 3.0);
  EXPECT_DOUBLE_EQ(v[3], 4.25);
  EXPECT_TRUE(parseNumbers("   ", "here").empty());
  expectError([] { parseNumbers("1 two 3", "calib.txt:4"); }, ErrorKind::kCorrupt, "calib.txt:4");
  expectError([] { parseNumbers("1 nan", "f"); }, ErrorKind::kCorrupt, "non-finite");
  expectError([] { parseNumbers("inf", "f"); }, ErrorKind::kCorrupt, "non-finite");
  expectError([] { parseNumbers("1.0.0", "f"); }, ErrorKind::kCorrupt, "not a number");
}

TEST(DatasetFiles, StemMatching) {
  const std::vector<FrameFile> scans = {{"1", "a/1.bin"}, {"2", "a/2.bin"}, {"5", "a/5.bin"}};
  const std::vector<FrameFile> labels = {{"2", "b/2.label"}, {"5", "b/5.label"}};
  const auto matched = matchByStem(scans, "a", labels);
  ASSERT_EQ(matched.size(), 3u);
  EXPECT_TRUE(matched[0].empty());
  EXPECT_EQ(matched[1], fs::path("b/2.label"));
  EXPECT_EQ(matched[2], fs::path("b/5.label"));
  const std::vector<FrameFile> stray = {{"3", "b/3.label"}};
  expectError([&] { matchByStem(scans, "a", stray); }, ErrorKind::kCorrupt, "3.label");
  requireSameStems(scans, "a", scans, "c");
  expectError([&] { requireSameStems(scans, "a", labels, "b"); }, ErrorKind::kCorrupt, "frame '1'");
}

TEST(DatasetFiles, ImagesDecodeOrFailClearly) {
  const fs::path dir = test::tempDir("images");
  const cv::Mat bgr(6, 8, CV_8UC3, cv::Scalar(10, 20, 30));
  ASSERT_TRUE(cv::imwrite((dir / "ok.png").string(), bgr));
  const cv::Mat read = readImageBgr(dir / "ok.png");
  EXPECT_EQ(read.size(), cv::Size(8, 6));
  EXPECT_EQ(read.at<cv::Vec3b>(0, 0), cv::Vec3b(10, 20, 30));
  EXPECT_EQ(imageSize(dir / "ok.png"), cv::Size(8, 6));
  expectError([&] { readImageGray8(dir / "ok.png"); }, ErrorKind::kCorrupt, "single-channel");

  test::writeBytes(dir / "garbage.png", test::garbageBytes(500));
  expectError([&] { readImageBgr(dir / "garbage.png"); }, ErrorKind::kCorrupt, "unreadable image");
  test::writeBytes(dir / "empty.png", {});
  expectError([&] { readImageBgr(dir / "empty.png"); }, ErrorKind::kCorrupt, "empty");
  auto png = test::readBytes(dir / "ok.png");
  png.resize(png.size() / 2);
  test::writeBytes(dir / "truncated.png", png);
  expectError([&] { readImageBgr(dir / "truncated.png"); }, ErrorKind::kCorrupt, "truncated.png");
  expectError([&] { readImageBgr(dir / "absent.png"); }, ErrorKind::kNotFound, "absent.png");
}

TEST(DatasetFiles, CalibrationLookupPrefersCalibDir) {
  const fs::path a = test::tempDir("calib-a"), b = test::tempDir("calib-b");
  test::writeText(a / "calib.txt", "P2: 1");
  test::writeText(b / "calib.txt", "P2: 2");
  EXPECT_EQ(findCalibrationFile("calib.txt", b.string(), a), b / "calib.txt");
  EXPECT_EQ(findCalibrationFile("calib.txt", std::nullopt, a), a / "calib.txt");
  EXPECT_EQ(findCalibrationFile("calib.txt", (a / "nothing").string(), a), a / "calib.txt");
  expectError([&] { findCalibrationFile("calib_imu_to_velo.txt", b.string(), a); }, ErrorKind::kNotFound, "--calib");
}

TEST(DatasetFiles, TextLinesStripCarriageReturns) {
  const fs::path dir = test::tempDir("lines");
  test::writeText(dir / "t.txt", "a\r\nb\n\nc");
  const auto lines = readTextLines(dir / "t.txt");
  ASSERT_EQ(lines.size(), 4u);
  EXPECT_EQ(lines[0], "a");
  EXPECT_EQ(lines[2], "");
  EXPECT_EQ(lines[3], "c");
}

}  // namespace
}  // namespace semmap

#include "drivers/label_images.hpp"

#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>

#include "tests/common/test_data.hpp"
#include "tests/drivers/fixture_files.hpp"

namespace semmap {
namespace {
namespace fs = std::filesystem;
using test::expectError;

ClassId id(const char* name) { return ClassSet::defaultSet().find(name).value(); }

/// Pixels of `ids` equal to `value`, counted straight from the file with OpenCV.
int countValue(const fs::path& file, int value) {
  const cv::Mat raw = cv::imread(file.string(), cv::IMREAD_UNCHANGED);
  return cv::countNonZero(raw == value);
}

int countColor(const fs::path& file, const Rgb& c) {
  const cv::Mat raw = cv::imread(file.string(), cv::IMREAD_COLOR);
  cv::Mat mask;
  cv::inRange(raw, cv::Scalar(c.b, c.g, c.r), cv::Scalar(c.b, c.g, c.r), mask);
  return cv::countNonZero(mask);
}

int countClass(const cv::Mat& labels, ClassId c) { return cv::countNonZero(labels == c.value); }

TEST(LabelImages, ConversionRejectsUnknownValues) {
  cv::Mat ids(2, 3, CV_8UC1, cv::Scalar(3));
  ids.at<std::uint8_t>(1, 2) = 40;
  expectError([&] { classImageFromCamvidIds(ids, "annot.png"); }, ErrorKind::kCorrupt, "pixel (2, 1) has value 40");
  cv::Mat colors(2, 2, CV_8UC3, cv::Scalar(128, 64, 128));  // BGR of road (128,64,128) is symmetric
  EXPECT_EQ(countClass(classImageFromPalette(colors, "x"), id("tarmac")), 4);
  colors.at<cv::Vec3b>(0, 1) = cv::Vec3b(0, 0, 192);  // BGR (0,0,192) = RGB (192,0,0): not in the palette
  expectError([&] { classImageFromPalette(colors, "lab.png"); }, ErrorKind::kCorrupt, "colour (192,0,0)");
}

TEST(LabelImages, TinyCamvid) {
  const auto source = openCamvid(test::fixture("camvid"), {});
  EXPECT_EQ(source->info().format, "camvid");
  ASSERT_EQ(source->size(), 1u);
  const Frame f = source->frame(0);
  EXPECT_EQ(f.id, "train/0001TP_006690");
  EXPECT_FALSE(f.hasScan());
  ASSERT_EQ(f.pixel_labels.size(), f.image_bgr.size());
  EXPECT_TRUE(f.camera.isValid());
  const fs::path annot = test::fixture("camvid/CamVid/trainannot/0001TP_006690.png");
  EXPECT_EQ(countClass(f.pixel_labels, id("tarmac")), countValue(annot, 3));
  EXPECT_EQ(countClass(f.pixel_labels, id("wall")), countValue(annot, 1));
}

TEST(LabelImages, TinySeq15LayoutSkipsUnlabelledImages) {
  const auto source = openLabelImages(test::fixture("label-images"), {});
  EXPECT_EQ(source->info().format, "label-images");
  ASSERT_EQ(source->size(), 1u);  // image 000001 has no label
  const Frame f = source->frame(0);
  EXPECT_EQ(f.id, "15/000000");
  const fs::path label = test::fixture("label-images/gt_label/kitti_15/000000.png");
  EXPECT_EQ(countClass(f.pixel_labels, id("tarmac")), countColor(label, {128, 64, 128}));
  EXPECT_EQ(f.camera.width, 64);
  // The camera is P2 of calib.txt (cropped with the fixture): cx moved by the crop.
  EXPECT_LT(f.camera.K(0, 2), 64.0);
}

TEST(LabelImages, MalformedLabelImages) {
  {
    const fs::path root = test::copyFixture("camvid", "camvid-size");
    const fs::path annot = root / "CamVid/trainannot/0001TP_006690.png";
    cv::imwrite(annot.string(), cv::Mat(10, 10, CV_8UC1, cv::Scalar(3)));
    expectError([&] { openCamvid(root, {})->frame(0); }, ErrorKind::kCorrupt, "label image is 10x10");
  }
  {
    const fs::path root = test::copyFixture("camvid", "camvid-rgb");
    cv::imwrite((root / "CamVid/trainannot/0001TP_006690.png").string(), cv::Mat(48, 64, CV_8UC3, cv::Scalar(3, 3, 3)));
    expectError([&] { openCamvid(root, {})->frame(0); }, ErrorKind::kCorrupt, "single-channel");
  }
  {
    const fs::path root = test::copyFixture("camvid", "camvid-missing");
    fs::remove(root / "CamVid/trainannot/0001TP_006690.png");
    expectError([&] { openCamvid(root, {}); }, ErrorKind::kCorrupt, "mismatched frames");
  }
  {
    const fs::path root = test::copyFixture("label-images", "labels-orphan");
    fs::copy_file(root / "gt_label/kitti_15/000000.png", root / "gt_label/kitti_15/000009.png");
    expectError([&] { openLabelImages(root, {}); }, ErrorKind::kCorrupt, "000009.png");
  }
  {
    const fs::path root = test::copyFixture("label-images", "labels-garbage");
    test::writeBytes(root / "gt_label/kitti_15/000000.png", test::garbageBytes(400));
    expectError([&] { openLabelImages(root, {})->frame(0); }, ErrorKind::kCorrupt, "unreadable image");
  }
}

TEST(LabelImages, RealCamvid) {
  SEMMAP_SHARED_OR_SKIP(root, "camvid");
  const auto source = openCamvid(root, {});
  ASSERT_EQ(source->size(), 12u);  // SOURCE.md: 12 training frames
  EXPECT_EQ(source->info().image_width, 480);
  EXPECT_EQ(source->info().image_height, 360);
  const Frame f = source->frame(0);
  const fs::path annot = fs::path(source->info().path) / "trainannot" / (f.id.substr(6) + ".png");
  EXPECT_EQ(countClass(f.pixel_labels, id("tarmac")), countValue(annot, 3));
  EXPECT_EQ(countClass(f.pixel_labels, id("pavement")), countValue(annot, 4));
  EXPECT_GT(countClass(f.pixel_labels, id("tarmac")), 0);
}

TEST(LabelImages, RealSeq15) {
  SEMMAP_SHARED_OR_SKIP(root, "kitti-odometry-seq15");
  const auto source = openLabelImages(root, {});
  ASSERT_EQ(source->size(), 1u);  // SOURCE.md: only frame 0 labelled
  const Frame f = source->frame(0);
  EXPECT_EQ(f.image_bgr.size(), cv::Size(1241, 376));
  EXPECT_DOUBLE_EQ(f.camera.K(0, 0), 718.856);  // SOURCE.md: P2 fx
  const fs::path label = fs::path(root) / "gt_label/kitti_15/000000.png";
  for (const auto& [name, rgb] : std::vector<std::pair<const char*, Rgb>>{{"tarmac", {128, 64, 128}},
                                                                          {"pavement", {0, 0, 192}},
                                                                          {"wall", {128, 0, 0}},
                                                                          {"foliage", {128, 128, 0}},
                                                                          {"vehicle", {64, 0, 128}}}) {
    EXPECT_EQ(countClass(f.pixel_labels, id(name)), countColor(label, rgb)) << name;
    EXPECT_GT(countColor(label, rgb), 0) << name;
  }
}

}  // namespace
}  // namespace semmap

#include "pipeline/segmentation.hpp"

#include <gtest/gtest.h>

#include <random>

#include "pipeline/error.hpp"

namespace semmap {
namespace {

/// Left half red, right half blue, with mild noise.
cv::Mat twoRegions(int w, int h) {
  cv::Mat image(h, w, CV_8UC3);
  std::mt19937 rng(1);
  std::uniform_int_distribution<int> noise(-6, 6);
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u) {
      const cv::Vec3b base = u < w / 2 ? cv::Vec3b(30, 30, 200) : cv::Vec3b(200, 60, 30);
      cv::Vec3b px;
      for (int c = 0; c < 3; ++c) px[c] = cv::saturate_cast<std::uint8_t>(base[c] + noise(rng));
      image.at<cv::Vec3b>(v, u) = px;
    }
  return image;
}

TEST(Segmentation, SeparatesTwoColourRegions) {
  const cv::Mat image = twoRegions(160, 80);
  for (const double scale : {1.0, 0.5}) {
    SegmentationOptions o;
    o.scale = scale;
    // The pre-smoothing blends the boundary column into a strip of its own colour: a minimum
    // size above one image column (80 px) lets FH merge it into a side.
    o.min_size_px = 200;
    const ImageSegmentation seg = segmentImage(image, o);
    EXPECT_EQ(seg.num_segments, 2) << "scale " << scale;
    EXPECT_EQ(seg.labels.type(), CV_32S);
    EXPECT_EQ(seg.labels.cols, static_cast<int>(160 * scale));
    const std::int32_t left = seg.segmentAt({20, 40}), right = seg.segmentAt({140, 40});
    EXPECT_NE(left, right);
    EXPECT_EQ(seg.segmentAt({70, 10}), left);
    EXPECT_EQ(seg.segmentAt({90, 70}), right);
    EXPECT_EQ(seg.segmentAt({-10, -10}), left);  // clamped at the border
    EXPECT_EQ(seg.segmentAt({1000, 1000}), right);
  }
}

TEST(Segmentation, RegionOfInterestKeepsFullImageCoordinates) {
  const cv::Mat image = twoRegions(160, 80);
  SegmentationOptions o;
  o.min_size_px = 200;
  // Only the right 100 columns: 20 red columns and the blue half.
  const ImageSegmentation seg = segmentImage(image, o, cv::Rect(60, 10, 100, 60));
  EXPECT_EQ(seg.origin_px, cv::Point(60, 10));
  EXPECT_EQ(seg.labels.cols, 50);
  EXPECT_EQ(seg.labels.rows, 30);
  EXPECT_NE(seg.segmentAt({65, 40}), seg.segmentAt({140, 40}));
  EXPECT_EQ(seg.segmentAt({0, 0}), seg.segmentAt({65, 12}));  // outside: clamped to the region
  // A region outside the image means the whole image.
  EXPECT_EQ(segmentImage(image, o, cv::Rect(500, 500, 10, 10)).labels.cols, 80);
}

TEST(Segmentation, LargerKGivesFewerSegments) {
  cv::Mat image(120, 160, CV_8UC3);
  cv::randu(image, cv::Scalar::all(0), cv::Scalar::all(255));
  SegmentationOptions fine, coarse;
  fine.k = 50;
  coarse.k = 2000;
  fine.scale = coarse.scale = 1.0;
  EXPECT_GT(segmentImage(image, fine).num_segments, segmentImage(image, coarse).num_segments);
}

TEST(Segmentation, RejectsBadImagesAndOptions) {
  EXPECT_THROW(segmentImage(cv::Mat(), SegmentationOptions{}), Error);
  EXPECT_THROW(segmentImage(cv::Mat(10, 10, CV_32FC3, cv::Scalar(0)), SegmentationOptions{}), Error);
  SegmentationOptions o;
  std::string why;
  o.scale = 1.5;
  EXPECT_FALSE(o.isValid(&why));
  EXPECT_NE(why.find("scale"), std::string::npos);
}

}  // namespace
}  // namespace semmap

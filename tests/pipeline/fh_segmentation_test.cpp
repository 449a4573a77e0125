#include "pipeline/fh_segmentation.hpp"

#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/ximgproc/segmentation.hpp>
#include <cmath>
#include <random>
#include <string>

#include "pipeline/error.hpp"
#include "tests/common/test_data.hpp"

namespace semmap {
namespace {

cv::Mat openCvLabels(const cv::Mat& image, const FhParams& p) {
  auto fh = cv::ximgproc::segmentation::createGraphSegmentation(p.sigma, static_cast<float>(p.k), p.min_size_px);
  cv::Mat labels;
  fh->processImage(image, labels);
  return labels;
}

/// Fraction of pixels whose labels are equal (both implementations number segments in raster
/// order of first appearance, so equal partitions give equal label images).
double identicalFraction(const cv::Mat& a, const cv::Mat& b) {
  return static_cast<double>(cv::countNonZero(a == b)) / static_cast<double>(a.total());
}

int maxLabel(const cv::Mat& labels) {
  double m = 0;
  cv::minMaxLoc(labels, nullptr, &m);
  return static_cast<int>(m);
}

cv::Mat sampleImageHalfScale() {
  const std::string path = test::sourceDir() +
                           "/data/sample/kitti-raw/2011_09_26/2011_09_26_drive_0052_sync/image_02/data/0000000000.png";
  const cv::Mat full = cv::imread(path, cv::IMREAD_COLOR);
  EXPECT_FALSE(full.empty()) << path;
  cv::Mat half;
  if (!full.empty()) cv::resize(full, half, cv::Size(), 0.5, 0.5, cv::INTER_AREA);
  return half;
}

TEST(FhSegmentation, GivesOpenCvsLabelsOnARealStreetImage) {
  const cv::Mat image = sampleImageHalfScale();
  ASSERT_FALSE(image.empty());
  for (const FhParams p : {FhParams{0.5, 300, 50}, FhParams{0.8, 100, 20}, FhParams{0.0, 1000, 200}}) {
    int n = 0;
    const cv::Mat ours = segmentFh(image, p, &n);
    const cv::Mat reference = openCvLabels(image, p);
    ASSERT_EQ(ours.size(), reference.size());
    ASSERT_EQ(ours.type(), CV_32S);
    EXPECT_EQ(n, maxLabel(ours) + 1);
    // Equal up to ties among exactly equal edge weights (OpenCV's std::sort is unstable): on
    // real images that has moved no pixel so far; allow a thin boundary's worth.
    EXPECT_NEAR(n, maxLabel(reference) + 1, 2) << "k " << p.k;
    EXPECT_GT(identicalFraction(ours, reference), 0.995) << "k " << p.k;
  }
}

TEST(FhSegmentation, AgreesWithOpenCvOnNoiseAndGrey) {
  cv::Mat noise(90, 120, CV_8UC3);
  cv::randu(noise, cv::Scalar::all(0), cv::Scalar::all(255));
  cv::Mat grey;
  cv::cvtColor(noise, grey, cv::COLOR_BGR2GRAY);
  for (const cv::Mat& image : {noise, grey}) {
    const FhParams p{0.5, 500, 30};
    int n = 0;
    const cv::Mat ours = segmentFh(image, p, &n);
    const cv::Mat reference = openCvLabels(image, p);
    EXPECT_EQ(n, maxLabel(reference) + 1) << image.channels() << " channels";
    EXPECT_GT(identicalFraction(ours, reference), 0.98) << image.channels() << " channels";
  }
}

TEST(FhSegmentation, NumbersSegmentsInRasterOrderAndEnforcesMinimumSize) {
  // Four flat quadrants: four segments, numbered as a raster scan meets them.
  cv::Mat image(40, 60, CV_8UC3, cv::Scalar(10, 10, 10));
  image(cv::Rect(30, 0, 30, 20)).setTo(cv::Scalar(200, 10, 10));
  image(cv::Rect(0, 20, 30, 20)).setTo(cv::Scalar(10, 200, 10));
  image(cv::Rect(30, 20, 30, 20)).setTo(cv::Scalar(10, 10, 200));
  // A 3×3 speck, below the minimum size, is absorbed.
  image(cv::Rect(10, 5, 3, 3)).setTo(cv::Scalar(255, 255, 255));
  int n = 0;
  const cv::Mat labels = segmentFh(image, {0.0, 10, 20}, &n);
  EXPECT_EQ(n, 4);
  EXPECT_EQ(labels.at<std::int32_t>(0, 0), 0);
  EXPECT_EQ(labels.at<std::int32_t>(0, 59), 1);
  EXPECT_EQ(labels.at<std::int32_t>(39, 0), 2);
  EXPECT_EQ(labels.at<std::int32_t>(39, 59), 3);
  EXPECT_EQ(labels.at<std::int32_t>(6, 11), 0);

  const cv::Mat flat(30, 30, CV_8UC1, cv::Scalar(7));
  EXPECT_EQ(maxLabel(segmentFh(flat, {}, &n)), 0);
  EXPECT_EQ(n, 1);
  const cv::Mat one_pixel(1, 1, CV_8UC3, cv::Scalar(1, 2, 3));
  EXPECT_EQ(segmentFh(one_pixel, {}, &n).total(), 1u);
  EXPECT_EQ(n, 1);
}

TEST(FhSegmentation, RejectsBadInput) {
  int n = 0;
  EXPECT_EQ(test::errorOf([&] { segmentFh(cv::Mat(), {}, &n); }).where(), "image");
  EXPECT_EQ(test::errorOf([&] { segmentFh(cv::Mat(4, 4, CV_32FC3, cv::Scalar(0)), {}, &n); }).where(), "image");
  EXPECT_EQ(test::errorOf([&] { segmentFh(cv::Mat(4, 4, CV_8UC2, cv::Scalar(0)), {}, &n); }).where(), "image");
  const cv::Mat ok(4, 4, CV_8UC3, cv::Scalar(0));
  EXPECT_EQ(test::errorOf([&] { segmentFh(ok, {-1.0, 300, 50}, &n); }).where(), "params");
  EXPECT_EQ(test::errorOf([&] { segmentFh(ok, {0.5, 0.0, 50}, &n); }).where(), "params");
  EXPECT_EQ(test::errorOf([&] { segmentFh(ok, {0.5, 300, 0}, &n); }).where(), "params");
  EXPECT_EQ(test::errorOf([&] { segmentFh(ok, {std::nan(""), 300, 50}, &n); }).where(), "params");
}

}  // namespace
}  // namespace semmap

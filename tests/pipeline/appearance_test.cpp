#include "pipeline/appearance.hpp"

#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>
#include <random>

#include "pipeline/error.hpp"

namespace semmap {
namespace {

using namespace feature_col;

FeatureMatrix featuresAt(const cv::Mat& image, const std::vector<Eigen::Vector2f>& uv,
                         const AppearanceOptions& options = {}, const std::vector<float>& depth = {}) {
  FeatureMatrix full = FeatureMatrix::Zero(static_cast<Eigen::Index>(uv.size()), kFullDims);
  computeAppearanceFeatures(image, uv, depth, options, full);
  return full;
}

Eigen::VectorXf hueHist(const FeatureMatrix& f, Eigen::Index row = 0) { return f.row(row).segment(kHueHist, kBins); }
Eigen::VectorXf satHist(const FeatureMatrix& f, Eigen::Index row = 0) { return f.row(row).segment(kSatHist, kBins); }

TEST(Appearance, PureRedGreenBluePatchesFallInTheirHueBins) {
  // Bin k is centred on k · 24°: red 0° → 0, green 120° → 5, blue 240° → 10.
  const std::vector<std::pair<cv::Scalar, int>> colours{
      {cv::Scalar(0, 0, 255), 0}, {cv::Scalar(0, 255, 0), 5}, {cv::Scalar(255, 0, 0), 10}};
  for (const auto& [bgr, bin] : colours) {
    const cv::Mat image(60, 80, CV_8UC3, bgr);
    const FeatureMatrix f = featuresAt(image, {{40, 30}});
    EXPECT_FLOAT_EQ(f(0, kHueHist + bin), 1.0f) << "expected bin " << bin;
    EXPECT_FLOAT_EQ(hueHist(f).sum(), 1.0f);
    EXPECT_FLOAT_EQ(f(0, kSatHist + kBins - 1), 1.0f);  // fully saturated
    EXPECT_FLOAT_EQ(satHist(f).sum(), 1.0f);
    EXPECT_FLOAT_EQ(f(0, kHueStd), 0.0f);
    EXPECT_FLOAT_EQ(f(0, kSatStd), 0.0f);
  }
}

TEST(Appearance, GreyPatchHasNoHueAndZeroSaturation) {
  const cv::Mat image(60, 80, CV_8UC3, cv::Scalar(128, 128, 128));
  const FeatureMatrix f = featuresAt(image, {{40, 30}});
  EXPECT_FLOAT_EQ(hueHist(f).sum(), 0.0f);  // achromatic: hue is meaningless, so nothing votes
  EXPECT_FLOAT_EQ(f(0, kSatHist), 1.0f);
  EXPECT_FLOAT_EQ(satHist(f).sum(), 1.0f);
  EXPECT_FLOAT_EQ(f(0, kHueStd), 0.0f);
  EXPECT_FLOAT_EQ(f(0, kSatStd), 0.0f);
}

TEST(Appearance, HueHistogramSumsToTheChromaticFraction) {
  cv::Mat image(60, 80, CV_8UC3, cv::Scalar(128, 128, 128));
  image(cv::Rect(0, 0, 40, 60)).setTo(cv::Scalar(0, 0, 255));  // left half red
  // Window 15×15 centred on u = 40: columns 33..47, 7 of them (33..39) red.
  const FeatureMatrix f = featuresAt(image, {{40, 30}});
  EXPECT_NEAR(hueHist(f).sum(), 7.0f / 15.0f, 1e-6f);
  EXPECT_NEAR(f(0, kHueHist), 7.0f / 15.0f, 1e-6f);
  EXPECT_NEAR(satHist(f).sum(), 1.0f, 1e-6f);
  EXPECT_GT(f(0, kSatStd), 0.4f);  // half 0, half 1: std 0.5
  EXPECT_FLOAT_EQ(f(0, kHueStd), 0.0f);  // the chromatic pixels all share one hue
}

TEST(Appearance, HueStandardDeviationIsCircular) {
  // Stripes of hue 350° and 10° are 20° apart across red, not 340°.
  cv::Mat hsv(40, 40, CV_8UC3);
  for (int v = 0; v < 40; ++v)
    for (int u = 0; u < 40; ++u) hsv.at<cv::Vec3b>(v, u) = cv::Vec3b(u % 2 ? 249 : 7, 255, 255);  // _FULL hue
  cv::Mat bgr;
  cv::cvtColor(hsv, bgr, cv::COLOR_HSV2BGR_FULL);
  const FeatureMatrix f = featuresAt(bgr, {{20, 20}});
  // ±10° about red: 10/360 ≈ 0.028 turns (small-angle circular std ≈ linear std).
  EXPECT_NEAR(f(0, kHueStd), 10.0f / 360.0f, 0.006f);
  EXPECT_GT(f(0, kHueHist) + f(0, kHueHist + kBins - 1), 0.99f);
}

TEST(Appearance, WindowIsClippedAtTheImageBorder) {
  const cv::Mat image(30, 30, CV_8UC3, cv::Scalar(0, 200, 0));
  const FeatureMatrix f = featuresAt(image, {{0, 0}, {29, 29}, {-5, 100}});
  for (Eigen::Index r = 0; r < 3; ++r) {
    EXPECT_NEAR(satHist(f, r).sum(), 1.0f, 1e-6f);
    EXPECT_NEAR(hueHist(f, r).sum(), 1.0f, 1e-6f);
  }
}

TEST(Appearance, NormalisedImagePosition) {
  const cv::Mat image(100, 200, CV_8UC3, cv::Scalar(10, 20, 30));
  const FeatureMatrix f = featuresAt(image, {{-0.5f, -0.5f}, {99.5f, 49.5f}, {199.5f, 99.5f}});
  EXPECT_FLOAT_EQ(f(0, kImageX), 0.0f);
  EXPECT_FLOAT_EQ(f(0, kImageY), 0.0f);
  EXPECT_FLOAT_EQ(f(1, kImageX), 0.5f);
  EXPECT_FLOAT_EQ(f(1, kImageY), 0.5f);
  EXPECT_FLOAT_EQ(f(2, kImageX), 1.0f);
  EXPECT_FLOAT_EQ(f(2, kImageY), 1.0f);
}

TEST(Appearance, DescriptorScaleShrinksWithDistance) {
  AppearanceOptions o;
  const float near = descriptorSizePx(4, o), mid = descriptorSizePx(8, o), far = descriptorSizePx(16, o);
  EXPECT_GT(near, mid);
  EXPECT_GT(mid, far);
  EXPECT_NEAR(mid / far, 2.0f, 1e-4f);  // inversely proportional between the clamps
  EXPECT_FLOAT_EQ(descriptorSizePx(0.1f, o), static_cast<float>(o.max_descriptor_size_px));
  EXPECT_FLOAT_EQ(descriptorSizePx(1000, o), static_cast<float>(o.min_descriptor_size_px));
  EXPECT_FLOAT_EQ(descriptorSizePx(-1, o), descriptorSizePx(static_cast<float>(o.default_depth_m), o));
}

TEST(Appearance, DescriptorIsUnitLengthAndDependsOnScale) {
  cv::Mat image(200, 200, CV_8UC3);
  cv::randu(image, cv::Scalar::all(0), cv::Scalar::all(255));
  cv::GaussianBlur(image, image, cv::Size(0, 0), 2.0);
  AppearanceOptions o;
  o.compute_descriptor = true;
  const FeatureMatrix f = featuresAt(image, {{100, 100}, {100, 100}}, o, {3.0f, 30.0f});
  const Eigen::VectorXf a = f.row(0).segment(kDescriptor, kDescriptorDims);
  const Eigen::VectorXf b = f.row(1).segment(kDescriptor, kDescriptorDims);
  EXPECT_NEAR(a.norm(), 1.0f, 1e-4f);
  EXPECT_NEAR(b.norm(), 1.0f, 1e-4f);
  EXPECT_GE(a.minCoeff(), 0.0f);
  EXPECT_GT((a - b).norm(), 0.05f);  // a different scale sees a different patch
  // Without the option, the descriptor columns stay zero.
  const FeatureMatrix g = featuresAt(image, {{100, 100}});
  EXPECT_TRUE(g.row(0).segment(kDescriptor, kDescriptorDims).isZero());
}

TEST(Appearance, RejectsEmptyOrNonColourImages) {
  FeatureMatrix full = FeatureMatrix::Zero(1, kFullDims);
  EXPECT_THROW(computeAppearanceFeatures(cv::Mat(), {{0, 0}}, {}, AppearanceOptions{}, full), Error);
  EXPECT_THROW(computeAppearanceFeatures(cv::Mat(10, 10, CV_8UC1, cv::Scalar(0)), {{0, 0}}, {}, AppearanceOptions{}, full),
               Error);
}

TEST(Appearance, OptionsValidation) {
  AppearanceOptions o;
  std::string why;
  EXPECT_TRUE(o.isValid(&why));
  o.window_px = 14;
  EXPECT_FALSE(o.isValid(&why));
  EXPECT_NE(why.find("window_px"), std::string::npos);
}

}  // namespace
}  // namespace semmap

#include "pipeline/appearance.hpp"

#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>
#include <algorithm>
#include <cmath>
#include <random>
#include <tuple>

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
  o.descriptor = TextureDescriptor::kSift;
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


// ---- the gradient-orientation histogram (TextureDescriptor::kGradientHistogram) ------------------

Eigen::VectorXf descriptorOf(const FeatureMatrix& f, Eigen::Index row = 0) { return f.row(row).segment(kDescriptor, kDescriptorDims); }

AppearanceOptions gradientHistogram() {
  AppearanceOptions o;
  o.descriptor = TextureDescriptor::kGradientHistogram;
  return o;
}

/// The descriptor as appearance.hpp specifies it, summed pixel by pixel (no integral images).
Eigen::VectorXf directGradientHistogram(const cv::Mat& bgr, const Eigen::Vector2f& uv, float depth, const AppearanceOptions& o) {
  cv::Mat gray;
  cv::cvtColor(bgr, gray, cv::COLOR_BGR2GRAY);
  const int half = std::max(1, static_cast<int>(std::lround(3.0f * descriptorSizePx(depth, o))));
  const int cu = static_cast<int>(std::lround(uv.x())), cv_ = static_cast<int>(std::lround(uv.y()));
  const int us[3] = {cu - half, cu, cu + half}, vs[3] = {cv_ - half, cv_, cv_ + half};
  Eigen::VectorXd d = Eigen::VectorXd::Zero(kDescriptorDims);
  const auto at = [&](int x, int y) {
    return static_cast<int>(gray.at<std::uint8_t>(std::clamp(y, 0, gray.rows - 1), std::clamp(x, 0, gray.cols - 1)));
  };
  for (int r = 0; r < 2; ++r)
    for (int c = 0; c < 2; ++c)
      for (int y = std::max(0, vs[r]); y < std::min(gray.rows, vs[r + 1]); ++y)
        for (int x = std::max(0, us[c]); x < std::min(gray.cols, us[c + 1]); ++x) {
          const int gx = at(x + 1, y) - at(x - 1, y), gy = at(x, y + 1) - at(x, y - 1);
          if (gx == 0 && gy == 0) continue;
          double angle = std::atan2(gy, gx);
          if (angle < 0) angle += 2 * M_PI;
          const double pos = angle * 8 / (2 * M_PI);
          const int b0 = static_cast<int>(pos) % 8;
          const double m = std::lround(8.0 * std::hypot(gx, gy));
          const double w1 = std::min(m, static_cast<double>(std::lround(8.0 * std::hypot(gx, gy) * (pos - std::floor(pos)))));
          d[(r * 2 + c) * 8 + b0] += m - w1;
          d[(r * 2 + c) * 8 + (b0 + 1) % 8] += w1;
        }
  if (d.norm() == 0) return d.cast<float>();
  d /= d.norm();
  d = d.cwiseMin(0.2);
  return (d / d.norm()).cast<float>();
}

TEST(GradientHistogram, EqualsTheDirectSumAtEveryScaleAndAtTheBorder) {
  cv::Mat image(120, 260, CV_8UC3);
  cv::randu(image, cv::Scalar::all(0), cv::Scalar::all(255));
  cv::GaussianBlur(image, image, cv::Size(0, 0), 1.5);
  const std::vector<Eigen::Vector2f> uv{{130, 60}, {3, 2}, {258.6f, 119}, {40.4f, 100.7f}, {200, 10}};
  const std::vector<float> depth{4.0f, 12.0f, 30.0f, 0.5f, -1.0f};  // window 96, 36, 14, 96, default px
  const FeatureMatrix f = featuresAt(image, uv, gradientHistogram(), depth);
  for (std::size_t i = 0; i < uv.size(); ++i) {
    const Eigen::VectorXf expected = directGradientHistogram(image, uv[i], depth[i], gradientHistogram());
    const Eigen::VectorXf got = descriptorOf(f, static_cast<Eigen::Index>(i));
    for (int k = 0; k < kDescriptorDims; ++k) EXPECT_NEAR(got[k], expected[k], 1e-5f) << "point " << i << " dim " << k;
    EXPECT_NEAR(got.norm(), 1.0f, 1e-4f) << "point " << i;
  }
}

TEST(GradientHistogram, AnEdgeFallsInTheBinOfItsGradient) {
  // Dark to bright along +u: gradient angle 0 → bin 0 in every cell; along +v: 90° → bin 2;
  // along the diagonal (+u, +v): 45° → bin 1.
  const int n = 101;
  for (const auto& [du, dv, bin] : std::vector<std::tuple<int, int, int>>{{1, 0, 0}, {0, 1, 2}, {1, 1, 1}, {-1, 0, 4}}) {
    cv::Mat image(n, n, CV_8UC3);
    for (int v = 0; v < n; ++v)
      for (int u = 0; u < n; ++u) image.at<cv::Vec3b>(v, u) = cv::Vec3b::all((u - 50) * du + (v - 50) * dv > 0 ? 220 : 30);
    const Eigen::VectorXf d = descriptorOf(featuresAt(image, {{50, 50}}, gradientHistogram(), {8.0f}));
    double in_bin = 0, total = 0;
    for (int k = 0; k < kDescriptorDims; ++k) {
      total += d[k];
      if (k % 8 == bin) in_bin += d[k];
    }
    EXPECT_GT(in_bin / total, 0.99) << "edge " << du << "," << dv;
  }
}

TEST(GradientHistogram, FlatPatchIsZeroAndScaleMatters) {
  const cv::Mat flat(80, 80, CV_8UC3, cv::Scalar(90, 120, 150));
  EXPECT_TRUE(descriptorOf(featuresAt(flat, {{40, 40}}, gradientHistogram(), {5.0f})).isZero());
  cv::Mat image(200, 200, CV_8UC3);
  cv::randu(image, cv::Scalar::all(0), cv::Scalar::all(255));
  cv::GaussianBlur(image, image, cv::Size(0, 0), 2.0);
  const FeatureMatrix f = featuresAt(image, {{100, 100}, {100, 100}}, gradientHistogram(), {3.0f, 30.0f});
  EXPECT_GT((descriptorOf(f, 0) - descriptorOf(f, 1)).norm(), 0.05f);
  // No points: nothing to do, no throw.
  FeatureMatrix none = FeatureMatrix::Zero(0, kFullDims);
  computeAppearanceFeatures(image, {}, {}, gradientHistogram(), none);
}

}  // namespace
}  // namespace semmap

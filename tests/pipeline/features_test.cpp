#include "pipeline/features.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <set>

namespace semmap {
namespace {

using namespace feature_col;

TEST(FeatureSpec, DimensionsOfTableThree) {
  EXPECT_EQ(FeatureSpec{FeatureSetKind::kMinimal}.dims(), 33);
  EXPECT_EQ(FeatureSpec{FeatureSetKind::kIcra07}.dims(), 35);
  EXPECT_EQ(FeatureSpec{FeatureSetKind::kExtGeom}.dims(), 36);
  EXPECT_EQ(FeatureSpec{FeatureSetKind::kExtGeomTexture}.dims(), 36 + kDescriptorDims);
  EXPECT_EQ(FeatureSpec{FeatureSetKind::kExtGeomRemission}.dims(), 37);  // semmap's: extgeom + remission
  EXPECT_EQ(FeatureSpec{FeatureSetKind::kExtGeomHog}.dims(), 36 + kDescriptorDims);
  EXPECT_EQ(FeatureSpec{FeatureSetKind::kExtGeomHogRemission}.dims(), 37 + kDescriptorDims);
}

TEST(FeatureSpec, NamesRoundTrip) {
  for (const char* name : {"minimal", "icra07", "extgeom", "extgeom-texture", "extgeom-remission", "extgeom-hog",
                           "extgeom-hog-remission"}) {
    const auto spec = FeatureSpec::fromName(name);
    ASSERT_TRUE(spec.has_value()) << name;
    EXPECT_EQ(spec->name(), name);
  }
  EXPECT_FALSE(FeatureSpec::fromName("").has_value());
  EXPECT_FALSE(FeatureSpec::fromName("Minimal").has_value());
  EXPECT_FALSE(FeatureSpec::fromName("surf").has_value());
}

TEST(FeatureSpec, ColumnsAreDistinctAscendingAndInRange) {
  for (const auto kind : {FeatureSetKind::kMinimal, FeatureSetKind::kIcra07, FeatureSetKind::kExtGeom,
                          FeatureSetKind::kExtGeomTexture, FeatureSetKind::kExtGeomRemission, FeatureSetKind::kExtGeomHog,
                          FeatureSetKind::kExtGeomHogRemission}) {
    const auto cols = FeatureSpec{kind}.columns();
    EXPECT_TRUE(std::is_sorted(cols.begin(), cols.end()));
    EXPECT_EQ(std::set<int>(cols.begin(), cols.end()).size(), cols.size());
    EXPECT_GE(cols.front(), 0);
    EXPECT_LT(cols.back(), kFullDims);
  }
}

TEST(FeatureSpec, SetsContainWhatTableThreeSays) {
  const auto has = [](FeatureSetKind kind, int col) {
    const auto cols = FeatureSpec{kind}.columns();
    return std::find(cols.begin(), cols.end(), col) != cols.end();
  };
  for (const auto kind : {FeatureSetKind::kMinimal, FeatureSetKind::kIcra07, FeatureSetKind::kExtGeom,
                          FeatureSetKind::kExtGeomTexture}) {
    // Minimal: normal orientation, image position, hue and saturation histograms.
    EXPECT_TRUE(has(kind, kNormalCos));
    EXPECT_TRUE(has(kind, kImageX) && has(kind, kImageY));
    for (int b = 0; b < kBins; ++b) EXPECT_TRUE(has(kind, kHueHist + b) && has(kind, kSatHist + b));
  }
  EXPECT_TRUE(has(FeatureSetKind::kIcra07, kHueStd) && has(FeatureSetKind::kIcra07, kSatStd));
  EXPECT_FALSE(has(FeatureSetKind::kIcra07, kHeight));
  for (const auto kind : {FeatureSetKind::kExtGeom, FeatureSetKind::kExtGeomTexture}) {
    EXPECT_TRUE(has(kind, kPlaneFit) && has(kind, kPatchSize) && has(kind, kHeight));
    EXPECT_FALSE(has(kind, kHueStd));
  }
  EXPECT_TRUE(has(FeatureSetKind::kExtGeomTexture, kDescriptor + kDescriptorDims - 1));
  EXPECT_FALSE(has(FeatureSetKind::kExtGeom, kDescriptor));
  // extgeom-remission: extgeom's columns plus the remission, nothing else.
  std::vector<int> with_remission = FeatureSpec{FeatureSetKind::kExtGeom}.columns();
  with_remission.push_back(kRemission);
  EXPECT_EQ(FeatureSpec{FeatureSetKind::kExtGeomRemission}.columns(), with_remission);
  EXPECT_FALSE(has(FeatureSetKind::kExtGeom, kRemission));
  EXPECT_FALSE(has(FeatureSetKind::kExtGeomTexture, kRemission));
  EXPECT_NE(FeatureSpec{FeatureSetKind::kExtGeomTexture}.descriptor(), TextureDescriptor::kNone);
  EXPECT_EQ(FeatureSpec{FeatureSetKind::kExtGeom}.descriptor(), TextureDescriptor::kNone);
  EXPECT_EQ(FeatureSpec{FeatureSetKind::kExtGeomTexture}.descriptor(), TextureDescriptor::kSift);
  EXPECT_EQ(FeatureSpec{FeatureSetKind::kExtGeomHog}.descriptor(), TextureDescriptor::kGradientHistogram);
  EXPECT_EQ(FeatureSpec{FeatureSetKind::kExtGeomRemission}.descriptor(), TextureDescriptor::kNone);
  // extgeom-hog-remission: extgeom-texture's columns (another descriptor in them) plus the remission.
  std::vector<int> hog_remission = FeatureSpec{FeatureSetKind::kExtGeomTexture}.columns();
  hog_remission.push_back(kRemission);
  EXPECT_EQ(FeatureSpec{FeatureSetKind::kExtGeomHogRemission}.columns(), hog_remission);
  EXPECT_EQ(FeatureSpec{FeatureSetKind::kExtGeomHog}.columns(), FeatureSpec{FeatureSetKind::kExtGeomTexture}.columns());
}

TEST(FeatureSpec, AppearanceColumnsStartAtImagePosition) {
  EXPECT_FALSE(FeatureSpec::isAppearanceColumn(kHeight));
  EXPECT_TRUE(FeatureSpec::isAppearanceColumn(kImageX));
  EXPECT_TRUE(FeatureSpec::isAppearanceColumn(kDescriptor));
  EXPECT_FALSE(FeatureSpec::isAppearanceColumn(kRemission));  // the scan's, so the geometry expert's
}

TEST(FeatureSpec, RemissionIsClampedAndNonFiniteIsZero) {
  EXPECT_FLOAT_EQ(remissionFeature(0.25f), 0.25f);
  EXPECT_FLOAT_EQ(remissionFeature(1.7f), 1.0f);
  EXPECT_FLOAT_EQ(remissionFeature(-0.1f), 0.0f);
  EXPECT_FLOAT_EQ(remissionFeature(std::nanf("")), 0.0f);
  EXPECT_FLOAT_EQ(remissionFeature(std::numeric_limits<float>::infinity()), 1.0f);
}

}  // namespace
}  // namespace semmap

#include "pipeline/ground_split.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

namespace semmap {
namespace {

struct SplitData {
  std::vector<float> height, cos;
  std::vector<std::uint8_t> ground;
};

/// Ground near height 0 on level patches; walls tall and vertical; low clutter (bushes, car
/// bumpers) overlapping the ground in height but not in orientation, and some tilted ground.
SplitData syntheticScene(int n, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> road_h(0.0f, 0.05f);
  std::uniform_real_distribution<float> u01(0.0f, 1.0f);
  SplitData d;
  for (int i = 0; i < n; ++i) {
    const float r = u01(rng);
    if (r < 0.5f) {  // ground
      d.height.push_back(road_h(rng));
      d.cos.push_back(0.93f + 0.07f * u01(rng));
      d.ground.push_back(1);
    } else if (r < 0.8f) {  // walls
      d.height.push_back(5.0f * u01(rng));
      d.cos.push_back(0.3f * u01(rng));
      d.ground.push_back(0);
    } else {  // low clutter with random orientation
      d.height.push_back(0.1f + 1.4f * u01(rng));
      d.cos.push_back(u01(rng));
      d.ground.push_back(0);
    }
  }
  return d;
}

TEST(GroundSplit, MatchesBruteForceOnTheGrid) {
  const SplitData d = syntheticScene(3000, 1);
  GroundSplitOptions options;
  options.steps = 30;
  options.low_band = false;  // the paper's two thresholds
  const GroundSplitFit fit = fitGroundSplit(d.height, d.cos, d.ground, options);
  ASSERT_EQ(fit.error.rows(), 30);
  double best = 1.0;
  for (int k = 0; k < 30; ++k) {
    for (int j = 0; j < 30; ++j) {
      const GroundSplit s{fit.height_grid[k], fit.cos_grid[j], 0.0f};
      const double e = groundSplitError(s, d.height, d.cos, d.ground);
      EXPECT_NEAR(fit.error(k, j), e, 1e-6) << k << "," << j;
      best = std::min(best, e);
    }
  }
  EXPECT_NEAR(fit.split.training_error, best, 1e-6);
}

TEST(GroundSplit, FindsTheGapAndGeneralises) {
  const SplitData train = syntheticScene(20000, 2), test = syntheticScene(20000, 3);
  const GroundSplitFit fit = fitGroundSplit(train.height, train.cos, train.ground);
  EXPECT_EQ(fit.num_ground + fit.num_non_ground, 20000u);
  // Ground heights are within ~3 sigma (0.15 m); the clutter starts at 0.1 m with random cos.
  EXPECT_GT(fit.split.max_height_m, 0.05f);
  EXPECT_LT(fit.split.max_height_m, 0.4f);
  EXPECT_GT(fit.split.min_normal_cos, 0.6f);
  EXPECT_LT(fit.split.min_normal_cos, 0.95f);
  EXPECT_LT(fit.split.training_error, 0.03f);
  EXPECT_NEAR(groundSplitError(fit.split, test.height, test.cos, test.ground), fit.split.training_error, 0.01);
}

/// syntheticScene plus kerb faces: ground points 0–0.12 m up in vertical patches.
SplitData withKerbs(int n, std::uint32_t seed) {
  SplitData d = syntheticScene(n, seed);
  std::mt19937 rng(seed + 100);
  std::uniform_real_distribution<float> u01(0.0f, 1.0f);
  for (int i = 0; i < n / 10; ++i) {
    d.height.push_back(0.12f * u01(rng));
    d.cos.push_back(0.2f * u01(rng));
    d.ground.push_back(1);
  }
  return d;
}

TEST(GroundSplit, LowBandMatchesBruteForceOnTheGrid) {
  const SplitData d = withKerbs(3000, 4);
  GroundSplitOptions options;
  options.steps = 20;
  const GroundSplitFit fit = fitGroundSplit(d.height, d.cos, d.ground, options);
  double best = 1.0;
  for (int k = 0; k < 20; ++k)
    for (int j = 0; j < 20; ++j)
      for (int k0 = -1; k0 < k; ++k0) {
        GroundSplit s{fit.height_grid[k], fit.cos_grid[j], 0.0f};
        if (k0 >= 0) s.low_height_m = fit.height_grid[k0];
        best = std::min(best, groundSplitError(s, d.height, d.cos, d.ground));
      }
  EXPECT_NEAR(fit.split.training_error, best, 1e-6);
  EXPECT_NEAR(groundSplitError(fit.split, d.height, d.cos, d.ground), fit.split.training_error, 1e-6);
}

TEST(GroundSplit, LowBandTakesKerbFacesAndStaysOffWithout) {
  const SplitData train = withKerbs(20000, 5), test = withKerbs(20000, 6);
  GroundSplitOptions paper;
  paper.low_band = false;
  const GroundSplitFit two = fitGroundSplit(train.height, train.cos, train.ground, paper);
  const GroundSplitFit three = fitGroundSplit(train.height, train.cos, train.ground);
  EXPECT_TRUE(std::isinf(two.split.low_height_m));
  // Kerb faces reach 0.12 m, clutter starts at 0.1 m: the band ends between.
  ASSERT_TRUE(std::isfinite(three.split.low_height_m));
  EXPECT_GT(three.split.low_height_m, 0.08f);
  EXPECT_LT(three.split.low_height_m, 0.14f);
  EXPECT_LE(three.split.low_height_m, three.split.max_height_m);
  // The two thresholds take the kerbs too by giving up the normal below ~0.12 m, and then lose
  // the level ground above it: the band does better on unseen data.
  EXPECT_LT(groundSplitError(three.split, test.height, test.cos, test.ground),
            groundSplitError(two.split, test.height, test.cos, test.ground) - 0.002);
}

TEST(GroundSplit, SkipsNonFiniteAndHandlesEmpty) {
  std::vector<float> h{0.0f, std::nanf(""), 3.0f}, c{1.0f, 1.0f, std::numeric_limits<float>::infinity()};
  std::vector<std::uint8_t> g{1, 1, 0};
  const GroundSplitFit fit = fitGroundSplit(h, c, g);
  EXPECT_EQ(fit.num_ground, 1u);
  EXPECT_EQ(fit.num_non_ground, 0u);
  EXPECT_EQ(groundSplitError(fit.split, h, c, g), 0.0);

  const GroundSplitFit empty = fitGroundSplit({}, {}, {});
  EXPECT_EQ(empty.split.training_error, 0.0f);
}

TEST(GroundSplit, OptionsValidity) {
  GroundSplitOptions o;
  std::string why;
  EXPECT_TRUE(o.isValid(&why));
  o.steps = 1;
  EXPECT_FALSE(o.isValid(&why));
  EXPECT_NE(why.find("steps"), std::string::npos);
}

}  // namespace
}  // namespace semmap

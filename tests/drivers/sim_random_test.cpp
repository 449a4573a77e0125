#include "drivers/sim/random.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

namespace semmap::sim {
namespace {

TEST(SimRandom, SameSeedSameStreamDifferentSeedDifferentStream) {
  Rng a(42), b(42), c(43);
  bool differs = false;
  for (int i = 0; i < 100; ++i) {
    const std::uint64_t x = a.next();
    EXPECT_EQ(x, b.next());
    differs = differs || x != c.next();
  }
  EXPECT_TRUE(differs);
}

TEST(SimRandom, UniformAndGaussianMoments) {
  Rng rng(7);
  const int n = 200000;
  double sum = 0, sum2 = 0, g = 0, g2 = 0, g4 = 0;
  int ints[3] = {0, 0, 0};
  for (int i = 0; i < n; ++i) {
    const double u = rng.uniform();
    ASSERT_GE(u, 0.0);
    ASSERT_LT(u, 1.0);
    sum += u;
    sum2 += u * u;
    const double z = rng.gaussian();
    g += z;
    g2 += z * z;
    g4 += z * z * z * z;
    ++ints[rng.uniformInt(0, 2)];
  }
  EXPECT_NEAR(sum / n, 0.5, 0.005);
  EXPECT_NEAR(sum2 / n - (sum / n) * (sum / n), 1.0 / 12.0, 0.003);  // variance of U(0,1)
  EXPECT_NEAR(g / n, 0.0, 0.01);
  EXPECT_NEAR(g2 / n, 1.0, 0.015);
  EXPECT_NEAR(g4 / n, 3.0, 0.1);  // kurtosis of a normal
  for (int k : ints) EXPECT_NEAR(k, n / 3.0, n * 0.01);
}

TEST(SimRandom, HashIsStatelessAndSpread) {
  EXPECT_EQ(hashUnit(1, 5, 6, 7), hashUnit(1, 5, 6, 7));
  EXPECT_NE(hashUnit(1, 5, 6, 7), hashUnit(2, 5, 6, 7));
  EXPECT_NE(hashUnit(1, 5, 6, 7), hashUnit(1, 6, 5, 7));
  double sum = 0;
  int n = 0;
  for (int x = -50; x < 50; ++x) {
    for (int y = -50; y < 50; ++y, ++n) sum += hashUnit(9, x, y);
  }
  EXPECT_NEAR(sum / n, 0.5, 0.02);
}

TEST(SimRandom, ValueNoiseIsContinuousAndBounded) {
  for (double x = -3.0; x < 3.0; x += 0.0137) {
    const double a = valueNoise2(3, x, 0.7 * x);
    const double b = valueNoise2(3, x + 1e-4, 0.7 * x);
    ASSERT_GE(a, 0.0);
    ASSERT_LE(a, 1.0);
    EXPECT_LT(std::abs(a - b), 0.01) << "continuous at x=" << x;
  }
  // Lattice points take their hash value exactly.
  EXPECT_DOUBLE_EQ(valueNoise2(3, 2.0, -1.0), hashUnit(3, 2, -1));
}

TEST(SimRandom, FractalNoiseFadesToItsMeanWithFootprint) {
  // With a footprint much larger than every octave the noise is the constant mean 0.5;
  // without one it varies.
  double lo = 1, hi = 0;
  for (double x = 0; x < 20; x += 0.37) {
    EXPECT_NEAR(fractalNoise2(5, x, 1.3, 4, 100.0), 0.5, 1e-12);
    const double v = fractalNoise2(5, x, 1.3, 4, 0.0);
    lo = std::min(lo, v);
    hi = std::max(hi, v);
  }
  EXPECT_GT(hi - lo, 0.2);
}

}  // namespace
}  // namespace semmap::sim

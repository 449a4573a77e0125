#include "pipeline/platt.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

namespace semmap {
namespace {

struct Labelled {
  std::vector<double> f;
  std::vector<std::uint8_t> y;
};

/// Decision values uniform in [-3, 3] with labels drawn from a known sigmoid.
Labelled sampleFromSigmoid(double A, double B, int n, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> uf(-3.0, 3.0), u01(0.0, 1.0);
  Labelled d;
  const PlattSigmoid truth{A, B};
  for (int i = 0; i < n; ++i) {
    const double f = uf(rng);
    d.f.push_back(f);
    d.y.push_back(u01(rng) < truth.probability(f) ? 1 : 0);
  }
  return d;
}

TEST(Platt, RecoversKnownSigmoid) {
  const Labelled d = sampleFromSigmoid(-2.0, 0.5, 20000, 3);
  const PlattFit fit = fitPlatt(d.f, d.y);
  EXPECT_TRUE(fit.converged);
  EXPECT_NEAR(fit.sigmoid.A, -2.0, 0.1);
  EXPECT_NEAR(fit.sigmoid.B, 0.5, 0.1);
}

TEST(Platt, FitIsAMinimumOfTheLikelihood) {
  const Labelled d = sampleFromSigmoid(-1.0, -0.3, 3000, 5);
  const PlattFit fit = fitPlatt(d.f, d.y);
  // Moving away from the solution in any direction must not lower the smoothed NLL: compare
  // with a second fit started from the data shifted by nothing but with a tighter tolerance.
  PlattOptions strict;
  strict.gradient_tolerance = 1e-9;
  const PlattFit tight = fitPlatt(d.f, d.y, strict);
  EXPECT_NEAR(fit.negative_log_likelihood, tight.negative_log_likelihood, 1e-3);
  EXPECT_NEAR(fit.sigmoid.A, tight.sigmoid.A, 1e-3);
}

TEST(Platt, SeparableDataStaysFinite) {
  // Perfectly separated hold-out: without Platt's target smoothing A would run to -infinity.
  std::vector<double> f;
  std::vector<std::uint8_t> y;
  for (int i = 0; i < 200; ++i) {
    f.push_back(1.0 + 0.01 * i);
    y.push_back(1);
    f.push_back(-1.0 - 0.01 * i);
    y.push_back(0);
  }
  const PlattFit fit = fitPlatt(f, y);
  EXPECT_TRUE(fit.sigmoid.isFinite());
  EXPECT_LT(fit.sigmoid.A, 0.0);
  EXPECT_GT(fit.sigmoid.probability(1.0), 0.9);
  EXPECT_LT(fit.sigmoid.probability(-1.0), 0.1);
  // Target smoothing caps the confidence near the data: p(positive datum) < (N+ + 1)/(N+ + 2)
  // is not guaranteed pointwise, but the fitted curve must not be a step.
  EXPECT_GT(fit.sigmoid.probability(0.05), 0.05);
  EXPECT_LT(fit.sigmoid.probability(0.05), 0.95);
}

TEST(Platt, SingleClassIsStillDefined) {
  const std::vector<double> f{0.1, 0.5, 1.0, 2.0};
  const std::vector<std::uint8_t> y{1, 1, 1, 1};
  const PlattFit fit = fitPlatt(f, y);
  EXPECT_TRUE(fit.sigmoid.isFinite());
  EXPECT_GT(fit.sigmoid.probability(1.0), 0.5);
}

TEST(Platt, ProbabilityNeverOverflows) {
  const PlattSigmoid s{-3.0, 0.2};
  for (double f : {-1e300, -1e6, -50.0, 0.0, 50.0, 1e6, 1e300}) {
    const double p = s.probability(f);
    EXPECT_TRUE(std::isfinite(p)) << f;
    EXPECT_GE(p, 0.0);
    EXPECT_LE(p, 1.0);
  }
  EXPECT_NEAR(s.probability(1e6), 1.0, 1e-12);
  EXPECT_NEAR(s.probability(-1e6), 0.0, 1e-12);
}

TEST(Platt, OptionsValidity) {
  PlattOptions o;
  std::string why;
  EXPECT_TRUE(o.isValid(&why));
  o.max_iterations = 0;
  EXPECT_FALSE(o.isValid(&why));
  EXPECT_NE(why.find("max_iterations"), std::string::npos);
}

}  // namespace
}  // namespace semmap

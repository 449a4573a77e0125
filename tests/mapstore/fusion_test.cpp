#include "mapstore/fusion.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <vector>

#include "pipeline/error.hpp"

namespace semmap {
namespace {

std::vector<float> peaked(std::size_t k, std::size_t c, float p) {
  std::vector<float> v(k, (1.0f - p) / float(k - 1));
  v[c] = p;
  return v;
}

double sumProbabilities(const ClassBelief& b, std::size_t k) {
  std::vector<double> q(k);
  b.probabilities(q);
  return std::accumulate(q.begin(), q.end(), 0.0);
}

TEST(ClassBelief, UnobservedHasNoClass) {
  ClassBelief b;
  EXPECT_FALSE(b.observed());
  EXPECT_EQ(b.best(), kIgnored);
  EXPECT_EQ(b.probability(ClassId(0)), 0.0);
}

TEST(Fusion, FirstObservationReproducesThePosterior) {
  for (FusionRule rule : {FusionRule::kLogPosteriorSum, FusionRule::kPosteriorMean}) {
    FusionParams params;
    params.rule = rule;
    ClassBelief b;
    const auto p = peaked(10, 3, 0.7f);
    fuse(params, p, b);
    EXPECT_EQ(b.observations, 1);
    EXPECT_EQ(b.best(), ClassId(3));
    // Quantisation is 1/16 nat in log space: a 0.7 posterior comes back within a few per cent.
    EXPECT_NEAR(b.probability(ClassId(3)), 0.7, 0.03) << toString(rule);
    EXPECT_NEAR(sumProbabilities(b, 10), 1.0, 1e-9);
  }
}

TEST(Fusion, LogPosteriorSumAccumulatesAgreeingEvidence) {
  FusionParams params;
  params.rule = FusionRule::kLogPosteriorSum;
  ClassBelief b;
  const auto p = peaked(10, 2, 0.4f);  // weak, but each frame agrees
  fuse(params, p, b);
  const double after_one = b.probability(ClassId(2));
  for (int i = 0; i < 4; ++i) fuse(params, p, b);
  EXPECT_GT(b.probability(ClassId(2)), after_one + 0.3);
  EXPECT_EQ(b.observations, 5);
}

TEST(Fusion, ClampingLetsTheMapChangeItsMind) {
  FusionParams params;
  params.rule = FusionRule::kLogPosteriorSum;
  params.max_deficit_nats = 4.0;
  ClassBelief b;
  for (int i = 0; i < 50; ++i) fuse(params, peaked(10, 1, 0.99f), b);
  ASSERT_EQ(b.best(), ClassId(1));
  // Fifty agreeing frames cannot build unbounded certainty: a few contradicting ones win.
  int flips = 0;
  while (b.best() == ClassId(1) && flips < 10) {
    fuse(params, peaked(10, 7, 0.99f), b);
    ++flips;
  }
  EXPECT_EQ(b.best(), ClassId(7));
  EXPECT_LE(flips, 2);
}

TEST(Fusion, VoteCountsArgmaxOnly) {
  FusionParams params;
  params.rule = FusionRule::kArgmaxVote;
  ClassBelief b;
  fuse(params, peaked(4, 0, 0.4f), b);
  fuse(params, peaked(4, 0, 0.4f), b);
  fuse(params, peaked(4, 2, 0.99f), b);  // one confident vote does not beat two weak ones
  EXPECT_EQ(b.best(), ClassId(0));
  EXPECT_NEAR(b.probability(ClassId(0)), 2.0 / 3.0, 0.03);
  EXPECT_NEAR(b.probability(ClassId(2)), 1.0 / 3.0, 0.03);
  EXPECT_EQ(b.probability(ClassId(1)), 0.0);
}

TEST(Fusion, MeanIsRobustToOneConfidentMistake) {
  FusionParams mean;
  mean.rule = FusionRule::kPosteriorMean;
  FusionParams logsum;
  logsum.rule = FusionRule::kLogPosteriorSum;
  ClassBelief bm, bl;
  for (auto* rule_belief : {&bm, &bl}) {
    const FusionParams& p = rule_belief == &bm ? mean : logsum;
    for (int i = 0; i < 3; ++i) fuse(p, peaked(4, 0, 0.6f), *rule_belief);
    fuse(p, peaked(4, 3, 0.999f), *rule_belief);
  }
  EXPECT_EQ(bm.best(), ClassId(0));
  EXPECT_EQ(bl.best(), ClassId(3));  // the product trusts the confident outlier
}

TEST(Fusion, OneHotTruthIsFlooredNotInfinite) {
  FusionParams params;
  params.rule = FusionRule::kLogPosteriorSum;
  ClassBelief b;
  std::vector<float> onehot(10, 0.0f);
  onehot[5] = 1.0f;
  fuse(params, onehot, b);
  EXPECT_EQ(b.best(), ClassId(5));
  EXPECT_GT(b.probability(ClassId(5)), 0.98);
  EXPECT_GT(b.probability(ClassId(0)), 0.0);
}

TEST(Fusion, IgnoresEmptyAndNonFiniteObservations) {
  FusionParams params;
  ClassBelief b;
  std::vector<float> zeros(10, 0.0f);
  fuse(params, zeros, b);
  EXPECT_FALSE(b.observed());
  std::vector<float> nan(10, std::nanf(""));
  fuse(params, nan, b);
  EXPECT_FALSE(b.observed());
}

TEST(Fusion, CoveredProbabilitySumsLeavesUnderANode) {
  const ClassSet& cs = ClassSet::defaultSet();
  FusionParams params;
  params.rule = FusionRule::kPosteriorMean;
  ClassBelief b;
  std::vector<float> p(cs.numLeaves(), 0.0f);
  p[4] = 0.3f;  // brick
  p[5] = 0.3f;  // stone
  p[0] = 0.4f;  // tarmac
  fuse(params, p, b);
  const ClassId wall = *cs.find("wall");
  EXPECT_NEAR(coveredProbability(b, cs, wall), 0.6, 0.03);
  EXPECT_NEAR(coveredProbability(b, cs, ClassId(0)), 0.4, 0.03);
}

TEST(Fusion, ConfidenceGrowsWithAgreeingFramesAndFallsWithDisagreeingOnes) {
  const ClassSet& cs = ClassSet::defaultSet();
  const std::size_t k = cs.numLeaves();
  FusionParams params;  // the default rule: the vote
  ClassBelief b;
  EXPECT_EQ(fusedConfidence(b, cs, ClassId(1)), 0.0);  // never seen
  std::vector<double> seen;
  for (int n = 1; n <= 4; ++n) {
    fuse(params, peaked(k, 1, 0.9f), b);
    seen.push_back(fusedConfidence(b, cs, ClassId(1)));
    EXPECT_NEAR(seen.back(), n / (n + kConfidencePseudoObservations), 0.01) << n;  // every vote agrees
  }
  EXPECT_TRUE(std::is_sorted(seen.begin(), seen.end()));
  EXPECT_LT(seen.front(), 0.75);  // once seen is not sure
  fuse(params, peaked(k, 3, 0.9f), b);  // a fifth frame disagrees
  EXPECT_LT(fusedConfidence(b, cs, ClassId(1)), seen.back());
  EXPECT_NEAR(fusedConfidence(b, cs, ClassId(1)), 0.8 * 5 / (5 + kConfidencePseudoObservations), 0.02);
  EXPECT_NEAR(evidenceWeight(b), 5 / (5 + kConfidencePseudoObservations), 1e-12);
}

TEST(Fusion, ParsesRuleNamesAndRejectsOthers) {
  EXPECT_EQ(parseFusionRule("posterior-mean", "x"), FusionRule::kPosteriorMean);
  EXPECT_EQ(parseFusionRule(toString(FusionRule::kArgmaxVote), "x"), FusionRule::kArgmaxVote);
  EXPECT_THROW(parseFusionRule("average", "fusion"), Error);
  FusionParams bad;
  bad.max_deficit_nats = 40;
  std::string why;
  EXPECT_FALSE(bad.isValid(&why));
  EXPECT_NE(why.find("max_deficit_nats"), std::string::npos);
}

}  // namespace
}  // namespace semmap

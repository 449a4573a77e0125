#include "pipeline/metrics.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "pipeline/error.hpp"

namespace semmap {
namespace {

const ClassSet& cs() { return ClassSet::defaultSet(); }
ClassId id(const char* name) { return *cs().find(name); }

ConfusionTally exampleTally() {
  ConfusionTally t(cs());
  t.add(id("tarmac"), id("tarmac"), 8);
  t.add(id("tarmac"), id("pavement"), 2);
  t.add(id("pavement"), id("pavement"), 5);
  t.add(id("wall"), id("brick_wall"), 3);  // coarse truth, covered prediction
  t.add(id("wall"), id("vehicle"), 1);
  t.add(kIgnored, id("vehicle"), 100);  // not scored
  return t;
}

TEST(Metrics, LeafPrecisionRecallWithCoarseTruth) {
  const ViewReport v = scoreView(exampleTally(), ClassView::kLeaves);
  EXPECT_DOUBLE_EQ(v.find("tarmac")->precision, 1.0);
  EXPECT_DOUBLE_EQ(v.find("tarmac")->recall, 0.8);
  EXPECT_DOUBLE_EQ(v.find("tarmac")->support, 10);
  EXPECT_DOUBLE_EQ(v.find("pavement")->precision, 5.0 / 7);
  EXPECT_DOUBLE_EQ(v.find("pavement")->recall, 1.0);
  EXPECT_DOUBLE_EQ(v.find("brick_wall")->precision, 1.0);  // truth `wall` covers it
  EXPECT_TRUE(std::isnan(v.find("brick_wall")->recall));  // no leaf-level truth
  EXPECT_DOUBLE_EQ(v.find("vehicle")->precision, 0.0);
  const ClassScore* wall = v.find("wall");
  ASSERT_NE(wall, nullptr);
  EXPECT_TRUE(wall->coarse);
  EXPECT_DOUBLE_EQ(wall->recall, 0.75);
  EXPECT_DOUBLE_EQ(wall->support, 4);
  EXPECT_TRUE(std::isnan(v.find("grass")->precision));
  // Confusion: one extra truth column for the coarse node.
  EXPECT_EQ(v.truth_columns.size(), cs().numLeaves() + 1);
  EXPECT_DOUBLE_EQ(v.confusion.sum(), 19);
}

TEST(Metrics, MetaViewMergesClasses) {
  const ViewReport v = scoreView(exampleTally(), ClassView::kMeta);
  const ClassScore* tp = v.find("tarmac_paved");
  ASSERT_NE(tp, nullptr);
  EXPECT_DOUBLE_EQ(tp->precision, 1.0);  // tarmac read as pavement is right in the meta view
  EXPECT_DOUBLE_EQ(tp->recall, 1.0);
  EXPECT_DOUBLE_EQ(v.find("textured_wall")->precision, 1.0);
  EXPECT_NE(v.find("wall"), nullptr);  // wall spans textured and smooth walls: still coarse
}

TEST(Metrics, NormalisedConfusionDiagonalsArePrecisionAndRecall) {
  ConfusionTally t(cs());
  std::mt19937 rng(3);
  std::uniform_int_distribution<int> leaf(0, 9), flip(0, 3);
  for (int i = 0; i < 2000; ++i) {
    const int truth = leaf(rng);
    t.add(ClassId(static_cast<std::uint8_t>(truth)), ClassId(static_cast<std::uint8_t>(flip(rng) ? truth : leaf(rng))));
  }
  const ViewReport v = scoreView(t, ClassView::kLeaves);
  const Eigen::MatrixXd rows = v.byRows(), cols = v.byColumns();
  for (std::size_t c = 0; c < v.classes.size(); ++c) {
    const auto i = static_cast<Eigen::Index>(c);
    EXPECT_NEAR(rows(i, i), v.scores[c].precision, 1e-12);
    EXPECT_NEAR(cols(i, i), v.scores[c].recall, 1e-12);
    EXPECT_NEAR(rows.row(i).sum(), 1.0, 1e-12);
    EXPECT_NEAR(cols.col(i).sum(), 1.0, 1e-12);
  }
}

TEST(Metrics, AucMatchesPairCounting) {
  EXPECT_DOUBLE_EQ(areaUnderRoc(std::vector<float>{0.1f, 0.2f, 0.8f, 0.9f}, std::vector<std::uint8_t>{0, 0, 1, 1}), 1.0);
  EXPECT_DOUBLE_EQ(areaUnderRoc(std::vector<float>{0.9f, 0.8f, 0.2f}, std::vector<std::uint8_t>{0, 0, 1}), 0.0);
  EXPECT_DOUBLE_EQ(areaUnderRoc(std::vector<float>{0.5f, 0.5f}, std::vector<std::uint8_t>{0, 1}), 0.5);
  EXPECT_TRUE(std::isnan(areaUnderRoc(std::vector<float>{0.5f}, std::vector<std::uint8_t>{1})));
  std::mt19937 rng(4);
  std::uniform_int_distribution<int> q(0, 20);
  std::vector<float> s(300);
  std::vector<std::uint8_t> y(300);
  for (std::size_t i = 0; i < s.size(); ++i) {
    y[i] = i % 3 == 0;
    s[i] = static_cast<float>(q(rng) + (y[i] ? 5 : 0));  // ties on purpose
  }
  double wins = 0, pairs = 0;
  for (std::size_t i = 0; i < s.size(); ++i)
    for (std::size_t j = 0; j < s.size(); ++j)
      if (y[i] && !y[j]) {
        pairs += 1;
        wins += s[i] > s[j] ? 1.0 : (s[i] == s[j] ? 0.5 : 0.0);
      }
  EXPECT_NEAR(areaUnderRoc(s, y), wins / pairs, 1e-12);
}

TEST(Metrics, ThresholdAveragedRocIsAMonotoneCurveWithItsAuc) {
  std::mt19937 rng(5);
  std::normal_distribution<float> g(0.0f, 1.0f);
  std::vector<float> s;
  std::vector<std::uint8_t> y;
  for (int i = 0; i < 5000; ++i) {
    const bool p = i % 4 == 0;
    y.push_back(p);
    s.push_back(g(rng) + (p ? 1.5f : 0.0f));
  }
  const RocCurve roc = thresholdAveragedRoc(s, y, 5, 1);
  ASSERT_GE(roc.fpr.size(), 50u);
  EXPECT_DOUBLE_EQ(roc.fpr.front(), 0.0);
  EXPECT_DOUBLE_EQ(roc.tpr.front(), 0.0);
  EXPECT_DOUBLE_EQ(roc.fpr.back(), 1.0);
  EXPECT_DOUBLE_EQ(roc.tpr.back(), 1.0);
  for (std::size_t i = 1; i < roc.fpr.size(); ++i) {
    EXPECT_GE(roc.fpr[i], roc.fpr[i - 1]);
    EXPECT_GE(roc.tpr[i], roc.tpr[i - 1]);
  }
  EXPECT_EQ(roc.fold_auc.size(), 5u);
  // Binormal AUC with d' = 1.5: Phi(1.5 / sqrt 2) = 0.856.
  EXPECT_NEAR(roc.auc_mean, 0.856, 0.02);
  EXPECT_GT(roc.auc_stderr, 0.0);
  EXPECT_LT(roc.auc_stderr, 0.02);
  EXPECT_NEAR(roc.auc_mean, areaUnderRoc(s, y), 0.01);
}

TEST(Metrics, EvaluationAccumulatesFrames) {
  Evaluation e(cs());
  const std::size_t k = cs().numLeaves();
  Eigen::MatrixXf p = Eigen::MatrixXf::Zero(4, static_cast<Eigen::Index>(k));
  p(0, id("tarmac").value) = 1;
  p(1, id("tarmac").value) = 1;  // truth vehicle: a branch mistake
  p(2, id("vehicle").value) = 1;
  p(3, id("grass").value) = 1;  // ignored truth
  const std::vector<ClassId> truth{id("tarmac"), id("vehicle"), id("vehicle"), kIgnored};
  const std::vector<ClassId> voted{id("tarmac"), id("vehicle"), id("vehicle"), id("grass")};
  StageTimings t1, t2;
  t1.add("classification", 10);
  t2.add("classification", 30);
  e.addFrame(truth, p, voted, t1);
  e.addFrame(truth, p, voted, t2);
  const EvaluationReport r = e.report();
  EXPECT_EQ(r.frames, 2u);
  EXPECT_DOUBLE_EQ(r.points, 6);
  EXPECT_DOUBLE_EQ(r.ground_error, 1.0 / 3);
  EXPECT_DOUBLE_EQ(r.voted_leaves.find("vehicle")->recall, 1.0);
  EXPECT_DOUBLE_EQ(r.pointwise_leaves.find("vehicle")->recall, 0.5);
  ASSERT_GE(r.timing.size(), 2u);
  EXPECT_EQ(r.timing[0].stage, "classification");
  EXPECT_DOUBLE_EQ(r.timing[0].mean_ms, 20);
  EXPECT_DOUBLE_EQ(r.timing[0].max_ms, 30);
  EXPECT_EQ(r.timing.back().stage, "total");
  EXPECT_THROW(e.addFrame(truth, p.topRows(2), voted, t1), Error);
}

TEST(Metrics, VotedGroundErrorSplitsIntoItsTwoDirections) {
  Evaluation e(cs());
  const auto k = static_cast<Eigen::Index>(cs().numLeaves());
  // Point-wise all right; the vote moves two ground points to non-ground and one non-ground point
  // to ground, and swaps a ground point within its branch (no branch mistake).
  const std::vector<ClassId> truth{id("tarmac"), id("pavement"), id("grass"), id("tarmac"), id("vehicle"), id("foliage"),
                                   id("wall"), id("tarmac")};
  const std::vector<ClassId> voted{id("vehicle"), id("brick_wall"), id("grass"), id("pavement"), id("tarmac"), id("foliage"),
                                   id("stone_wall"), id("tarmac")};
  Eigen::MatrixXf p = Eigen::MatrixXf::Zero(static_cast<Eigen::Index>(truth.size()), k);
  for (std::size_t i = 0; i < truth.size(); ++i) p(static_cast<Eigen::Index>(i), cs().info(truth[i]).is_leaf ? truth[i].value : id("stone_wall").value) = 1;
  e.addFrame(truth, p, voted, StageTimings{});
  const EvaluationReport r = e.report();
  EXPECT_DOUBLE_EQ(r.ground_error, 0.0);
  EXPECT_DOUBLE_EQ(r.voted_ground_error, 3.0 / 8);
  EXPECT_DOUBLE_EQ(r.voted_ground_as_non_ground, 2.0 / 8);
  EXPECT_DOUBLE_EQ(r.voted_non_ground_as_ground, 1.0 / 8);
  EXPECT_TRUE(std::isnan(Evaluation(cs()).report().voted_non_ground_as_ground));  // nothing scored
}

}  // namespace
}  // namespace semmap

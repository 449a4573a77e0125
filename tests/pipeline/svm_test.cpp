#include "pipeline/svm.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

namespace semmap {
namespace {

struct Data {
  SampleMatrix x;
  std::vector<std::uint8_t> y;
};

/// Two classes on concentric shells in `dims` dimensions (not linearly separable), with noise.
Data shells(int n, int dims, std::uint32_t seed, float noise = 0.15f) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> g(0.0f, 1.0f);
  Data d{SampleMatrix(n, dims), std::vector<std::uint8_t>(static_cast<std::size_t>(n))};
  for (int i = 0; i < n; ++i) {
    Eigen::VectorXf v(dims);
    for (int j = 0; j < dims; ++j) v[j] = g(rng);
    const bool positive = i % 2 == 0;
    const float radius = (positive ? 0.4f : 0.9f) + noise * g(rng);
    d.x.row(i) = (v.normalized() * radius).transpose();
    d.y[static_cast<std::size_t>(i)] = positive;
  }
  return d;
}

double accuracy(const Eigen::MatrixXd& f, const std::vector<std::uint8_t>& y, int col = 0) {
  int ok = 0;
  for (std::size_t i = 0; i < y.size(); ++i) ok += (f(static_cast<Eigen::Index>(i), col) > 0) == (y[i] != 0);
  return static_cast<double>(ok) / static_cast<double>(y.size());
}

TEST(FeatureScaling, MapsTrainingRangeToUnitInterval) {
  SampleMatrix raw(3, 3);
  raw << 0, 10, 5,  //
      1, 20, 5,     //
      2, 30, 5;
  const FeatureScaling s = FeatureScaling::fit(raw);
  SampleMatrix x = raw;
  s.apply(x);
  EXPECT_FLOAT_EQ(x(0, 0), -1.0f);
  EXPECT_FLOAT_EQ(x(2, 0), 1.0f);
  EXPECT_FLOAT_EQ(x(1, 1), 0.0f);
  EXPECT_FLOAT_EQ(x(0, 2), 0.0f);  // constant column: scale 0, no division by zero
  EXPECT_TRUE(s.isFinite());
}

TEST(Svm, LearnsANonLinearBoundary) {
  const Data train = shells(600, 4, 1), test = shells(600, 4, 2);
  const TrainedSvm svm = trainRbfSvm(train.x, train.y, SvmParams{8.0, 1.0});
  EXPECT_FALSE(svm.sv_rows.empty());
  EXPECT_TRUE(std::is_sorted(svm.sv_rows.begin(), svm.sv_rows.end()));
  const RbfBank bank = makeExactBank(train.x, {svm});
  EXPECT_GT(accuracy(bank.evaluateExact(test.x), test.y), 0.85);
}

TEST(Svm, ExactBankEqualsLibsvmDecisionValues) {
  const Data train = shells(500, 6, 3), test = shells(300, 6, 4);
  // Two classifiers on the same samples share support vectors in the bank's basis.
  std::vector<std::uint8_t> flipped(train.y.size());
  for (std::size_t i = 0; i < flipped.size(); ++i) flipped[i] = train.y[i] ? 0 : 1;
  const SvmParams p1{4.0, 0.5}, p2{1.0, 2.0};
  const std::vector<TrainedSvm> svms{trainRbfSvm(train.x, train.y, p1), trainRbfSvm(train.x, flipped, p2)};
  const RbfBank bank = makeExactBank(train.x, svms);
  std::string why;
  ASSERT_TRUE(bank.isValid(&why)) << why;
  EXPECT_LE(bank.basis.rows(), static_cast<Eigen::Index>(svms[0].sv_rows.size() + svms[1].sv_rows.size()));

  const LibsvmModel ref1(train.x, train.y, p1), ref2(train.x, flipped, p2);
  EXPECT_EQ(ref1.numSupportVectors(), static_cast<int>(svms[0].sv_rows.size()));
  const Eigen::MatrixXd f = bank.evaluateExact(test.x);
  for (Eigen::Index i = 0; i < test.x.rows(); ++i) {
    EXPECT_NEAR(f(i, 0), ref1.decisionValue(test.x.row(i).data(), 6), 1e-4);
    EXPECT_NEAR(f(i, 1), ref2.decisionValue(test.x.row(i).data(), 6), 1e-4);
  }
}

TEST(Svm, FastBankWithFullBasisMatchesExactInFloat) {
  const Data train = shells(400, 5, 5), test = shells(200, 5, 6);
  const RbfBank exact = makeExactBank(train.x, {trainRbfSvm(train.x, train.y, SvmParams{2.0, 1.0})});
  ReducedSetOptions keep_all;
  keep_all.centres = 0;
  const RbfBank dense = reduceBank(exact, keep_all);
  const Eigen::MatrixXd fe = exact.evaluateExact(test.x);
  const Eigen::MatrixXf ff = dense.evaluateFast(test.x);
  EXPECT_LT((fe - ff.cast<double>()).cwiseAbs().maxCoeff(), 1e-3);
}

TEST(Svm, ReducedSetKeepsDecisions) {
  const Data train = shells(1500, 5, 7), test = shells(1000, 5, 8);
  const RbfBank exact = makeExactBank(train.x, {trainRbfSvm(train.x, train.y, SvmParams{4.0, 1.0})});
  ReducedSetOptions options;
  options.centres = 96;
  ASSERT_GT(exact.basis.rows(), options.centres);
  const RbfBank fast = reduceBank(exact, options);
  EXPECT_EQ(fast.basis.rows(), 96);
  const Eigen::MatrixXd fe = exact.evaluateExact(test.x);
  const Eigen::MatrixXf ff = fast.evaluateFast(test.x);
  int agree = 0;
  for (Eigen::Index i = 0; i < fe.rows(); ++i) agree += (fe(i, 0) > 0) == (ff(i, 0) > 0);
  EXPECT_GT(static_cast<double>(agree) / static_cast<double>(fe.rows()), 0.97);
  EXPECT_GT(accuracy(ff.cast<double>(), test.y), accuracy(fe, test.y) - 0.02);
}

/// Two SVMs of different (C, gamma) on the same data: one bank, two gamma groups.
RbfBank twoWidthBank(const Data& train) {
  return makeExactBank(train.x, {trainRbfSvm(train.x, train.y, SvmParams{4.0, 1.0}), trainRbfSvm(train.x, train.y, SvmParams{1.0, 0.5})});
}

TEST(Svm, ReducedSetFittedAtTheSamplesIsCloserThanTheProjection) {
  const Data train = shells(1500, 5, 7), test = shells(1000, 5, 8);
  const RbfBank exact = twoWidthBank(train);
  ReducedSetOptions options;
  options.centres = 48;
  const RbfBank projected = reduceBank(exact, options);
  const RbfBank fitted = reduceBank(exact, options, &train.x);
  ASSERT_EQ(fitted.basis.rows(), 48);
  ASSERT_EQ(fitted.functions.size(), 2u);
  const Eigen::MatrixXd fe = exact.evaluateExact(test.x);
  const Eigen::MatrixXd fp = projected.evaluateFast(test.x).cast<double>(), ff = fitted.evaluateFast(test.x).cast<double>();
  for (Eigen::Index k = 0; k < 2; ++k) {
    const double err_projected = (fe.col(k) - fp.col(k)).cwiseAbs().mean(), err_fitted = (fe.col(k) - ff.col(k)).cwiseAbs().mean();
    EXPECT_LT(err_fitted, err_projected) << "function " << k;
    int agree = 0;
    for (Eigen::Index i = 0; i < fe.rows(); ++i) agree += (fe(i, k) > 0) == (ff(i, k) > 0);
    EXPECT_GT(static_cast<double>(agree) / static_cast<double>(fe.rows()), 0.97) << "function " << k;
  }
  // No samples (or max_fit_samples 0): the projection, unchanged.
  options.max_fit_samples = 0;
  EXPECT_EQ(reduceBank(exact, options, &train.x).functions[0].weight, projected.functions[0].weight);
}

TEST(Svm, ReducedSetCentresMovedAtTheSamplesAreCloserStill) {
  const Data train = shells(1500, 5, 7), test = shells(1000, 5, 8);
  const RbfBank exact = twoWidthBank(train);
  ReducedSetOptions options;
  options.centres = 24;
  options.centre_iterations = 0;
  const RbfBank fitted = reduceBank(exact, options, &train.x);
  options.centre_iterations = 10;
  const RbfBank moved = reduceBank(exact, options, &train.x);
  ASSERT_EQ(moved.basis.rows(), 24);
  ASSERT_TRUE(moved.isValid());
  EXPECT_GT((moved.basis - fitted.basis).cwiseAbs().maxCoeff(), 1e-3f) << "the centres did not move";
  // On samples neither saw, the moved centres reproduce the exact functions better.
  const Eigen::MatrixXd fe = exact.evaluateExact(test.x);
  const Eigen::MatrixXd ff = fitted.evaluateFast(test.x).cast<double>(), fm = moved.evaluateFast(test.x).cast<double>();
  const double err_fitted = (fe - ff).cwiseAbs().mean(), err_moved = (fe - fm).cwiseAbs().mean();
  EXPECT_LT(err_moved, 0.9 * err_fitted) << "fitted " << err_fitted << " moved " << err_moved;
  // Without samples there is nothing to move the centres towards: k-means and the projection.
  EXPECT_EQ(reduceBank(exact, options).basis, reduceBank(exact, ReducedSetOptions{.centres = 24}).basis);
}

TEST(Svm, StratifiedFoldsKeepTheClassRatio) {
  std::vector<std::uint8_t> y(1000, 0);
  for (int i = 0; i < 200; ++i) y[static_cast<std::size_t>(i * 5)] = 1;
  const std::vector<int> fold = stratifiedFolds(y, 5, 9);
  for (int f = 0; f < 5; ++f) {
    int pos = 0, all = 0;
    for (std::size_t i = 0; i < y.size(); ++i)
      if (fold[i] == f) {
        ++all;
        pos += y[i];
      }
    EXPECT_EQ(all, 200);
    EXPECT_EQ(pos, 40);
  }
}

TEST(Svm, GridSearchPrefersTheWorkingWidth) {
  const Data d = shells(400, 3, 10);
  GridSearchOptions options;
  options.C_values = {1.0, 16.0};
  options.gamma_factors = {0.01, 3.0};  // the tiny width cannot bend around a shell
  options.threads = 2;
  int calls = 0;
  const GridSearchResult r = gridSearchSvm(d.x, d.y, options, [&](const GridCell&) { ++calls; });
  EXPECT_EQ(calls, 4);
  ASSERT_EQ(r.cells.size(), 4u);
  EXPECT_NEAR(r.best.gamma, 3.0 / 3.0, 1e-12);
  EXPECT_GT(r.best_accuracy, 0.85);
  for (const auto& c : r.cells) EXPECT_LE(c.cv_accuracy, r.best_accuracy);
}

TEST(Svm, BankValidityNamesTheProblem) {
  RbfBank bank;
  bank.basis = SampleMatrix::Zero(2, 3);
  RbfFunction f;
  f.gamma = 1.0;
  f.basis_index = {0, 5};
  f.weight = Eigen::VectorXd::Ones(2);
  bank.functions.push_back(f);
  std::string why;
  EXPECT_FALSE(bank.isValid(&why));
  EXPECT_NE(why.find("out of range"), std::string::npos);
  bank.functions[0].basis_index = {0, 1};
  bank.functions[0].gamma = std::nan("");
  EXPECT_FALSE(bank.isValid(&why));
  EXPECT_NE(why.find("gamma"), std::string::npos);
}

}  // namespace
}  // namespace semmap

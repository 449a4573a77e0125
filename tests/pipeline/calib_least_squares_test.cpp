#include "pipeline/calib/least_squares.hpp"

#include <gtest/gtest.h>

#include <cmath>

namespace semmap::calib {
namespace {

TEST(CalibLeastSquares, FitsACircleToNoisyPoints) {
  // Points on a circle of centre (1, -2) and radius 3, with a deterministic wobble.
  std::vector<Eigen::Vector2d> pts;
  for (int i = 0; i < 40; ++i) {
    const double a = 0.157 * i, r = 3.0 + 0.01 * std::sin(7.0 * i);
    pts.emplace_back(1.0 + r * std::cos(a), -2.0 + r * std::sin(a));
  }
  auto f = [&](const Eigen::VectorXd& x, Eigen::VectorXd& r) {
    r.resize(static_cast<Eigen::Index>(pts.size()));
    for (std::size_t i = 0; i < pts.size(); ++i)
      r[static_cast<Eigen::Index>(i)] = (pts[i] - x.head<2>()).norm() - x[2];
  };
  Eigen::VectorXd x(3);
  x << 0.0, 0.0, 1.0;
  const LmSummary s = solveLevenbergMarquardt(f, x);
  EXPECT_TRUE(s.converged);
  EXPECT_LT(s.final_cost, s.initial_cost);
  EXPECT_NEAR(x[0], 1.0, 5e-3);
  EXPECT_NEAR(x[1], -2.0, 5e-3);
  EXPECT_NEAR(x[2], 3.0, 5e-3);
}

TEST(CalibLeastSquares, NumericJacobianMatchesAnalytic) {
  auto f = [](const Eigen::VectorXd& x, Eigen::VectorXd& r) {
    r.resize(2);
    r << std::exp(x[0]) * x[1], std::sin(x[0] + 2.0 * x[1]);
  };
  Eigen::VectorXd x(2);
  x << 0.3, -0.7;
  const Eigen::MatrixXd J = numericJacobian(f, x);
  Eigen::Matrix2d expected;
  expected << std::exp(0.3) * -0.7, std::exp(0.3), std::cos(0.3 - 1.4), 2.0 * std::cos(0.3 - 1.4);
  EXPECT_LT((J - expected).cwiseAbs().maxCoeff(), 1e-7);
}

TEST(CalibLeastSquares, ExactSolutionStaysPut) {
  auto f = [](const Eigen::VectorXd& x, Eigen::VectorXd& r) { r = x - Eigen::Vector2d(2.0, 3.0); };
  Eigen::VectorXd x = Eigen::Vector2d(2.0, 3.0);
  const LmSummary s = solveLevenbergMarquardt(f, x);
  EXPECT_EQ(s.final_cost, 0.0);
  EXPECT_TRUE(x.isApprox(Eigen::Vector2d(2.0, 3.0)));
}

TEST(CalibLeastSquares, OptionsValidation) {
  LmOptions o;
  std::string why;
  EXPECT_TRUE(o.isValid(&why));
  o.max_iterations = 0;
  EXPECT_FALSE(o.isValid(&why));
  EXPECT_NE(why.find("max_iterations"), std::string::npos);
}

}  // namespace
}  // namespace semmap::calib

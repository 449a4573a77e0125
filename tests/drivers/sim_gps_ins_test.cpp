#include "drivers/sim/gps_ins.hpp"

#include <gtest/gtest.h>

#include <cmath>

namespace semmap::sim {
namespace {

struct Moments {
  Vector6d mean = Vector6d::Zero(), stddev = Vector6d::Zero(), lag1 = Vector6d::Zero();
};

Moments moments(const std::vector<Vector6d>& e) {
  Moments m;
  const double n = static_cast<double>(e.size());
  for (const auto& x : e) m.mean += x / n;
  Vector6d var = Vector6d::Zero(), cov1 = Vector6d::Zero();
  for (std::size_t k = 0; k < e.size(); ++k) {
    var += (e[k] - m.mean).cwiseAbs2() / n;
    if (k > 0) cov1 += (e[k] - m.mean).cwiseProduct(e[k - 1] - m.mean) / (n - 1);
  }
  m.stddev = var.cwiseSqrt();
  m.lag1 = cov1.cwiseQuotient(var);
  return m;
}

GpsInsNoiseParams params(double tau_s) {
  GpsInsNoiseParams p;
  p.horizontal_sigma_m = 0.3;
  p.vertical_sigma_m = 0.45;
  p.heading_sigma_deg = 0.1;
  p.tilt_sigma_deg = 0.02;
  p.tau_s = tau_s;
  p.period_s = 0.1;
  return p;
}

TEST(SimGpsIns, WhiteNoiseHasTheRequestedSpreadAndNoMemory) {
  Rng rng(3);
  const auto p = params(0.0);
  const Moments m = moments(drawPoseErrors(20000, p, rng));
  const Vector6d sigma = poseCovariance(p).diagonal().cwiseSqrt();
  for (int a = 0; a < 6; ++a) {
    EXPECT_NEAR(m.stddev[a] / sigma[a], 1.0, 0.03) << "axis " << a;
    EXPECT_NEAR(m.mean[a] / sigma[a], 0.0, 0.03) << "axis " << a;
    EXPECT_NEAR(m.lag1[a], 0.0, 0.03) << "axis " << a;
  }
}

TEST(SimGpsIns, GaussMarkovNoiseIsCorrelatedOverTau) {
  Rng rng(4);
  const auto p = params(2.0);
  const Moments m = moments(drawPoseErrors(40000, p, rng));
  const double phi = std::exp(-0.1 / 2.0);
  const Vector6d sigma = poseCovariance(p).diagonal().cwiseSqrt();
  for (int a = 0; a < 6; ++a) {
    // ~1000 effective samples: the spread estimate is good to a few per cent.
    EXPECT_NEAR(m.stddev[a] / sigma[a], 1.0, 0.1) << "axis " << a;
    EXPECT_NEAR(m.lag1[a], phi, 0.01) << "axis " << a;
  }
}

TEST(SimGpsIns, CovarianceIsDiagonalWithAFloor) {
  GpsInsNoiseParams zero = params(1.0);
  zero.horizontal_sigma_m = zero.vertical_sigma_m = zero.heading_sigma_deg = zero.tilt_sigma_deg = 0.0;
  const auto c = poseCovariance(zero);
  EXPECT_TRUE((c.diagonal().array() > 0.0).all()) << "positive definite even without noise";
  EXPECT_DOUBLE_EQ((c - Eigen::Matrix<double, 6, 6>(c.diagonal().asDiagonal())).norm(), 0.0);
  const auto d = poseCovariance(params(1.0));
  EXPECT_DOUBLE_EQ(d(0, 0), 0.09);
  EXPECT_NEAR(d(5, 5), std::pow(0.1 * M_PI / 180.0, 2), 1e-15);
}

TEST(SimGpsIns, PerturbationIsATranslationAndAPureHeadingChange) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(0.8, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(10, -4, 1.7);
  Vector6d e = Vector6d::Zero();
  e << 0.1, -0.2, 0.05, 0.0, 0.0, 0.01;
  const Eigen::Isometry3d M = perturbPose(T, e);
  EXPECT_TRUE((M.translation() - T.translation()).isApprox(e.head<3>()));
  EXPECT_NEAR(headingOf(M) - headingOf(T), 0.01, 1e-12);
  EXPECT_NEAR(headingOf(T), 0.8, 1e-12);
  EXPECT_TRUE(perturbPose(T, Vector6d::Zero()).isApprox(T));
}

}  // namespace
}  // namespace semmap::sim

#include "drivers/sim/centreline.hpp"

#include <gtest/gtest.h>

#include <cmath>

namespace semmap::sim {
namespace {

double wrapAngle(double a) { return std::atan2(std::sin(a), std::cos(a)); }

class SimCentreline : public ::testing::TestWithParam<std::uint64_t> {};

TEST_P(SimCentreline, StartsAtTheOriginWithTheRequestedHeading) {
  CentrelineParams p;
  p.s_begin_m = -120;
  p.s_end_m = 900;
  p.start_heading_rad = 1.1;
  Rng rng(GetParam());
  const Centreline line(p, rng);
  EXPECT_TRUE(line.at(0.0).position.isZero(1e-9));
  EXPECT_NEAR(wrapAngle(line.at(0.0).heading_rad - 1.1), 0.0, 1e-12);
  EXPECT_DOUBLE_EQ(line.begin_m(), -120);
  EXPECT_DOUBLE_EQ(line.end_m(), 900);
}

TEST_P(SimCentreline, IsParameterisedByArcLengthWithContinuousHeading) {
  CentrelineParams p;
  p.s_begin_m = -100;
  p.s_end_m = 2000;
  p.curviness = 0.8;
  Rng rng(GetParam());
  const Centreline line(p, rng);
  const double ds = 0.5;
  for (double s = p.s_begin_m; s + ds <= p.s_end_m; s += ds) {
    const CentrelinePoint a = line.at(s), b = line.at(s + ds);
    // Chord of length ds (minus the tiny sagitta of an arc) and a heading change bounded by
    // the curvature: no jumps at section joins.
    EXPECT_NEAR((b.position - a.position).norm(), ds, 1e-4) << "s=" << s;
    EXPECT_LE(std::abs(wrapAngle(b.heading_rad - a.heading_rad)), ds / p.min_radius_m + 1e-9) << "s=" << s;
    // The direction of travel is the tangent.
    EXPECT_GT((b.position - a.position).normalized().dot(a.tangent()), 0.999) << "s=" << s;
  }
}

TEST_P(SimCentreline, NeverTurnsBackOnItself) {
  CentrelineParams p;
  p.s_begin_m = -100;
  p.s_end_m = 5000;
  p.curviness = 1.0;
  Rng rng(GetParam());
  const Centreline line(p, rng);
  // Arcs bend back before the heading leaves ±max_heading_drift_deg of the street's first
  // heading, so the street keeps heading away from where it began.
  const double first = line.at(p.s_begin_m).heading_rad;
  for (double s = p.s_begin_m; s <= p.s_end_m; s += 5.0) {
    EXPECT_LE(std::abs(wrapAngle(line.at(s).heading_rad - first)), p.max_heading_drift_deg * M_PI / 180.0 + 1e-9);
  }
  const Eigen::Vector2d direction(std::cos(first), std::sin(first));
  const Eigen::Vector2d begin = line.at(p.s_begin_m).position;
  double previous = -1.0;
  for (double s = p.s_begin_m; s <= p.s_end_m; s += 5.0) {
    const double progress = (line.at(s).position - begin).dot(direction);
    EXPECT_GT(progress, previous) << "moves forward along the first heading at s=" << s;
    previous = progress;
  }
  EXPECT_GE(line.minRadius_m(), p.min_radius_m);
}

TEST(SimCentrelineStraight, ZeroCurvinessIsAStraightLine) {
  CentrelineParams p;
  p.curviness = 0.0;
  p.start_heading_rad = 0.3;
  Rng rng(1);
  const Centreline line(p, rng);
  const CentrelinePoint c = line.at(57.0);
  EXPECT_TRUE(c.position.isApprox(57.0 * Eigen::Vector2d(std::cos(0.3), std::sin(0.3)), 1e-9));
  EXPECT_TRUE(std::isinf(line.minRadius_m()));
  EXPECT_TRUE(c.offset(2.0).isApprox(c.position + 2.0 * Eigen::Vector2d(-std::sin(0.3), std::cos(0.3)), 1e-12));
}

INSTANTIATE_TEST_SUITE_P(Seeds, SimCentreline, ::testing::Values(1u, 2u, 3u, 77u));

}  // namespace
}  // namespace semmap::sim

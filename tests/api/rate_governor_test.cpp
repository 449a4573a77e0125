#include "api/rate_governor.hpp"

#include <gtest/gtest.h>

#include <limits>
#include <string>

namespace semmap::api {
namespace {

constexpr std::size_t kCapacity = 8;

RateGovernorOptions options() {
  return {.min_per_s = 2000, .max_per_s = 10000, .decrease = 0.5, .increase_fraction = 0.1, .behind_fill = 0.5};
}

PipelineSample keepingUp(std::uint64_t dropped = 0) { return {dropped, 0, kCapacity}; }

TEST(RateGovernor, StaysAtTheCeilingWhileThePipelineKeepsUp) {
  RateGovernor g(options());
  EXPECT_DOUBLE_EQ(g.rate(), 10000);
  for (int i = 0; i < 5; ++i) EXPECT_DOUBLE_EQ(g.update(keepingUp()), 10000);
  EXPECT_DOUBLE_EQ(g.update({0, 1, kCapacity}), 10000);  // one frame in hand is keeping up
}

TEST(RateGovernor, EachDropHalvesTheCapDownToTheFloor) {
  RateGovernor g(options());
  g.update(keepingUp(3));  // the first sample only sets the baseline: old drops do not count
  EXPECT_DOUBLE_EQ(g.rate(), 10000);
  EXPECT_DOUBLE_EQ(g.update(keepingUp(4)), 5000);
  EXPECT_DOUBLE_EQ(g.update({6, 0, kCapacity}), 2500);
  EXPECT_DOUBLE_EQ(g.update({7, 0, kCapacity}), 2000);  // not below the floor
  EXPECT_DOUBLE_EQ(g.update({9, 0, kCapacity}), 2000);
}

TEST(RateGovernor, AQueueMoreThanHalfFullLowersTheCapBeforeAnyFrameIsLost) {
  RateGovernor g(options());
  EXPECT_DOUBLE_EQ(g.update({0, 5, kCapacity}), 5000);
  // Between one frame and half the queue the cap holds: the pipeline is neither behind nor idle.
  EXPECT_DOUBLE_EQ(g.update({0, 4, kCapacity}), 5000);
  EXPECT_DOUBLE_EQ(g.update({0, 2, kCapacity}), 5000);
}

TEST(RateGovernor, TheCapComesBackInEqualStepsOnceThePipelineKeepsUp) {
  RateGovernor g(options());
  g.update(keepingUp(0));
  for (std::uint64_t d = 1; d <= 4; ++d) g.update(keepingUp(d));
  ASSERT_DOUBLE_EQ(g.rate(), 2000);
  // 10 % of the ceiling a period: 8 periods from the floor back to the ceiling, then no further.
  for (int i = 1; i <= 8; ++i) EXPECT_NEAR(g.update(keepingUp(4)), 2000 + 1000 * i, 1e-9) << i;
  EXPECT_DOUBLE_EQ(g.update(keepingUp(4)), 10000);
}

TEST(RateGovernor, TheDefaultsCountAQueueAThirdFullAsBehind) {
  RateGovernor g({.min_per_s = 1000, .max_per_s = 10000});
  EXPECT_DOUBLE_EQ(g.update({0, 2, kCapacity}), 10000);  // 2 of 8: holds
  EXPECT_DOUBLE_EQ(g.update({0, 3, kCapacity}), 8500);   // 3 of 8: behind, x0.85
  EXPECT_DOUBLE_EQ(g.update({0, 0, kCapacity}), 9000);   // keeping up: +5 % of the ceiling
}

TEST(RateGovernor, OptionsOutsideTheirRangesAreInvalid) {
  EXPECT_TRUE(options().isValid());
  std::string why;
  auto with = [](auto change) {
    RateGovernorOptions o = options();
    change(o);
    return o;
  };
  EXPECT_FALSE(with([](auto& o) { o.min_per_s = 0; }).isValid(&why));
  EXPECT_FALSE(why.empty());
  EXPECT_FALSE(with([](auto& o) { o.max_per_s = 1000; }).isValid());
  EXPECT_FALSE(with([](auto& o) { o.decrease = 1.0; }).isValid());
  EXPECT_FALSE(with([](auto& o) { o.decrease = 0.0; }).isValid());
  EXPECT_FALSE(with([](auto& o) { o.increase_fraction = 0.0; }).isValid());
  EXPECT_FALSE(with([](auto& o) { o.behind_fill = 1.0; }).isValid());
  EXPECT_FALSE(with([](auto& o) { o.min_per_s = std::numeric_limits<double>::quiet_NaN(); }).isValid());
  EXPECT_TRUE(with([](auto& o) { o.min_per_s = o.max_per_s; }).isValid());
}

}  // namespace
}  // namespace semmap::api

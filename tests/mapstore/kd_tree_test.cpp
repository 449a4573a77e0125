#include "mapstore/kd_tree.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <random>

namespace semmap {
namespace {

std::vector<Eigen::Vector3f> randomPoints(std::size_t n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-20.0f, 20.0f);
  std::vector<Eigen::Vector3f> p(n);
  for (auto& v : p) v = Eigen::Vector3f(u(rng), u(rng), u(rng) * 0.2f);
  return p;
}

TEST(KdTree3f, NearestMatchesBruteForce) {
  const auto pts = randomPoints(3000, 1);
  const KdTree3f tree(pts);
  const auto queries = randomPoints(50, 2);
  for (const auto& q : queries) {
    std::vector<std::pair<float, std::uint32_t>> brute;
    for (std::uint32_t i = 0; i < pts.size(); ++i) brute.emplace_back((pts[i] - q).squaredNorm(), i);
    std::sort(brute.begin(), brute.end());
    const auto got = tree.nearest(q, 5, 100.0f);
    ASSERT_EQ(got.size(), 5u);
    for (std::size_t k = 0; k < 5; ++k) {
      EXPECT_EQ(got[k].first, brute[k].second);
      EXPECT_FLOAT_EQ(got[k].second, brute[k].first);
    }
  }
}

TEST(KdTree3f, HonoursDistanceBoundAndFilter) {
  const auto pts = randomPoints(2000, 3);
  const KdTree3f tree(pts);
  const Eigen::Vector3f q(0, 0, 0);
  for (const auto& [i, d2] : tree.nearest(q, 100, 3.0f)) EXPECT_LE(d2, 9.0f);
  const auto even = tree.nearest(q, 10, 50.0f, [](std::uint32_t i) { return i % 2 == 0; });
  ASSERT_EQ(even.size(), 10u);
  for (const auto& [i, d2] : even) EXPECT_EQ(i % 2, 0u);
  EXPECT_TRUE(KdTree3f().nearest(q, 3, 10.0f).empty());
}

TEST(KdTree3f, RadiusFindsExactlyThePointsInside) {
  const auto pts = randomPoints(2000, 4);
  const KdTree3f tree(pts);
  const Eigen::Vector3f q(1, -2, 0);
  std::size_t found = 0;
  tree.radius(q, 4.0f, [&](std::uint32_t i, float d2) {
    EXPECT_LE(d2, 16.0f);
    EXPECT_FLOAT_EQ((pts[i] - q).squaredNorm(), d2);
    ++found;
  });
  const auto expected = std::count_if(pts.begin(), pts.end(), [&](const auto& p) { return (p - q).squaredNorm() <= 16.0f; });
  EXPECT_EQ(found, static_cast<std::size_t>(expected));
}

}  // namespace
}  // namespace semmap

#include "pipeline/radix_sort.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <random>
#include <utility>

namespace semmap {
namespace {

TEST(RadixSort, EqualsStableSortByKeyAtEveryKeyWidth) {
  std::mt19937_64 rng(3);
  for (const int bits : {1, 5, 11, 12, 21, 32, 33, 63, 64}) {
    const std::uint64_t mask = bits == 64 ? ~std::uint64_t{0} : (std::uint64_t{1} << bits) - 1;
    std::vector<std::pair<std::uint64_t, int>> v(3000);
    for (int i = 0; i < 3000; ++i) v[i] = {rng() & mask & (i % 3 ? mask : 0xFF), i};  // many ties
    auto expected = v;
    std::stable_sort(expected.begin(), expected.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
    radixSort(v, [](const auto& e) { return e.first; }, bits);
    EXPECT_EQ(v, expected) << bits << " key bits";
  }
}

TEST(RadixSort, SortsValuesAndTrivialInputs) {
  std::vector<std::uint32_t> v{5, 3, 9, 3, 0, 70000, 1};
  radixSortValues(v);
  EXPECT_EQ(v, (std::vector<std::uint32_t>{0, 1, 3, 3, 5, 9, 70000}));
  std::vector<std::uint32_t> empty, one{7}, same(10, 4);
  radixSortValues(empty);
  radixSortValues(one);
  radixSortValues(same);
  EXPECT_TRUE(empty.empty());
  EXPECT_EQ(one, std::vector<std::uint32_t>{7});
  EXPECT_EQ(same, std::vector<std::uint32_t>(10, 4));
}

}  // namespace
}  // namespace semmap

#pragma once
// Stable LSD radix sort by an unsigned integer key: the labeller's hot sorts (points by cell,
// patch members, FH's edges by weight) are of tens of thousands of small records, where it is
// several times faster than std::sort's comparisons. Stable: equal keys keep their input order,
// so the result equals std::stable_sort by the same key.
#include <algorithm>
#include <array>
#include <bit>
#include <cstddef>
#include <cstdint>
#include <utility>
#include <vector>

namespace semmap {

/// Sorts `v` by `key(element)` (a std::uint64_t of which only the low `key_bits` bits may be
/// set), 11 bits per pass; passes over digits on which every key agrees are skipped (one
/// counting pass finds them). Precondition: 1 ≤ key_bits ≤ 64.
template <typename T, typename KeyFn>
void radixSort(std::vector<T>& v, KeyFn key, int key_bits = 64) {
  constexpr int kDigitBits = 11;
  constexpr std::size_t kBuckets = std::size_t{1} << kDigitBits;
  constexpr int kMaxDigits = (64 + kDigitBits - 1) / kDigitBits;
  const int digits = std::clamp((key_bits + kDigitBits - 1) / kDigitBits, 1, kMaxDigits);
  if (v.size() < 2) return;
  std::vector<std::array<std::uint32_t, kBuckets>> count(static_cast<std::size_t>(digits));
  for (auto& c : count) c.fill(0);
  for (const T& e : v) {
    const std::uint64_t k = key(e);
    for (int d = 0; d < digits; ++d) ++count[static_cast<std::size_t>(d)][(k >> (d * kDigitBits)) & (kBuckets - 1)];
  }
  std::vector<T> tmp(v.size());
  const std::uint64_t first = key(v.front());
  for (int d = 0; d < digits; ++d) {
    auto& c = count[static_cast<std::size_t>(d)];
    const int shift = d * kDigitBits;
    if (c[(first >> shift) & (kBuckets - 1)] == v.size()) continue;  // every key has this digit
    std::uint32_t sum = 0;
    for (std::uint32_t& n : c) sum += std::exchange(n, sum);
    for (const T& e : v) tmp[c[(key(e) >> shift) & (kBuckets - 1)]++] = e;
    v.swap(tmp);
  }
}

/// Sorts unsigned integers ascending (radixSort with the value as key).
template <typename U>
void radixSortValues(std::vector<U>& v) {
  U most = 0;
  for (const U x : v) most = std::max(most, x);
  radixSort(v, [](U x) { return static_cast<std::uint64_t>(x); }, std::max(1, static_cast<int>(std::bit_width(most))));
}

}  // namespace semmap

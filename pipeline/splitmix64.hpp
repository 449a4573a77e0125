#pragma once
// SplitMix64 (Steele, Lea & Flood, OOPSLA 2014): the small, fully specified generator and
// 64-bit mix that every reproducible random choice in semmap uses (training reservoirs, MLESAC
// samples, synthetic scenes), so results never depend on a standard library's distributions.
#include <cstdint>

namespace semmap {

inline constexpr std::uint64_t kSplitMixGamma = 0x9E3779B97F4A7C15ull;

/// The generator's output for state `z` (its state then advances by kSplitMixGamma); also a
/// good 64-bit hash of `z`.
constexpr std::uint64_t splitmix64(std::uint64_t z) {
  z += kSplitMixGamma;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

class SplitMix64 {
 public:
  explicit constexpr SplitMix64(std::uint64_t seed) : state_(seed) {}
  constexpr std::uint64_t next() {
    const std::uint64_t out = splitmix64(state_);
    state_ += kSplitMixGamma;
    return out;
  }
  /// Uniform in [0, n) (n > 0; the modulo bias is below 2^-40 for the n semmap draws from).
  constexpr std::uint64_t below(std::uint64_t n) { return next() % n; }

 private:
  std::uint64_t state_;
};

}  // namespace semmap

#pragma once
// Deterministic randomness for the synthetic scenes: a small PRNG with our own uniform and
// Gaussian draws (std:: distributions differ between standard libraries, and frames must be
// bit-identical for a seed everywhere), stateless integer hashes and value noise for textures.
#include <algorithm>
#include <cmath>
#include <cstdint>

#include "pipeline/splitmix64.hpp"

namespace semmap::sim {

/// SplitMix64's mix (pipeline/splitmix64.hpp), used to hash (seed, stream, index) tuples.
constexpr std::uint64_t mix64(std::uint64_t z) { return splitmix64(z); }

constexpr std::uint64_t hashCombine(std::uint64_t a, std::uint64_t b) { return mix64(a ^ mix64(b)); }

/// Stateless hash of integer lattice coordinates to [0,1): one multiply-xor per coordinate and
/// one finaliser (textures call this millions of times per frame).
inline double hashUnit(std::uint64_t seed, std::int64_t x, std::int64_t y = 0, std::int64_t z = 0) {
  const std::uint64_t h = seed ^ (static_cast<std::uint64_t>(x) * 0x9E3779B97F4A7C15ull) ^
                          (static_cast<std::uint64_t>(y) * 0xC2B2AE3D27D4EB4Full) ^
                          (static_cast<std::uint64_t>(z) * 0x165667B19E3779F9ull);
  return static_cast<double>(mix64(h) >> 11) * 0x1.0p-53;
}

/// xoshiro256** seeded through SplitMix64. Not thread-safe: one per thread / per frame.
class Rng {
 public:
  explicit Rng(std::uint64_t seed) {
    SplitMix64 seeder(seed + kSplitMixGamma);  // the reference seeding: mix(seed + k·gamma), k = 1..4
    for (auto& s : s_) s = seeder.next();
  }
  std::uint64_t next() {
    const std::uint64_t result = rotl(s_[1] * 5, 7) * 9;
    const std::uint64_t t = s_[1] << 17;
    s_[2] ^= s_[0];
    s_[3] ^= s_[1];
    s_[1] ^= s_[2];
    s_[0] ^= s_[3];
    s_[2] ^= t;
    s_[3] = rotl(s_[3], 45);
    return result;
  }
  /// Uniform in [0,1).
  double uniform() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  /// Uniform integer in [lo, hi] (inclusive; hi - lo small).
  int uniformInt(int lo, int hi) {
    return lo + static_cast<int>(uniform() * static_cast<double>(hi - lo + 1));
  }
  bool bernoulli(double p) { return uniform() < p; }
  /// Standard normal by Box–Muller; the second value of each pair is kept for the next call.
  double gaussian() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    double u1 = uniform();
    while (u1 <= 0.0) u1 = uniform();
    const double u2 = uniform();
    const double r = std::sqrt(-2.0 * std::log(u1));
    const double a = 6.283185307179586 * u2;
    spare_ = r * std::sin(a);
    has_spare_ = true;
    return r * std::cos(a);
  }
  double gaussian(double sigma) { return sigma * gaussian(); }

 private:
  static constexpr std::uint64_t rotl(std::uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  std::uint64_t s_[4]{};
  double spare_ = 0.0;
  bool has_spare_ = false;
};

/// Smooth value noise in [0,1] on a unit lattice (bilinear with a quintic fade).
inline double valueNoise2(std::uint64_t seed, double x, double y) {
  const double fx = std::floor(x), fy = std::floor(y);
  const auto ix = static_cast<std::int64_t>(fx), iy = static_cast<std::int64_t>(fy);
  auto fade = [](double t) { return t * t * t * (t * (t * 6 - 15) + 10); };
  const double tx = fade(x - fx), ty = fade(y - fy);
  const double a = hashUnit(seed, ix, iy), b = hashUnit(seed, ix + 1, iy);
  const double c = hashUnit(seed, ix, iy + 1), d = hashUnit(seed, ix + 1, iy + 1);
  return (a + (b - a) * tx) + ((c + (d - c) * tx) - (a + (b - a) * tx)) * ty;
}

inline double valueNoise3(std::uint64_t seed, double x, double y, double z) {
  const double fz = std::floor(z);
  const auto iz = static_cast<std::int64_t>(fz);
  const double tz = (z - fz) * (z - fz) * (3 - 2 * (z - fz));
  const double lo = valueNoise2(hashCombine(seed, static_cast<std::uint64_t>(iz)), x, y);
  const double hi = valueNoise2(hashCombine(seed, static_cast<std::uint64_t>(iz + 1)), x, y);
  return lo + (hi - lo) * tz;
}

/// Fractal (multi-octave) value noise in [0,1]. `footprint` is the size of the area one sample
/// stands for, in the same units as x, y: octaves finer than it are replaced by their mean (0.5)
/// so that distant textures fade to their average instead of aliasing into speckle.
inline double fractalNoise2(std::uint64_t seed, double x, double y, int octaves, double footprint = 0.0) {
  double sum = 0.0, amplitude = 0.5, norm = 0.0, frequency = 1.0;
  for (int o = 0; o < octaves; ++o) {
    // Weight 1 while the octave's period is well above the footprint, 0 once below it.
    const double period = 1.0 / frequency;
    const double keep = footprint <= 0.0 ? 1.0 : std::clamp((period / footprint - 1.0), 0.0, 1.0);
    const double n = valueNoise2(hashCombine(seed, static_cast<std::uint64_t>(o)), x * frequency, y * frequency);
    sum += amplitude * (keep * n + (1.0 - keep) * 0.5);
    norm += amplitude;
    amplitude *= 0.5;
    frequency *= 2.0;
  }
  return sum / norm;
}

}  // namespace semmap::sim

#include "pipeline/ground_split.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>

namespace semmap {
namespace {

struct Datum {
  float height, cos;
  bool ground;
};

float quantile(std::vector<float> v, double q) {
  const auto k = static_cast<std::size_t>(std::clamp(q, 0.0, 1.0) * static_cast<double>(v.size() - 1));
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
  return v[k];
}

/// `steps` thresholds from lo to hi inclusive. The ends reach the extremes of the rule: for
/// heights, "x < t_0" holds for (almost) nothing and "x < t_last" for everything; for cosines,
/// "x > t_0" holds for everything and "x > t_last" for (almost) nothing.
std::vector<float> evenGrid(float lo, float hi, int steps) {
  const float delta = (hi - lo) / static_cast<float>(steps - 1);
  std::vector<float> g(static_cast<std::size_t>(steps));
  for (int k = 0; k < steps; ++k) g[static_cast<std::size_t>(k)] = lo + static_cast<float>(k) * delta;
  g.back() = hi;
  return g;
}

std::vector<float> upperGrid(float lo, float hi, int steps) {
  std::vector<float> g = evenGrid(lo, hi, steps);
  g.back() = std::nextafter(hi, std::numeric_limits<float>::infinity());
  return g;
}

std::vector<float> lowerGrid(float lo, float hi, int steps) {
  std::vector<float> g = evenGrid(lo, hi, steps);
  g.front() = std::nextafter(lo, -std::numeric_limits<float>::infinity());
  return g;
}

/// First k with x < grid[k] (grid ascending); grid.size() when none.
int firstBelow(const std::vector<float>& grid, float x) {
  return static_cast<int>(std::upper_bound(grid.begin(), grid.end(), x) - grid.begin());
}

/// Number of j with x > grid[j] (grid ascending).
int countAbove(const std::vector<float>& grid, float x) {
  return static_cast<int>(std::lower_bound(grid.begin(), grid.end(), x) - grid.begin());
}

}  // namespace

bool GroundSplitOptions::isValid(std::string* why) const {
  auto fail = [&](const char* m) { return (why ? (*why = m, false) : false); };
  if (steps < 2 || steps > 10000) return fail("steps must be in [2, 10000]");
  if (!(lower_quantile >= 0 && lower_quantile < upper_quantile && upper_quantile <= 1))
    return fail("quantiles must satisfy 0 <= lower_quantile < upper_quantile <= 1");
  return true;
}

GroundSplitFit fitGroundSplit(std::span<const float> height_m, std::span<const float> normal_cos,
                              std::span<const std::uint8_t> is_ground, const GroundSplitOptions& options) {
  assert(height_m.size() == normal_cos.size() && height_m.size() == is_ground.size());
  assert(options.isValid());
  std::vector<Datum> data;
  data.reserve(height_m.size());
  for (std::size_t i = 0; i < height_m.size(); ++i)
    if (std::isfinite(height_m[i]) && std::isfinite(normal_cos[i])) data.push_back({height_m[i], normal_cos[i], is_ground[i] != 0});

  GroundSplitFit fit;
  if (data.empty()) return fit;
  std::vector<float> hs(data.size()), cs(data.size());
  for (std::size_t i = 0; i < data.size(); ++i) {
    hs[i] = data[i].height;
    cs[i] = data[i].cos;
    (data[i].ground ? fit.num_ground : fit.num_non_ground) += 1;
  }
  float h_lo = quantile(hs, options.lower_quantile), h_hi = quantile(hs, options.upper_quantile);
  float c_lo = quantile(cs, options.lower_quantile), c_hi = quantile(cs, options.upper_quantile);
  if (!(h_hi > h_lo)) h_hi = h_lo + 1e-3f;
  if (!(c_hi > c_lo)) c_hi = c_lo + 1e-3f;
  const int steps = options.steps;
  fit.height_grid = upperGrid(h_lo, h_hi, steps);
  fit.cos_grid = lowerGrid(c_lo, c_hi, steps);

  // hist(a, b): data predicted ground exactly for k >= a (height) and j < b (cosine).
  const int side = steps + 1;
  Eigen::MatrixXd ground_hist = Eigen::MatrixXd::Zero(side, side), other_hist = Eigen::MatrixXd::Zero(side, side);
  for (const Datum& d : data) {
    const int a = firstBelow(fit.height_grid, d.height);
    const int b = countAbove(fit.cos_grid, d.cos);
    (d.ground ? ground_hist : other_hist)(a, b) += 1.0;
  }
  // Predicted-ground count at (k, j) = sum over a <= k, b > j: cumulative down the rows and
  // from the right along the columns.
  auto cumulate = [side](Eigen::MatrixXd& h) {
    for (int a = 1; a < side; ++a) h.row(a) += h.row(a - 1);
    for (int b = side - 2; b >= 0; --b) h.col(b) += h.col(b + 1);
  };
  cumulate(ground_hist);
  cumulate(other_hist);

  const double n = static_cast<double>(data.size());
  fit.error.resize(steps, steps);
  double best = std::numeric_limits<double>::infinity();
  for (int k = 0; k < steps; ++k) {
    for (int j = 0; j < steps; ++j) {
      const double true_ground = ground_hist(k, j + 1);
      const double false_ground = other_hist(k, j + 1);
      const double err = (false_ground + (static_cast<double>(fit.num_ground) - true_ground)) / n;
      fit.error(k, j) = static_cast<float>(err);
      if (err < best) {
        best = err;
        fit.split.max_height_m = fit.height_grid[static_cast<std::size_t>(k)];
        fit.split.min_normal_cos = fit.cos_grid[static_cast<std::size_t>(j)];
      }
    }
  }
  if (options.low_band) {
    // Ground for k0 (height < height_grid[k0], any normal) or for (k, j): count(a ≤ k0) +
    // C(k, j) − C(k0, j), C the cumulated histogram above; k0 < k (k0 = k adds nothing).
    for (int k = 1; k < steps; ++k) {
      for (int j = 0; j < steps; ++j) {
        for (int k0 = 0; k0 < k; ++k0) {
          const double true_ground = ground_hist(k0, 0) + ground_hist(k, j + 1) - ground_hist(k0, j + 1);
          const double false_ground = other_hist(k0, 0) + other_hist(k, j + 1) - other_hist(k0, j + 1);
          const double err = (false_ground + (static_cast<double>(fit.num_ground) - true_ground)) / n;
          if (err < best - 1e-12) {
            best = err;
            fit.split.max_height_m = fit.height_grid[static_cast<std::size_t>(k)];
            fit.split.min_normal_cos = fit.cos_grid[static_cast<std::size_t>(j)];
            fit.split.low_height_m = fit.height_grid[static_cast<std::size_t>(k0)];
          }
        }
      }
    }
  }
  fit.split.training_error = static_cast<float>(best);
  return fit;
}

double groundSplitError(const GroundSplit& split, std::span<const float> height_m, std::span<const float> normal_cos,
                        std::span<const std::uint8_t> is_ground) {
  assert(height_m.size() == normal_cos.size() && height_m.size() == is_ground.size());
  std::size_t wrong = 0, n = 0;
  for (std::size_t i = 0; i < height_m.size(); ++i) {
    if (!std::isfinite(height_m[i]) || !std::isfinite(normal_cos[i])) continue;
    ++n;
    wrong += split.isGround(height_m[i], normal_cos[i]) != (is_ground[i] != 0);
  }
  return n ? static_cast<double>(wrong) / static_cast<double>(n) : 0.0;
}

}  // namespace semmap

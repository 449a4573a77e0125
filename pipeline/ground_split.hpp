#pragma once
// Ground / non-ground separation by the Bayes decision rule (Sec. 6.1, 7.1).
//
// A datum is ground iff height < h and normal_cos > c (or, with the low band, height < h₀ ≤ h
// whatever its normal). The thresholds (h, c[, h₀]) minimise the
// empirical probability of error p(error) ≈ (FP + FN) / N (eq. 2) over a grid of `steps` values
// per dimension spanning the training data. Counting is done on a (steps+1)² histogram with 2D
// cumulative sums, so the search costs O(N + steps²) instead of O(N · steps²).
#include <Eigen/Core>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "pipeline/model.hpp"

namespace semmap {

struct GroundSplitOptions {
  /// Grid resolution per dimension (the paper: 100).
  int steps = 100;
  /// The grid spans these quantiles of each feature, so that a few outliers (a point 40 m up a
  /// tower) do not waste the resolution. 0 and 1 span the full range.
  double lower_quantile = 0.001;
  double upper_quantile = 0.999;
  /// Also search a low band h₀ ≤ h below which every datum is ground whatever its normal
  /// (GroundSplit::low_height_m): kerb faces, steps and the road at the foot of a car sit in
  /// vertical or rough patches. Not the paper's (false: its two thresholds exactly); the search
  /// keeps the band off unless it lowers the training error.
  bool low_band = true;

  bool isValid(std::string* why = nullptr) const;
};

struct GroundSplitFit {
  GroundSplit split;
  /// Candidate thresholds: height_grid[k] (ascending), cos_grid[j] (ascending).
  std::vector<float> height_grid, cos_grid;
  /// error(k, j) = (FP + FN) / N for thresholds (height_grid[k], cos_grid[j]).
  Eigen::MatrixXf error;
  std::size_t num_ground = 0, num_non_ground = 0;
};

/// Fits the thresholds. Non-finite data are skipped. Preconditions: equal sizes,
/// options.isValid(). With no usable data the default GroundSplit comes back with error 0.
GroundSplitFit fitGroundSplit(std::span<const float> height_m, std::span<const float> normal_cos,
                              std::span<const std::uint8_t> is_ground, const GroundSplitOptions& options = {});

/// (FP + FN) / N of `split` on labelled data (non-finite data skipped); 0 for no data.
double groundSplitError(const GroundSplit& split, std::span<const float> height_m, std::span<const float> normal_cos,
                        std::span<const std::uint8_t> is_ground);

}  // namespace semmap

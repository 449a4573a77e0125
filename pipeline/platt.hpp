#pragma once
// Probabilistic calibration of SVM outputs (Sec. 6.3): Platt's sigmoid
//     p(C | f) = 1 / (1 + exp(A f + B))
// fitted to decision values f of a hold-out set by minimising the negative log likelihood with
// Platt's target smoothing (positives t = (N+ + 1)/(N+ + 2), negatives t = 1/(N- + 2)), using
// the Newton method with backtracking line search of Lin, Lin & Weng (2007), the numerically
// stable form of Platt's (1999) model-trust algorithm.
#include <cstdint>
#include <span>
#include <string>

namespace semmap {

struct PlattSigmoid {
  double A = -1.0;
  double B = 0.0;

  /// p(C | f), computed without overflow for any finite f.
  double probability(double decision_value) const;
  bool isFinite() const;
};

struct PlattOptions {
  /// Newton iterations at most (Lin et al. use 100).
  int max_iterations = 100;
  /// Stop when both gradient components are below this (Lin et al.: 1e-5).
  double gradient_tolerance = 1e-5;
  /// Line search gives up below this step (Lin et al.: 1e-10).
  double min_step = 1e-10;
  /// Added to the Hessian diagonal so it stays positive definite (Lin et al.: 1e-12).
  double hessian_ridge = 1e-12;

  bool isValid(std::string* why = nullptr) const;
};

struct PlattFit {
  PlattSigmoid sigmoid;
  /// Negative log likelihood of the smoothed targets at the solution.
  double negative_log_likelihood = 0.0;
  int iterations = 0;
  /// False when the iteration limit was hit or the line search failed; the sigmoid is then the
  /// best one found, still usable.
  bool converged = false;
};

/// Fits the sigmoid to `decision_values` with `is_positive[i]` the true class of datum i.
/// Preconditions: equal sizes, at least one datum, all values finite (asserted).
/// With only one class present the fit is still defined (smoothed targets keep it finite).
PlattFit fitPlatt(std::span<const double> decision_values, std::span<const std::uint8_t> is_positive,
                  const PlattOptions& options = {});

}  // namespace semmap

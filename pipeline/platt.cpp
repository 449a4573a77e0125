#include "pipeline/platt.hpp"

#include <cassert>
#include <cmath>
#include <vector>

namespace semmap {
namespace {

/// log(1 + exp(-|z|)) + max(z, 0)-style evaluation of the per-datum NLL term
///   t·(Af+B) + log(1 + exp(-(Af+B)))   for Af+B >= 0,
///   (t-1)·(Af+B) + log(1 + exp(Af+B)) otherwise,
/// which never exponentiates a large positive number.
double nllTerm(double t, double fApB) {
  return fApB >= 0 ? t * fApB + std::log1p(std::exp(-fApB)) : (t - 1.0) * fApB + std::log1p(std::exp(fApB));
}

double negativeLogLikelihood(std::span<const double> f, const std::vector<double>& t, double A, double B) {
  double nll = 0.0;
  for (std::size_t i = 0; i < f.size(); ++i) nll += nllTerm(t[i], A * f[i] + B);
  return nll;
}

}  // namespace

double PlattSigmoid::probability(double decision_value) const {
  const double fApB = A * decision_value + B;
  // 1/(1+exp(x)) written so that exp never overflows.
  if (fApB >= 0) {
    const double e = std::exp(-fApB);
    return e / (1.0 + e);
  }
  return 1.0 / (1.0 + std::exp(fApB));
}

bool PlattSigmoid::isFinite() const { return std::isfinite(A) && std::isfinite(B); }

bool PlattOptions::isValid(std::string* why) const {
  auto fail = [&](const char* msg) {
    if (why) *why = msg;
    return false;
  };
  if (max_iterations < 1) return fail("max_iterations must be >= 1");
  if (!(gradient_tolerance > 0)) return fail("gradient_tolerance must be > 0");
  if (!(min_step > 0 && min_step < 1)) return fail("min_step must be in (0, 1)");
  if (!(hessian_ridge >= 0)) return fail("hessian_ridge must be >= 0");
  return true;
}

PlattFit fitPlatt(std::span<const double> f, std::span<const std::uint8_t> is_positive,
                  const PlattOptions& options) {
  assert(f.size() == is_positive.size() && !f.empty());
  assert(options.isValid());
  double n_pos = 0, n_neg = 0;
  for (auto p : is_positive) (p ? n_pos : n_neg) += 1.0;

  // Platt's smoothed targets: a Bayesian prior that keeps the fit finite even when the
  // hold-out set is perfectly separated.
  const double hi = (n_pos + 1.0) / (n_pos + 2.0);
  const double lo = 1.0 / (n_neg + 2.0);
  std::vector<double> t(f.size());
  for (std::size_t i = 0; i < f.size(); ++i) t[i] = is_positive[i] ? hi : lo;

  double A = 0.0;
  double B = std::log((n_neg + 1.0) / (n_pos + 1.0));
  double fval = negativeLogLikelihood(f, t, A, B);

  PlattFit fit;
  for (fit.iterations = 0; fit.iterations < options.max_iterations; ++fit.iterations) {
    // Gradient and Hessian of the NLL; p = 1/(1+exp(fApB)), q = 1 - p, both computed stably.
    double h11 = options.hessian_ridge, h22 = options.hessian_ridge, h21 = 0.0, g1 = 0.0, g2 = 0.0;
    for (std::size_t i = 0; i < f.size(); ++i) {
      const double fApB = A * f[i] + B;
      double p, q;
      if (fApB >= 0) {
        const double e = std::exp(-fApB);
        p = e / (1.0 + e);
        q = 1.0 / (1.0 + e);
      } else {
        const double e = std::exp(fApB);
        p = 1.0 / (1.0 + e);
        q = e / (1.0 + e);
      }
      const double d2 = p * q;
      h11 += f[i] * f[i] * d2;
      h22 += d2;
      h21 += f[i] * d2;
      const double d1 = t[i] - p;
      g1 += f[i] * d1;
      g2 += d1;
    }
    if (std::fabs(g1) < options.gradient_tolerance && std::fabs(g2) < options.gradient_tolerance) {
      fit.converged = true;
      break;
    }
    // Newton direction: -H^{-1} g.
    const double det = h11 * h22 - h21 * h21;
    const double dA = -(h22 * g1 - h21 * g2) / det;
    const double dB = -(-h21 * g1 + h11 * g2) / det;
    const double gd = g1 * dA + g2 * dB;

    // Backtracking (Armijo) line search.
    double step = 1.0;
    bool moved = false;
    while (step >= options.min_step) {
      const double newA = A + step * dA, newB = B + step * dB;
      const double newf = negativeLogLikelihood(f, t, newA, newB);
      if (newf < fval + 1e-4 * step * gd) {
        A = newA;
        B = newB;
        fval = newf;
        moved = true;
        break;
      }
      step *= 0.5;
    }
    if (!moved) {
      // The line search fails when the predicted decrease is below the rounding of the NLL sum:
      // that is the optimum to machine precision (not a failure) when the decrement is tiny.
      fit.converged = std::fabs(gd) <= 1e-9 * (1.0 + std::fabs(fval));
      break;
    }
  }
  fit.sigmoid = PlattSigmoid{A, B};
  fit.negative_log_likelihood = fval;
  return fit;
}

}  // namespace semmap

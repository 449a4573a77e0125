#include "pipeline/calib/least_squares.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cassert>
#include <cmath>

namespace semmap::calib {

bool LmOptions::isValid(std::string* why) const {
  auto fail = [&](const char* m) {
    if (why) *why = m;
    return false;
  };
  if (max_iterations < 1) return fail("max_iterations must be >= 1");
  if (!(function_tolerance >= 0.0)) return fail("function_tolerance must be >= 0");
  if (!(parameter_tolerance >= 0.0)) return fail("parameter_tolerance must be >= 0");
  if (!(initial_lambda > 0.0)) return fail("initial_lambda must be > 0");
  if (!(jacobian_step > 0.0 && jacobian_step < 1e-2)) return fail("jacobian_step must be in (0, 1e-2)");
  return true;
}

Eigen::MatrixXd numericJacobian(const ResidualFunction& f, const Eigen::VectorXd& x, double relative_step) {
  Eigen::VectorXd r0;
  f(x, r0);
  Eigen::MatrixXd J(r0.size(), x.size());
  Eigen::VectorXd xp = x, rp, rm;
  for (Eigen::Index i = 0; i < x.size(); ++i) {
    const double h = relative_step * std::max(std::abs(x[i]), 1.0);
    xp[i] = x[i] + h;
    f(xp, rp);
    xp[i] = x[i] - h;
    f(xp, rm);
    xp[i] = x[i];
    J.col(i) = (rp - rm) / (2.0 * h);
  }
  return J;
}

LmSummary solveLevenbergMarquardt(const ResidualFunction& f, Eigen::VectorXd& x, const LmOptions& options) {
  assert(options.isValid());
  LmSummary summary;
  Eigen::VectorXd r;
  f(x, r);
  assert(r.allFinite());
  summary.num_residuals = static_cast<int>(r.size());
  double cost = 0.5 * r.squaredNorm();
  summary.initial_cost = cost;
  summary.final_cost = cost;
  if (x.size() == 0 || r.size() == 0) {
    summary.converged = true;
    return summary;
  }

  Eigen::MatrixXd J = numericJacobian(f, x, options.jacobian_step);
  Eigen::MatrixXd JtJ = J.transpose() * J;
  Eigen::VectorXd g = J.transpose() * r;
  double lambda = options.initial_lambda * std::max(JtJ.diagonal().maxCoeff(), 1e-12);
  Eigen::VectorXd r_new;
  for (int it = 0; it < options.max_iterations; ++it) {
    summary.iterations = it + 1;
    // Marquardt's scaling: damp each parameter relative to its own curvature, so parameters in
    // metres and radians are treated alike.
    Eigen::MatrixXd A = JtJ;
    A.diagonal() += lambda * (JtJ.diagonal().array().max(1e-12)).matrix();
    const Eigen::VectorXd step = A.ldlt().solve(-g);
    if (!step.allFinite()) break;
    if (step.norm() < options.parameter_tolerance * (x.norm() + options.parameter_tolerance)) {
      summary.converged = true;
      break;
    }
    const Eigen::VectorXd x_new = x + step;
    f(x_new, r_new);
    const double cost_new = r_new.allFinite() ? 0.5 * r_new.squaredNorm() : INFINITY;
    if (cost_new < cost) {
      const double reduction = cost - cost_new;
      x = x_new;
      r = r_new;
      cost = cost_new;
      lambda = std::max(lambda / 3.0, 1e-15);
      if (reduction < options.function_tolerance * cost_new || cost_new == 0.0) {
        summary.converged = true;
        break;
      }
      J = numericJacobian(f, x, options.jacobian_step);
      JtJ = J.transpose() * J;
      g = J.transpose() * r;
    } else {
      lambda *= 4.0;
      if (lambda > 1e16) {
        summary.converged = true;  // no descent direction left: at a minimum to machine precision
        break;
      }
    }
  }
  summary.final_cost = cost;
  return summary;
}

}  // namespace semmap::calib

#pragma once
// A small dense Levenberg–Marquardt solver for the calibration's non-linear refinements
// (corner refinement, the rigid fit, the known-size rectangle fit). Problems here have at most
// a few dozen parameters and a few thousand residuals, so the Jacobian is formed densely by
// central differences: simple, and exact enough for residuals that are smooth in the parameters.
#include <Eigen/Core>
#include <functional>
#include <string>

namespace semmap::calib {

/// Fills `residuals` (resized by the callee, same size on every call) for parameters `x`.
using ResidualFunction = std::function<void(const Eigen::VectorXd& x, Eigen::VectorXd& residuals)>;

struct LmOptions {
  /// Upper bound on accepted + rejected steps.
  int max_iterations = 100;
  /// Stop when a step reduces the cost by less than this fraction of it.
  double function_tolerance = 1e-12;
  /// Stop when the step is smaller than this times (|x| + this).
  double parameter_tolerance = 1e-12;
  /// Initial damping relative to the largest diagonal entry of JᵀJ.
  double initial_lambda = 1e-4;
  /// Central-difference step relative to max(|x_i|, 1).
  double jacobian_step = 1e-6;

  bool isValid(std::string* why = nullptr) const;
};

struct LmSummary {
  bool converged = false;  // a tolerance was met (false: iteration limit or no descent possible)
  int iterations = 0;
  double initial_cost = 0.0;  // ½ Σ r² at the start
  double final_cost = 0.0;    // ½ Σ r² at the returned x
  int num_residuals = 0;
};

/// Minimises ½ Σ r(x)² starting from `x` (updated in place). Precondition: the residual count
/// does not depend on x and the initial residuals are finite.
LmSummary solveLevenbergMarquardt(const ResidualFunction& f, Eigen::VectorXd& x, const LmOptions& options = {});

/// Dense Jacobian of f at x by central differences (exposed for tests and covariance estimates).
Eigen::MatrixXd numericJacobian(const ResidualFunction& f, const Eigen::VectorXd& x, double relative_step = 1e-6);

}  // namespace semmap::calib

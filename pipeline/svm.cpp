#include "pipeline/svm.hpp"

#include <svm.h>

#include <Eigen/Cholesky>
#include <algorithm>
#include <atomic>
#include <cassert>
#include <cmath>
#include <mutex>
#include <numeric>
#include <random>
#include <thread>

namespace semmap {
namespace {

// ---- libsvm plumbing -------------------------------------------------------------------------

void silentPrint(const char*) {}

/// libsvm prints training progress to stdout by default; library code must not print.
void silenceLibsvm() {
  static std::once_flag once;
  std::call_once(once, [] { svm_set_print_string_function(&silentPrint); });
}

/// Sparse libsvm rows for a dense sample matrix: zero entries are omitted (libsvm treats a
/// missing index as 0), which makes histogram features cheap to train on.
struct LibsvmProblem {
  std::vector<svm_node> nodes;
  std::vector<svm_node*> rows;
  std::vector<double> labels;
  svm_problem problem{};

  LibsvmProblem(const SampleMatrix& samples, std::span<const std::uint8_t> is_positive) {
    const Eigen::Index n = samples.rows(), d = samples.cols();
    std::size_t count = 0;
    for (Eigen::Index i = 0; i < n; ++i)
      for (Eigen::Index j = 0; j < d; ++j) count += samples(i, j) != 0.0f;
    nodes.reserve(count + static_cast<std::size_t>(n));
    std::vector<std::size_t> start(static_cast<std::size_t>(n));
    for (Eigen::Index i = 0; i < n; ++i) {
      start[static_cast<std::size_t>(i)] = nodes.size();
      for (Eigen::Index j = 0; j < d; ++j)
        if (samples(i, j) != 0.0f) nodes.push_back(svm_node{static_cast<int>(j + 1), samples(i, j)});
      nodes.push_back(svm_node{-1, 0.0});
    }
    rows.resize(static_cast<std::size_t>(n));
    labels.resize(static_cast<std::size_t>(n));
    for (std::size_t i = 0; i < rows.size(); ++i) {
      rows[i] = nodes.data() + start[i];
      labels[i] = is_positive[i] ? 1.0 : -1.0;
    }
    problem.l = static_cast<int>(n);
    problem.y = labels.data();
    problem.x = rows.data();
  }
};

svm_parameter libsvmParameter(const SvmParams& params, const SvmTrainOptions& options) {
  svm_parameter p{};
  p.svm_type = C_SVC;
  p.kernel_type = RBF;
  p.gamma = params.gamma;
  p.cache_size = options.cache_size_mb;
  p.eps = options.tolerance;
  p.C = params.C;
  p.nr_weight = 0;
  p.shrinking = options.shrinking ? 1 : 0;
  p.probability = 0;
  return p;
}

/// +1 when libsvm's first label is the positive class (its decision value then already points
/// the right way), -1 otherwise.
double orientation(const svm_model* model) { return model->label[0] == 1 ? 1.0 : -1.0; }

struct ModelDeleter {
  void operator()(svm_model* m) const { svm_free_and_destroy_model(&m); }
};
using ModelPtr = std::unique_ptr<svm_model, ModelDeleter>;

ModelPtr trainLibsvm(const LibsvmProblem& prob, const SvmParams& params, const SvmTrainOptions& options) {
  silenceLibsvm();
  const svm_parameter p = libsvmParameter(params, options);
  assert(svm_check_parameter(&prob.problem, &p) == nullptr);
  return ModelPtr(svm_train(&prob.problem, &p));
}

bool bothClasses(std::span<const std::uint8_t> is_positive) {
  bool pos = false, neg = false;
  for (auto p : is_positive) (p ? pos : neg) = true;
  return pos && neg;
}

// ---- dense kernel evaluation -----------------------------------------------------------------

/// Rows per evaluation block: the distance block (rows × basis) stays in cache-sized pieces.
constexpr Eigen::Index kBlockRows = 256;

template <typename Scalar>
using DenseMatrix = Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic>;

/// Squared distances of `x_block` rows to every basis row: ||x||² + ||z||² - 2 X Zᵀ, clamped at
/// zero (rounding can make a tiny distance negative).
template <typename Scalar>
void squaredDistances(const DenseMatrix<Scalar>& x_block, const DenseMatrix<Scalar>& basis,
                      const Eigen::Matrix<Scalar, Eigen::Dynamic, 1>& basis_sq, DenseMatrix<Scalar>& d2) {
  d2.noalias() = x_block * basis.transpose();
  const Eigen::Matrix<Scalar, Eigen::Dynamic, 1> x_sq = x_block.rowwise().squaredNorm();
  d2 = ((d2 * Scalar(-2)).colwise() + x_sq).rowwise() + basis_sq.transpose();
  d2 = d2.cwiseMax(Scalar(0));
}

std::vector<double> supportWeights(const RbfBank& bank) {
  std::vector<double> w(static_cast<std::size_t>(bank.basis.rows()), 0.0);
  for (const auto& f : bank.functions) {
    for (Eigen::Index j = 0; j < f.weight.size(); ++j) {
      const std::size_t row = f.basis_index.empty() ? static_cast<std::size_t>(j) : f.basis_index[static_cast<std::size_t>(j)];
      w[row] += std::fabs(f.weight[j]);
    }
  }
  return w;
}

/// Weighted k-means++ seeding (D² sampling) followed by weighted Lloyd iterations.
DenseMatrix<double> kmeansCentres(const DenseMatrix<double>& points, const std::vector<double>& weight, int k,
                                  int iterations, std::uint32_t seed) {
  const Eigen::Index n = points.rows();
  std::mt19937 rng(seed);
  DenseMatrix<double> centres(k, points.cols());
  Eigen::VectorXd best_d2 = Eigen::VectorXd::Constant(n, std::numeric_limits<double>::infinity());
  std::discrete_distribution<Eigen::Index> first(weight.begin(), weight.end());
  centres.row(0) = points.row(first(rng));
  for (int c = 1; c < k; ++c) {
    best_d2 = best_d2.cwiseMin((points.rowwise() - centres.row(c - 1)).rowwise().squaredNorm());
    std::vector<double> p(static_cast<std::size_t>(n));
    for (Eigen::Index i = 0; i < n; ++i) p[static_cast<std::size_t>(i)] = weight[static_cast<std::size_t>(i)] * best_d2[i];
    if (std::accumulate(p.begin(), p.end(), 0.0) <= 0.0) p.assign(p.size(), 1.0);
    std::discrete_distribution<Eigen::Index> next(p.begin(), p.end());
    centres.row(c) = points.row(next(rng));
  }
  for (int it = 0; it < iterations; ++it) {
    DenseMatrix<double> d2;
    const Eigen::VectorXd centres_sq = centres.rowwise().squaredNorm();
    squaredDistances<double>(points, centres, centres_sq, d2);
    DenseMatrix<double> sum = DenseMatrix<double>::Zero(k, points.cols());
    Eigen::VectorXd mass = Eigen::VectorXd::Zero(k);
    for (Eigen::Index i = 0; i < n; ++i) {
      Eigen::Index c;
      d2.row(i).minCoeff(&c);
      sum.row(c) += weight[static_cast<std::size_t>(i)] * points.row(i);
      mass[c] += weight[static_cast<std::size_t>(i)];
    }
    for (int c = 0; c < k; ++c)
      if (mass[c] > 0) centres.row(c) = sum.row(c) / mass[c];  // empty clusters keep their centre
  }
  return centres;
}

DenseMatrix<double> rbfGram(const DenseMatrix<double>& a, const DenseMatrix<double>& b, double gamma) {
  DenseMatrix<double> d2;
  const Eigen::VectorXd b_sq = b.rowwise().squaredNorm();
  squaredDistances<double>(a, b, b_sq, d2);
  return (d2.array() * -gamma).exp().matrix();
}

/// Each function's orthogonal projection in the RKHS of its gamma onto the centres' span:
/// (K_ZZ + ridge I) β = K_ZS α.
std::vector<RbfFunction> projectedFunctions(const RbfBank& exact, const DenseMatrix<double>& pool,
                                            const DenseMatrix<double>& centres, double ridge) {
  std::vector<RbfFunction> out;
  for (const auto& f : exact.functions) {
    DenseMatrix<double> support(f.basis_index.empty() ? pool.rows() : static_cast<Eigen::Index>(f.basis_index.size()), pool.cols());
    for (Eigen::Index j = 0; j < support.rows(); ++j)
      support.row(j) = pool.row(f.basis_index.empty() ? j : f.basis_index[static_cast<std::size_t>(j)]);
    DenseMatrix<double> kzz = rbfGram(centres, centres, f.gamma);
    kzz.diagonal().array() += ridge;
    const Eigen::VectorXd rhs = rbfGram(centres, support, f.gamma) * f.weight;
    out.push_back(RbfFunction{f.gamma, f.bias, {}, kzz.ldlt().solve(rhs)});
  }
  return out;
}

/// Samples that fit the reduced weights (x, with the exact decision values `target`) and others
/// that judge them (v, `check`).
struct FitData {
  DenseMatrix<double> x;
  Eigen::MatrixXd target;
  DenseMatrix<double> v;
  Eigen::MatrixXd check;
};

/// The bank's functions grouped by gamma (one kernel matrix serves a group), in first-seen order.
struct GammaGroup {
  double gamma;
  std::vector<std::size_t> functions;
};
std::vector<GammaGroup> gammaGroups(const RbfBank& bank) {
  std::vector<GammaGroup> groups;
  for (std::size_t k = 0; k < bank.functions.size(); ++k) {
    const double gamma = bank.functions[k].gamma;
    auto it = std::find_if(groups.begin(), groups.end(), [&](const GammaGroup& g) { return g.gamma == gamma; });
    if (it == groups.end()) it = groups.insert(groups.end(), GammaGroup{gamma, {}});
    it->functions.push_back(k);
  }
  return groups;
}

/// Least-squares weights of every function on `centres` at fit.x (one solve per gamma); a
/// function whose solve is not finite gets an empty vector.
std::vector<Eigen::VectorXd> fittedWeights(const RbfBank& exact, const DenseMatrix<double>& centres, const FitData& fit,
                                           double fit_ridge) {
  std::vector<Eigen::VectorXd> beta(exact.functions.size());
  for (const auto& group : gammaGroups(exact)) {
    const DenseMatrix<double> kxz = rbfGram(fit.x, centres, group.gamma);
    DenseMatrix<double> normal = kxz.transpose() * kxz;
    normal.diagonal().array() += fit_ridge * normal.diagonal().mean();
    const auto solver = normal.ldlt();
    for (const std::size_t j : group.functions) {
      const auto col = static_cast<Eigen::Index>(j);
      Eigen::VectorXd b = solver.solve(kxz.transpose() * (fit.target.col(col).array() - exact.functions[j].bias).matrix());
      if (b.allFinite()) beta[j] = std::move(b);
    }
  }
  return beta;
}

/// Per function the projection or the fit on `centres`, whichever is closer to the exact values
/// at the judging samples; `judged_error` = the sum over functions of that mean |error|.
std::vector<RbfFunction> bestFunctions(const RbfBank& exact, const DenseMatrix<double>& pool,
                                       const DenseMatrix<double>& centres, const FitData& fit,
                                       const ReducedSetOptions& options, double* judged_error) {
  std::vector<RbfFunction> out = projectedFunctions(exact, pool, centres, options.ridge);
  const std::vector<Eigen::VectorXd> beta = fittedWeights(exact, centres, fit, options.fit_ridge);
  *judged_error = 0.0;
  for (const auto& group : gammaGroups(exact)) {
    const DenseMatrix<double> kvz = rbfGram(fit.v, centres, group.gamma);
    for (const std::size_t j : group.functions) {
      const auto col = static_cast<Eigen::Index>(j);
      const double projected_error = ((kvz * out[j].weight).array() + out[j].bias - fit.check.col(col).array()).abs().mean();
      double error = projected_error;
      if (beta[j].size() > 0) {
        const double fitted_error = ((kvz * beta[j]).array() + out[j].bias - fit.check.col(col).array()).abs().mean();
        if (fitted_error < projected_error) out[j].weight = beta[j], error = fitted_error;
      }
      *judged_error += error;
    }
  }
  return out;
}

/// Squared fit error Σ_f Σ_i (K_f(X, Z) β_f + b_f − t_f)² over the functions with weights, and,
/// when `gradient` is given, its gradient in the centres with β fixed,
/// ∂/∂z_jd = Σ_i W_ij (x_id − z_jd), W = Σ_f 4 γ_f (r_f β_fᵀ) ∘ K_f,
/// and the diagonal of the Gauss–Newton matrix, H_jd = Σ_i Q_ij (x_id − z_jd)²,
/// Q = Σ_f 4 γ_f² K_f² diag(β_f²).
double fitLoss(const RbfBank& exact, const DenseMatrix<double>& centres, const std::vector<Eigen::VectorXd>& beta,
               const FitData& fit, DenseMatrix<double>* gradient, DenseMatrix<double>* curvature) {
  double loss = 0.0;
  DenseMatrix<double> w, q;
  if (gradient) w = q = DenseMatrix<double>::Zero(fit.x.rows(), centres.rows());
  for (const auto& group : gammaGroups(exact)) {
    const double gamma = group.gamma;
    const DenseMatrix<double> k = rbfGram(fit.x, centres, gamma);
    DenseMatrix<double> rb;           // Σ_f r_f β_fᵀ for this gamma
    Eigen::VectorXd beta_sq;          // Σ_f β_f²
    if (gradient) rb = DenseMatrix<double>::Zero(k.rows(), k.cols()), beta_sq = Eigen::VectorXd::Zero(k.cols());
    for (const std::size_t j : group.functions) {
      if (beta[j].size() == 0) continue;
      const auto col = static_cast<Eigen::Index>(j);
      const Eigen::VectorXd r = (k * beta[j]).array() + exact.functions[j].bias - fit.target.col(col).array();
      loss += r.squaredNorm();
      if (gradient) rb.noalias() += r * beta[j].transpose(), beta_sq += beta[j].cwiseAbs2();
    }
    if (gradient) {
      w.array() += 4.0 * gamma * rb.array() * k.array();
      q.noalias() += (4.0 * gamma * gamma) * k.cwiseAbs2() * beta_sq.asDiagonal();
    }
  }
  if (gradient) {
    *gradient = w.transpose() * fit.x - w.colwise().sum().transpose().asDiagonal() * centres;
    const Eigen::VectorXd q_sum = q.colwise().sum().transpose();
    *curvature = q.transpose() * fit.x.cwiseAbs2() - 2.0 * centres.cwiseProduct(q.transpose() * fit.x) +
                 q_sum.asDiagonal() * centres.cwiseAbs2();
  }
  return loss;
}

/// ReducedSetOptions::centre_iterations rounds of a diagonal Gauss–Newton step in the centres
/// (gradient and curvature with the weights fixed), damped Levenberg–Marquardt style; a trial is
/// accepted when its loss with its own refitted weights is lower (with the weights held fixed the
/// steps must be ~10⁻⁴ kernel widths: least-squares weights cancel in pairs).
DenseMatrix<double> optimiseCentres(const RbfBank& exact, DenseMatrix<double> centres, const FitData& fit,
                                    const ReducedSetOptions& options) {
  std::vector<Eigen::VectorXd> beta = fittedWeights(exact, centres, fit, options.fit_ridge);
  double damping = 0.1;  // relative to the mean curvature
  for (int round = 0; round < options.centre_iterations; ++round) {
    DenseMatrix<double> gradient, curvature;
    const double loss = fitLoss(exact, centres, beta, fit, &gradient, &curvature);
    if (!std::isfinite(loss) || !gradient.allFinite() || !curvature.allFinite()) break;
    const double mean_curvature = curvature.mean();
    if (!(mean_curvature > 0.0)) break;
    bool moved = false;
    for (int tries = 0; tries < 12 && !moved; ++tries) {
      const DenseMatrix<double> trial =
          centres - (gradient.array() / (curvature.array() + damping * mean_curvature)).matrix();
      // Variable projection: the trial is judged with its own refitted weights.
      std::vector<Eigen::VectorXd> trial_beta = fittedWeights(exact, trial, fit, options.fit_ridge);
      if (fitLoss(exact, trial, trial_beta, fit, nullptr, nullptr) < loss)
        centres = trial, beta = std::move(trial_beta), moved = true, damping = std::max(damping / 3.0, 1e-6);
      else
        damping *= 4.0;
    }
    if (!moved) break;
  }
  return centres;
}

}  // namespace

// ---- FeatureScaling --------------------------------------------------------------------------

FeatureScaling FeatureScaling::fit(const SampleMatrix& raw) {
  FeatureScaling s;
  const Eigen::Index d = raw.cols();
  s.offset = Eigen::VectorXf::Zero(d);
  s.scale = Eigen::VectorXf::Zero(d);
  if (raw.rows() == 0) return s;
  for (Eigen::Index j = 0; j < d; ++j) {
    const float lo = raw.col(j).minCoeff(), hi = raw.col(j).maxCoeff();
    s.offset[j] = 0.5f * (lo + hi);
    s.scale[j] = hi > lo ? 2.0f / (hi - lo) : 0.0f;
  }
  return s;
}

void FeatureScaling::apply(SampleMatrix& samples) const {
  assert(samples.cols() == dims());
  samples = ((samples.rowwise() - offset.transpose()).array().rowwise() * scale.transpose().array()).matrix();
}

bool FeatureScaling::isFinite() const {
  return offset.size() == scale.size() && offset.allFinite() && scale.allFinite();
}

// ---- options ---------------------------------------------------------------------------------

bool SvmTrainOptions::isValid(std::string* why) const {
  auto fail = [&](const char* m) { return (why ? (*why = m, false) : false); };
  if (!(cache_size_mb > 0)) return fail("cache_size_mb must be > 0");
  if (!(tolerance > 0)) return fail("tolerance must be > 0");
  return true;
}

bool ReducedSetOptions::isValid(std::string* why) const {
  auto fail = [&](const char* m) { return (why ? (*why = m, false) : false); };
  if (centres < 0) return fail("centres must be >= 0");
  if (kmeans_iterations < 0) return fail("kmeans_iterations must be >= 0");
  if (!(ridge >= 0 && std::isfinite(ridge))) return fail("ridge must be finite and >= 0");
  if (max_fit_samples < 0) return fail("max_fit_samples must be >= 0");
  if (!(fit_ridge > 0 && std::isfinite(fit_ridge))) return fail("fit_ridge must be finite and > 0");
  if (centre_iterations < 0) return fail("centre_iterations must be >= 0");
  return true;
}

bool GridSearchOptions::isValid(std::string* why) const {
  auto fail = [&](const std::string& m) { return (why ? (*why = m, false) : false); };
  if (C_values.empty()) return fail("C_values must not be empty");
  if (gamma_factors.empty()) return fail("gamma_factors must not be empty");
  for (double c : C_values)
    if (!(c > 0 && std::isfinite(c))) return fail("C_values must be finite and > 0");
  for (double g : gamma_factors)
    if (!(g > 0 && std::isfinite(g))) return fail("gamma_factors must be finite and > 0");
  if (folds < 2) return fail("folds must be >= 2");
  if (max_per_class < 0) return fail("max_per_class must be >= 0");
  if (threads < 1) return fail("threads must be >= 1");
  std::string inner;
  if (!train.isValid(&inner)) return fail("train." + inner);
  return true;
}

// ---- training --------------------------------------------------------------------------------

TrainedSvm trainRbfSvm(const SampleMatrix& samples, std::span<const std::uint8_t> is_positive,
                       const SvmParams& params, const SvmTrainOptions& options) {
  assert(static_cast<std::size_t>(samples.rows()) == is_positive.size());
  assert(bothClasses(is_positive));
  assert(options.isValid());
  const LibsvmProblem prob(samples, is_positive);
  const ModelPtr model = trainLibsvm(prob, params, options);
  const double sign = orientation(model.get());

  TrainedSvm out;
  out.params = params;
  out.bias = -sign * model->rho[0];
  std::vector<std::pair<std::uint32_t, double>> sv(static_cast<std::size_t>(model->l));
  for (int i = 0; i < model->l; ++i)
    sv[static_cast<std::size_t>(i)] = {static_cast<std::uint32_t>(model->sv_indices[i] - 1), sign * model->sv_coef[0][i]};
  std::sort(sv.begin(), sv.end());
  for (const auto& [row, c] : sv) {
    out.sv_rows.push_back(row);
    out.coef.push_back(c);
  }
  return out;
}

struct LibsvmModel::Impl {
  LibsvmProblem problem;
  ModelPtr model;
  double sign = 1.0;
  Impl(const SampleMatrix& s, std::span<const std::uint8_t> y) : problem(s, y) {}
};

LibsvmModel::LibsvmModel(const SampleMatrix& samples, std::span<const std::uint8_t> is_positive,
                         const SvmParams& params, const SvmTrainOptions& options)
    : impl_(std::make_unique<Impl>(samples, is_positive)) {
  assert(bothClasses(is_positive));
  impl_->model = trainLibsvm(impl_->problem, params, options);
  impl_->sign = orientation(impl_->model.get());
}

LibsvmModel::~LibsvmModel() = default;

double LibsvmModel::decisionValue(const float* x, int dims) const {
  std::vector<svm_node> nodes;
  nodes.reserve(static_cast<std::size_t>(dims) + 1);
  for (int j = 0; j < dims; ++j)
    if (x[j] != 0.0f) nodes.push_back(svm_node{j + 1, x[j]});
  nodes.push_back(svm_node{-1, 0.0});
  double value = 0.0;
  svm_predict_values(impl_->model.get(), nodes.data(), &value);
  return impl_->sign * value;
}

int LibsvmModel::numSupportVectors() const { return impl_->model->l; }

// ---- banks -----------------------------------------------------------------------------------

RbfBank makeExactBank(const SampleMatrix& samples, const std::vector<TrainedSvm>& svms) {
  std::vector<std::uint32_t> all;
  for (const auto& s : svms) all.insert(all.end(), s.sv_rows.begin(), s.sv_rows.end());
  std::sort(all.begin(), all.end());
  all.erase(std::unique(all.begin(), all.end()), all.end());

  RbfBank bank;
  bank.basis.resize(static_cast<Eigen::Index>(all.size()), samples.cols());
  for (std::size_t i = 0; i < all.size(); ++i) bank.basis.row(static_cast<Eigen::Index>(i)) = samples.row(all[i]);
  for (const auto& s : svms) {
    RbfFunction f;
    f.gamma = s.params.gamma;
    f.bias = s.bias;
    f.weight.resize(static_cast<Eigen::Index>(s.coef.size()));
    for (std::size_t i = 0; i < s.sv_rows.size(); ++i) {
      const auto it = std::lower_bound(all.begin(), all.end(), s.sv_rows[i]);
      f.basis_index.push_back(static_cast<std::uint32_t>(it - all.begin()));
      f.weight[static_cast<Eigen::Index>(i)] = s.coef[i];
    }
    bank.functions.push_back(std::move(f));
  }
  return bank;
}

bool RbfBank::isValid(std::string* why) const {
  auto fail = [&](const std::string& m) { return (why ? (*why = m, false) : false); };
  if (!basis.allFinite()) return fail("basis has non-finite values");
  for (std::size_t k = 0; k < functions.size(); ++k) {
    const auto& f = functions[k];
    const std::string name = "function " + std::to_string(k);
    if (!(std::isfinite(f.gamma) && f.gamma > 0)) return fail(name + ": gamma must be finite and > 0");
    if (!std::isfinite(f.bias)) return fail(name + ": bias is not finite");
    if (!f.weight.allFinite()) return fail(name + ": weights are not finite");
    if (f.basis_index.empty()) {
      if (f.weight.size() != basis.rows()) return fail(name + ": dense weights must match the basis rows");
    } else {
      if (static_cast<std::size_t>(f.weight.size()) != f.basis_index.size())
        return fail(name + ": one weight per basis index expected");
      for (std::size_t j = 0; j < f.basis_index.size(); ++j) {
        if (f.basis_index[j] >= basis.rows()) return fail(name + ": basis index out of range");
        if (j > 0 && f.basis_index[j] <= f.basis_index[j - 1]) return fail(name + ": basis indices must ascend");
      }
    }
  }
  return true;
}

Eigen::MatrixXd RbfBank::evaluateExact(const SampleMatrix& samples) const {
  assert(samples.cols() == basis.cols());
  const Eigen::Index n = samples.rows();
  Eigen::MatrixXd out(n, static_cast<Eigen::Index>(functions.size()));
  const DenseMatrix<double> z = basis.cast<double>();
  const Eigen::VectorXd z_sq = z.rowwise().squaredNorm();
  DenseMatrix<double> d2, sub;
  for (Eigen::Index r0 = 0; r0 < n; r0 += kBlockRows) {
    const Eigen::Index rows = std::min(kBlockRows, n - r0);
    const DenseMatrix<double> x = samples.middleRows(r0, rows).cast<double>();
    squaredDistances<double>(x, z, z_sq, d2);
    for (std::size_t k = 0; k < functions.size(); ++k) {
      const RbfFunction& f = functions[k];
      // Gather this function's columns, then one vectorised exp and one GEMV.
      if (f.basis_index.empty()) {
        sub = d2;
      } else {
        sub.resize(rows, static_cast<Eigen::Index>(f.basis_index.size()));
        for (std::size_t j = 0; j < f.basis_index.size(); ++j) sub.col(static_cast<Eigen::Index>(j)) = d2.col(f.basis_index[j]);
      }
      out.block(r0, static_cast<Eigen::Index>(k), rows, 1).noalias() = (sub.array() * -f.gamma).exp().matrix() * f.weight;
      out.block(r0, static_cast<Eigen::Index>(k), rows, 1).array() += f.bias;
    }
  }
  return out;
}

Eigen::MatrixXf RbfBank::evaluateFast(const SampleMatrix& samples) const {
  assert(samples.cols() == basis.cols());
  const Eigen::Index n = samples.rows();
  Eigen::MatrixXf out(n, static_cast<Eigen::Index>(functions.size()));
  const DenseMatrix<float> z = basis;
  const Eigen::VectorXf z_sq = z.rowwise().squaredNorm();
  // Functions with the same gamma share one kernel block: one vectorised exp per gamma and one
  // GEMM with their dense float weights (zeros where a function does not use a basis row).
  struct KernelBlock {
    float gamma;
    std::vector<Eigen::Index> columns;  // output columns
    DenseMatrix<float> weights;         // basis rows × functions
    Eigen::RowVectorXf bias;
  };
  std::vector<KernelBlock> groups;
  for (const auto& group : gammaGroups(*this))
    groups.push_back(KernelBlock{static_cast<float>(group.gamma),
                                 std::vector<Eigen::Index>(group.functions.begin(), group.functions.end()), {}, {}});
  for (auto& g : groups) {
    g.weights = DenseMatrix<float>::Zero(basis.rows(), static_cast<Eigen::Index>(g.columns.size()));
    g.bias.resize(static_cast<Eigen::Index>(g.columns.size()));
    for (std::size_t c = 0; c < g.columns.size(); ++c) {
      const RbfFunction& f = functions[static_cast<std::size_t>(g.columns[c])];
      const auto ci = static_cast<Eigen::Index>(c);
      g.bias[ci] = static_cast<float>(f.bias);
      if (f.basis_index.empty()) {
        g.weights.col(ci) = f.weight.cast<float>();
      } else {
        for (std::size_t j = 0; j < f.basis_index.size(); ++j)
          g.weights(f.basis_index[j], ci) = static_cast<float>(f.weight[static_cast<Eigen::Index>(j)]);
      }
    }
  }
  DenseMatrix<float> d2, kernel, values;
  for (Eigen::Index r0 = 0; r0 < n; r0 += kBlockRows) {
    const Eigen::Index rows = std::min(kBlockRows, n - r0);
    const DenseMatrix<float> x = samples.middleRows(r0, rows);
    squaredDistances<float>(x, z, z_sq, d2);
    for (const auto& g : groups) {
      kernel = (d2.array() * -g.gamma).exp().matrix();
      values.noalias() = kernel * g.weights;
      values.rowwise() += g.bias;
      for (std::size_t c = 0; c < g.columns.size(); ++c)
        out.block(r0, g.columns[c], rows, 1) = values.col(static_cast<Eigen::Index>(c));
    }
  }
  return out;
}

RbfBank reduceBank(const RbfBank& exact, const ReducedSetOptions& options, const SampleMatrix* fit_samples) {
  assert(options.isValid());
  RbfBank out;
  if (options.centres == 0 || exact.basis.rows() <= options.centres) {
    // Small enough: the exact functions with dense weights over the shared basis.
    out.basis = exact.basis;
    for (const auto& f : exact.functions) {
      RbfFunction g{f.gamma, f.bias, {}, Eigen::VectorXd::Zero(exact.basis.rows())};
      if (f.basis_index.empty()) {
        g.weight = f.weight;
      } else {
        for (std::size_t j = 0; j < f.basis_index.size(); ++j) g.weight[f.basis_index[j]] = f.weight[static_cast<Eigen::Index>(j)];
      }
      out.functions.push_back(std::move(g));
    }
    return out;
  }
  const DenseMatrix<double> pool = exact.basis.cast<double>();
  const DenseMatrix<double> centres =
      kmeansCentres(pool, supportWeights(exact), options.centres, options.kmeans_iterations, options.seed);
  if (!fit_samples || fit_samples->rows() < 2 || options.max_fit_samples == 0) {
    out.basis = centres.cast<float>();
    out.functions = projectedFunctions(exact, pool, out.basis.cast<double>(), options.ridge);
    return out;
  }
  // Least squares at the samples: min ‖K_XZ β − (f(X) − b)‖² + λ‖β‖², one K_XZ per gamma, on
  // every other strided sample; the rows in between judge it against the projection, and each
  // function keeps whichever reproduces the exact decision values better there.
  const Eigen::Index n = std::min<Eigen::Index>(fit_samples->rows() / 2, options.max_fit_samples);
  SampleMatrix xs(n, fit_samples->cols()), vs(n, fit_samples->cols());
  for (Eigen::Index i = 0; i < n; ++i) {
    const Eigen::Index at = (2 * i) * (fit_samples->rows() / 2) / n;
    xs.row(i) = fit_samples->row(at);
    vs.row(i) = fit_samples->row(at + 1);
  }
  const FitData fit{xs.cast<double>(), exact.evaluateExact(xs), vs.cast<double>(), exact.evaluateExact(vs)};
  double judged_error = 0.0;
  out.basis = centres.cast<float>();
  out.functions = bestFunctions(exact, pool, out.basis.cast<double>(), fit, options, &judged_error);
  if (options.centre_iterations > 0) {
    const DenseMatrix<double> moved = optimiseCentres(exact, centres, fit, options);
    double moved_error = 0.0;
    const DenseMatrix<double> moved_f = moved.cast<float>().cast<double>();  // judge what is stored
    auto functions = bestFunctions(exact, pool, moved_f, fit, options, &moved_error);
    if (moved_error < judged_error) {
      out.basis = moved.cast<float>();
      out.functions = std::move(functions);
    }
  }
  return out;
}

// ---- cross-validation and grid search --------------------------------------------------------

std::vector<int> stratifiedFolds(std::span<const std::uint8_t> is_positive, int folds, std::uint32_t seed) {
  assert(folds >= 1);
  std::vector<std::size_t> pos, neg;
  for (std::size_t i = 0; i < is_positive.size(); ++i) (is_positive[i] ? pos : neg).push_back(i);
  std::mt19937 rng(seed);
  std::shuffle(pos.begin(), pos.end(), rng);
  std::shuffle(neg.begin(), neg.end(), rng);
  std::vector<int> fold_of(is_positive.size(), 0);
  for (std::size_t i = 0; i < pos.size(); ++i) fold_of[pos[i]] = static_cast<int>(i % static_cast<std::size_t>(folds));
  for (std::size_t i = 0; i < neg.size(); ++i) fold_of[neg[i]] = static_cast<int>(i % static_cast<std::size_t>(folds));
  return fold_of;
}

double crossValidationAccuracy(const SampleMatrix& samples, std::span<const std::uint8_t> is_positive,
                               const SvmParams& params, const std::vector<int>& fold_of, int folds,
                               const SvmTrainOptions& options) {
  std::size_t correct = 0, total = 0;
  for (int f = 0; f < folds; ++f) {
    std::vector<Eigen::Index> train_rows, test_rows;
    for (std::size_t i = 0; i < fold_of.size(); ++i)
      (fold_of[i] == f ? test_rows : train_rows).push_back(static_cast<Eigen::Index>(i));
    if (test_rows.empty()) continue;
    SampleMatrix train(static_cast<Eigen::Index>(train_rows.size()), samples.cols());
    SampleMatrix test(static_cast<Eigen::Index>(test_rows.size()), samples.cols());
    std::vector<std::uint8_t> train_y(train_rows.size());
    for (std::size_t i = 0; i < train_rows.size(); ++i) {
      train.row(static_cast<Eigen::Index>(i)) = samples.row(train_rows[i]);
      train_y[i] = is_positive[static_cast<std::size_t>(train_rows[i])];
    }
    for (std::size_t i = 0; i < test_rows.size(); ++i) test.row(static_cast<Eigen::Index>(i)) = samples.row(test_rows[i]);
    if (!bothClasses(train_y)) continue;
    const TrainedSvm svm = trainRbfSvm(train, train_y, params, options);
    const Eigen::MatrixXd values = makeExactBank(train, {svm}).evaluateExact(test);
    for (std::size_t i = 0; i < test_rows.size(); ++i) {
      const bool predicted = values(static_cast<Eigen::Index>(i), 0) > 0.0;
      correct += predicted == (is_positive[static_cast<std::size_t>(test_rows[i])] != 0);
      ++total;
    }
  }
  return total ? static_cast<double>(correct) / static_cast<double>(total) : 0.0;
}

GridSearchResult gridSearchSvm(const SampleMatrix& samples, std::span<const std::uint8_t> is_positive,
                               const GridSearchOptions& options,
                               const std::function<void(const GridCell&)>& on_cell) {
  assert(options.isValid());
  assert(static_cast<std::size_t>(samples.rows()) == is_positive.size());

  // Balanced subsample for the search (the winner is retrained on everything by the caller).
  std::vector<std::size_t> pos, neg;
  for (std::size_t i = 0; i < is_positive.size(); ++i) (is_positive[i] ? pos : neg).push_back(i);
  std::mt19937 rng(options.seed);
  const auto limit = [&](std::vector<std::size_t>& v) {
    if (options.max_per_class > 0 && v.size() > static_cast<std::size_t>(options.max_per_class)) {
      std::shuffle(v.begin(), v.end(), rng);
      v.resize(static_cast<std::size_t>(options.max_per_class));
      std::sort(v.begin(), v.end());
    }
  };
  limit(pos);
  limit(neg);
  std::vector<std::size_t> rows(pos);
  rows.insert(rows.end(), neg.begin(), neg.end());
  std::sort(rows.begin(), rows.end());
  SampleMatrix sub(static_cast<Eigen::Index>(rows.size()), samples.cols());
  std::vector<std::uint8_t> sub_y(rows.size());
  for (std::size_t i = 0; i < rows.size(); ++i) {
    sub.row(static_cast<Eigen::Index>(i)) = samples.row(static_cast<Eigen::Index>(rows[i]));
    sub_y[i] = is_positive[rows[i]];
  }
  const std::vector<int> fold_of = stratifiedFolds(sub_y, options.folds, options.seed);

  GridSearchResult result;
  const double inv_dims = 1.0 / std::max<Eigen::Index>(1, samples.cols());
  for (double c : options.C_values)
    for (double g : options.gamma_factors) result.cells.push_back(GridCell{SvmParams{c, g * inv_dims}, 0.0});

  std::atomic<std::size_t> next{0};
  std::mutex callback_mutex;
  auto worker = [&] {
    for (std::size_t i = next++; i < result.cells.size(); i = next++) {
      result.cells[i].cv_accuracy =
          crossValidationAccuracy(sub, sub_y, result.cells[i].params, fold_of, options.folds, options.train);
      if (on_cell) {
        std::lock_guard<std::mutex> lock(callback_mutex);
        on_cell(result.cells[i]);
      }
    }
  };
  const int threads = std::min<int>(options.threads, static_cast<int>(result.cells.size()));
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t) pool.emplace_back(worker);
  worker();
  for (auto& t : pool) t.join();

  // Cells are ordered by C then gamma, so a strict '>' keeps the smoother model on ties.
  result.best = result.cells.front().params;
  result.best_accuracy = -1.0;
  for (const auto& cell : result.cells) {
    if (cell.cv_accuracy > result.best_accuracy + 1e-12) {
      result.best = cell.params;
      result.best_accuracy = cell.cv_accuracy;
    }
  }
  return result;
}

}  // namespace semmap

#pragma once
// RBF support vector machines (Sec. 6.2): training with libsvm, (C, gamma) grid search with
// stratified k-fold cross-validation, and fast dense evaluation.
//
// Evaluation is the expensive part online (~20k points per frame, 10+ classifiers). libsvm walks
// sparse nodes one support vector at a time; here the decision functions of a classifier bank
// share one basis matrix Z (the union of their support vectors), so the squared distances
//     ||x - z||² = ||x||² + ||z||² - 2 x·z
// of a block of points to every basis vector come from one GEMM, and each function only adds
// exp(-gamma d²) · w over its own basis columns.
//
//  - Exact: basis = the support vectors, double precision; decision values equal libsvm's
//    svm_predict_values to ~1e-9 (tested at 1e-4).
//  - Fast: a reduced set of `reduced_basis_size` centres shared by all functions of the bank,
//    each function replaced by its orthogonal projection in feature space (RKHS) onto the span
//    of the centres' kernels; float GEMM and a vectorised float exp. The accuracy cost is
//    measured (tests, README), not assumed.
//
// Everything works in *scaled* feature space: FeatureScaling maps raw columns to [-1, 1] over
// the training range, as libsvm's svm-scale does (RBF distances need comparable ranges).
#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <vector>

namespace semmap {

/// Row-major float samples, one datum a row (already column-selected and scaled).
using SampleMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

/// Per-column affine map x' = (x - offset) · scale onto [-1, 1] over the fitted range.
/// Constant columns get scale 0 (they carry no information and must not blow up).
struct FeatureScaling {
  Eigen::VectorXf offset;
  Eigen::VectorXf scale;

  static FeatureScaling fit(const SampleMatrix& raw);
  int dims() const { return static_cast<int>(offset.size()); }
  /// Scales rows in place. Precondition: samples.cols() == dims().
  void apply(SampleMatrix& samples) const;
  bool isFinite() const;
};

struct SvmParams {
  double C = 1.0;      // soft-margin trade-off
  double gamma = 1.0;  // RBF width: K(x, z) = exp(-gamma ||x - z||²), scaled feature units⁻²
};

struct SvmTrainOptions {
  /// libsvm kernel cache [MB]; larger trains faster on big sets.
  double cache_size_mb = 256.0;
  /// libsvm stopping tolerance on the KKT conditions (libsvm default 1e-3).
  double tolerance = 1e-3;
  /// libsvm's shrinking heuristic (faster, same solution).
  bool shrinking = true;

  bool isValid(std::string* why = nullptr) const;
};

/// One trained binary RBF SVM as found by libsvm: f(x) = sum_i coef_i K(sv_i, x) + bias,
/// positive f ⇔ the positive class.
struct TrainedSvm {
  SvmParams params;
  double bias = 0.0;
  /// Rows of the training matrix that are support vectors, ascending.
  std::vector<std::uint32_t> sv_rows;
  /// alpha_i y_i of each support vector (y = +1 for the positive class).
  std::vector<double> coef;
};

/// Trains with libsvm C-SVC. Preconditions: samples.rows() == is_positive.size(), both
/// classes present, finite samples, options.isValid().
TrainedSvm trainRbfSvm(const SampleMatrix& samples, std::span<const std::uint8_t> is_positive,
                       const SvmParams& params, const SvmTrainOptions& options = {});

/// libsvm's own model, kept for verification and benchmarks: the same training as
/// trainRbfSvm, predictions through svm_predict_values (sparse nodes).
class LibsvmModel {
 public:
  LibsvmModel(const SampleMatrix& samples, std::span<const std::uint8_t> is_positive,
              const SvmParams& params, const SvmTrainOptions& options = {});
  ~LibsvmModel();
  LibsvmModel(const LibsvmModel&) = delete;
  LibsvmModel& operator=(const LibsvmModel&) = delete;
  /// Decision value oriented so that positive means the positive class.
  double decisionValue(const float* x, int dims) const;
  int numSupportVectors() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// A decision function over (a subset of) a shared basis:
///   f(x) = sum_j weight_j exp(-gamma ||x - basis[basis_index_j]||²) + bias.
struct RbfFunction {
  double gamma = 1.0;
  double bias = 0.0;
  std::vector<std::uint32_t> basis_index;  // ascending; empty = every basis row, in order
  Eigen::VectorXd weight;                  // one per used basis row
};

/// Several RBF decision functions on one basis (see file comment).
struct RbfBank {
  SampleMatrix basis;  // M × dims, scaled feature space
  std::vector<RbfFunction> functions;

  int dims() const { return static_cast<int>(basis.cols()); }
  /// N × functions.size() decision values in double precision (libsvm-identical).
  Eigen::MatrixXd evaluateExact(const SampleMatrix& samples) const;
  /// N × functions.size() decision values in float with float GEMM and float exp.
  Eigen::MatrixXf evaluateFast(const SampleMatrix& samples) const;
  /// Consistency of indices, sizes and finiteness; `why` names the first problem.
  bool isValid(std::string* why = nullptr) const;
};

/// Builds the exact bank of several SVMs trained on the same sample matrix: the basis is the
/// union of their support vectors (each stored once).
RbfBank makeExactBank(const SampleMatrix& samples, const std::vector<TrainedSvm>& svms);

struct ReducedSetOptions {
  /// Number of shared centres (0 = keep the exact bank). Cost per point and function is
  /// O(centres · dims) once plus O(centres) per function.
  int centres = 512;
  /// Lloyd iterations after k-means++ seeding on the support vectors.
  int kmeans_iterations = 5;
  /// Ridge added to the centre Gram matrix, relative to its mean diagonal (1), for a stable
  /// projection when centres nearly coincide.
  double ridge = 1e-6;
  std::uint32_t seed = 7;
  /// With samples (reduceBank's `fit_samples`): at most this many of them (evenly strided)
  /// fit the reduced weights and as many others judge the fit (0 = the RKHS projection only).
  int max_fit_samples = 6000;
  /// Ridge of the least-squares fit, relative to the mean diagonal of KᵀK.
  double fit_ridge = 1e-6;
  /// With samples: rounds of moving the centres themselves to lower the fit's squared error at
  /// the fit samples, after Burges' reduced-set method — each round one diagonal Gauss–Newton
  /// step with Levenberg–Marquardt damping, every trial judged with its own refitted weights
  /// (variable projection). The moved centres are kept only when they reproduce the exact values
  /// better at the judging samples. 0 = k-means centres only.
  int centre_iterations = 10;

  bool isValid(std::string* why = nullptr) const;
};

/// Fast approximation of `exact` (see file comment). When the exact basis has no more rows than
/// options.centres the exact bank is returned unchanged (with dense weights). Centres: weighted
/// k-means on the support vectors. Weights: without `fit_samples`, each function's orthogonal
/// projection in the RKHS onto the centres' span; with them (the expert's training samples,
/// scaled), also the least-squares fit of the exact decision values at every other sample — its
/// error is small where data lie rather than uniformly over the space — and each function keeps
/// the one closer to the exact decision values on the samples in between (models/README.md,
/// "Fast kernel vs exact").
RbfBank reduceBank(const RbfBank& exact, const ReducedSetOptions& options, const SampleMatrix* fit_samples = nullptr);

struct GridSearchOptions {
  std::vector<double> C_values{1.0, 8.0, 64.0};
  /// Gamma candidates as multiples of 1/dims (libsvm's default gamma is 1/dims).
  std::vector<double> gamma_factors{0.25, 1.0, 4.0};
  int folds = 5;
  /// At most this many data per class enter the cross-validation (0 = all). The chosen
  /// parameters are then retrained on all data by the caller.
  int max_per_class = 0;
  /// Worker threads for independent (C, gamma) cells.
  int threads = 2;
  std::uint32_t seed = 1;
  SvmTrainOptions train;

  bool isValid(std::string* why = nullptr) const;
};

struct GridCell {
  SvmParams params;
  double cv_accuracy = 0.0;  // mean fold accuracy
};

struct GridSearchResult {
  SvmParams best;
  double best_accuracy = 0.0;
  std::vector<GridCell> cells;  // every evaluated cell
};

/// Stratified k-fold split: fold index of every datum, each fold with the same class ratio.
std::vector<int> stratifiedFolds(std::span<const std::uint8_t> is_positive, int folds, std::uint32_t seed);

/// Cross-validated accuracy of one parameter pair.
double crossValidationAccuracy(const SampleMatrix& samples, std::span<const std::uint8_t> is_positive,
                               const SvmParams& params, const std::vector<int>& fold_of, int folds,
                               const SvmTrainOptions& options);

/// Grid search over (C, gamma) with k-fold cross-validation (Sec. 7.2: the pair with the highest
/// mean accuracy wins; ties go to the smaller C, then the smaller gamma, i.e. the smoother model).
/// `on_cell` (may be empty) is called after each evaluated cell, from worker threads.
GridSearchResult gridSearchSvm(const SampleMatrix& samples, std::span<const std::uint8_t> is_positive,
                               const GridSearchOptions& options,
                               const std::function<void(const GridCell&)>& on_cell = {});

}  // namespace semmap

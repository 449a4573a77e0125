#pragma once
// Everything needed to label: feature-set spec, Bayes ground thresholds (Sec. 6.1), one-vs-all
// RBF SVMs with Platt parameters per class (Sec. 6.2-6.3), class set and training provenance.
// One versioned file, (de)serialised through streams; the reader validates everything and
// throws semmap::Error (kCorrupt) on a corrupt or hostile file.
//
// NOTE for implementers: the public call surface below is what Labeller and the CLI use; the
// classifier internals (support vectors, dense kernels, geometry vs appearance experts) are
// private to model.cpp / svm.cpp and may grow.
#include <Eigen/Core>
#include <cstdint>
#include <iosfwd>
#include <memory>
#include <string>
#include <vector>

#include "pipeline/class_set.hpp"
#include "pipeline/features.hpp"

namespace semmap {

/// Bayes-optimal ground / non-ground thresholds: ground iff height < max_height_m and
/// normal_cos > min_normal_cos.
struct GroundSplit {
  float max_height_m = 0.3f;
  float min_normal_cos = 0.9f;
  /// Training misclassification rate (FP + FN) / N at these thresholds.
  float training_error = 0.0f;
  bool isGround(float height_m, float normal_cos) const {
    return height_m < max_height_m && normal_cos > min_normal_cos;
  }
};

struct ModelProvenance {
  std::string created_utc;   // ISO 8601
  std::string command;       // the command line that trained it
  std::string data_summary;  // sources and sample counts
  std::string semmap_version;
};

/// How to evaluate the SVM bank. Exact = the paper's method (every support vector, every
/// point); the others are measured speed/accuracy trade-offs documented in the README.
struct ClassifyOptions {
  enum class Kernel { kExact, kFast } kernel = Kernel::kFast;
};

class Model {
 public:
  Model();
  ~Model();
  Model(Model&&) noexcept;
  Model& operator=(Model&&) noexcept;
  Model(const Model&);
  Model& operator=(const Model&);

  static constexpr std::uint32_t kFormatVersion = 1;

  const ClassSet& classes() const;
  const FeatureSpec& features() const;
  const GroundSplit& ground() const;
  const ModelProvenance& provenance() const;

  /// Posteriors p(C_i | x) for every leaf class, N × classes().numLeaves(), rows summing to 1.
  /// `full` is N × feature_col::kFullDims. `has_appearance` false means the appearance
  /// columns are meaningless (scan without image): only geometry can speak.
  /// `is_ground[i]` is the Bayes split's decision; posteriors of the other branch are 0.
  Eigen::MatrixXf posteriors(const FeatureMatrix& full, bool has_appearance,
                             const std::vector<std::uint8_t>& is_ground,
                             const ClassifyOptions& options = {}) const;

  void write(std::ostream& out) const;
  /// Throws Error(kCorrupt, source_name, ...) for anything malformed, truncated or out of range.
  static Model read(std::istream& in, const std::string& source_name);

  struct Impl;
  Impl& impl() { return *impl_; }
  const Impl& impl() const { return *impl_; }

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace semmap

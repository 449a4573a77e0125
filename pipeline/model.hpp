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
#include <optional>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

#include "pipeline/class_set.hpp"
#include "pipeline/features.hpp"
#include "pipeline/platt.hpp"
#include "pipeline/svm.hpp"

namespace semmap {

/// Bayes-optimal ground / non-ground thresholds: ground iff height < max_height_m and
/// normal_cos > min_normal_cos.
struct GroundSplit {
  float max_height_m = 0.3f;
  float min_normal_cos = 0.9f;
  /// Training misclassification rate (FP + FN) / N at these thresholds.
  float training_error = 0.0f;
  /// Below this height a datum is ground whatever its normal (kerb faces, the road at the foot
  /// of a car); −∞, the default, is the paper's rule (GroundSplitOptions::low_band). ≤ max_height_m.
  float low_height_m = -std::numeric_limits<float>::infinity();
  bool isGround(float height_m, float normal_cos) const {
    return height_m < low_height_m || (height_m < max_height_m && normal_cos > min_normal_cos);
  }
};

/// The image segmentation of the segment vote (Sec. 6.4; SegmentationOptions' k and
/// min_size_px). The paper set it "empirically by inspection of segmentation performance on
/// the original training data"; `semmap train` chooses it on its training frames with images
/// (docs/training.md). Models of format ≤ 2 carry the former defaults.
struct VoteSegmentation {
  float k = 300.0f;
  std::uint32_t min_size_px = 50;
  /// Voted meta-class accuracy on the training frames that chose it; NaN = not tuned.
  float training_accuracy = std::numeric_limits<float>::quiet_NaN();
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

/// Which measurements a point carries. Scans without images give geometry only; labelled
/// images without scans (CamVid) give appearance only, and then the ground / non-ground branch
/// is decided by the appearance splitter instead of the Bayes thresholds.
enum class Evidence : std::uint8_t { kGeometryAndAppearance, kGeometryOnly, kAppearanceOnly };

// ---- the classifier bank inside a Model (docs/training.md) -----------------------------------
//
// A Model holds several *experts*, each a bank of calibrated one-vs-all RBF SVMs on its own
// columns of the feature record, for one branch of the ground split:
//   geometry   (geometric columns of the feature set; trained from scans),
//   appearance (image position, colour, texture columns; trained from images),
//   full       (every column; trained from frames with both, when they cover the classes),
//   splitter   (appearance, ground vs non-ground; decides the branch for image-only points).
// An expert's top-level targets are disjoint nodes of the ClassSet (a target may be an inner
// node such as `wall` when its data label that coarsely); an inner target may be refined by
// one-vs-all classifiers among its leaves. Posteriors of experts are combined as a product of
// likelihoods (posterior / the expert's training prior), renormalised. Within a coarse target
// the leaves' values are then scaled so that its most probable leaf carries the target's whole
// mass (rows renormalised): the arg-max leaf is the most probable target's most probable leaf,
// and a coarse target is not penalised for sharing its mass among several leaves.

enum class ExpertKind : std::uint8_t { kGeometry = 0, kAppearance = 1, kFull = 2, kSplitter = 3 };
enum class Branch : std::uint8_t { kGround = 0, kNonGround = 1, kAll = 2 };
const char* toString(ExpertKind kind);
const char* toString(Branch branch);

/// One calibrated one-vs-all SVM. Its decision function is the same-index function of the
/// expert's banks.
struct TargetClassifier {
  /// The node this classifier says "yes" to (a leaf or an inner node). For the splitter: the
  /// `ground` side (any ground node).
  ClassId target;
  /// For a refinement classifier: the inner top-level target whose leaves it separates.
  std::optional<ClassId> refines;
  PlattSigmoid platt;
  // provenance of training
  SvmParams params;
  double cv_accuracy = 0.0;      // best grid cell's cross-validated accuracy
  double calib_accuracy = 0.0;   // accuracy on the calibration hold-out
  std::uint32_t train_positives = 0, train_negatives = 0;
  std::uint32_t calib_positives = 0, calib_negatives = 0;
};

struct Expert {
  ExpertKind kind = ExpertKind::kGeometry;
  Branch branch = Branch::kGround;
  /// Columns of the full feature record, ascending.
  std::vector<int> columns;
  FeatureScaling scaling;
  std::vector<TargetClassifier> classifiers;
  /// Decision functions: exact (every support vector) and fast (reduced set), one per
  /// classifier, in classifier order. `fast` may be empty (no functions): exact is used.
  RbfBank exact;
  RbfBank fast;
  /// Exponent of this expert's top-level decision when it is combined with other experts (a
  /// logarithmic opinion pool, docs/training.md "Combination"): the likelihood of its target t,
  /// q(t)/π_t, is raised to it; a refinement's shares among t's leaves are not. 1 is the plain
  /// product of experts; below 1 tempers an expert confident beyond its reliability. Unused
  /// when the expert speaks alone. In (0, 4]; models of format ≤ 3 carry 1.
  float pooling_weight = 1.0f;
};

/// Everything a Model file holds.
struct ModelContents {
  ClassSet classes = ClassSet::defaultSet();
  FeatureSpec features;
  GroundSplit ground;
  VoteSegmentation segmentation;
  ModelProvenance provenance;
  std::vector<Expert> experts;
};

class Model {
 public:
  Model();
  ~Model();
  Model(Model&&) noexcept;
  Model& operator=(Model&&) noexcept;
  Model(const Model&);
  Model& operator=(const Model&);

  /// 2: GroundSplit::low_height_m; 3: VoteSegmentation; 4: Expert::pooling_weight. Older
  /// versions still read.
  static constexpr std::uint32_t kFormatVersion = 4;

  /// Builds a model from trained parts. Throws Error(kInvalidArgument, "model", ...) naming the
  /// first inconsistency (the same checks the file reader applies).
  static Model fromContents(ModelContents contents);
  const ModelContents& contents() const;

  const ClassSet& classes() const;
  const FeatureSpec& features() const;
  const GroundSplit& ground() const;
  const VoteSegmentation& segmentation() const;
  const ModelProvenance& provenance() const;

  /// Posteriors p(C_i | x) for every leaf class, N × classes().numLeaves(), rows summing to 1.
  /// `full` is N × feature_col::kFullDims. `has_appearance` false means the appearance
  /// columns are meaningless (scan without image): only geometry can speak.
  /// `is_ground[i]` is the Bayes split's decision; posteriors of the other branch are 0.
  Eigen::MatrixXf posteriors(const FeatureMatrix& full, bool has_appearance,
                             const std::vector<std::uint8_t>& is_ground,
                             const ClassifyOptions& options = {}) const;

  /// As above with explicit evidence. For kAppearanceOnly `is_ground` is ignored (may be
  /// empty) and the splitter expert chooses the branch softly: p(leaf) = p(branch) p(leaf |
  /// branch). Rows where no expert can speak get a uniform posterior over their branch.
  Eigen::MatrixXf posteriors(const FeatureMatrix& full, Evidence evidence, const std::vector<std::uint8_t>& is_ground,
                             const ClassifyOptions& options = {}) const;

  /// Number of support vectors (exact) and reduced-set centres (fast), summed over experts.
  std::size_t numSupportVectors() const;
  std::size_t numFastCentres() const;

  void write(std::ostream& out) const;
  /// Throws Error(kCorrupt, source_name, ...) for anything malformed, truncated or out of range.
  static Model read(std::istream& in, const std::string& source_name);

  struct Impl;
  Impl& impl() { return *impl_; }
  const Impl& impl() const { return *impl_; }

 private:
  std::unique_ptr<Impl> impl_;
};

/// File-format helpers, exposed for tests and tools that inspect model files.
namespace model_file {
/// The file starts with these 8 bytes.
inline constexpr char kMagic[8] = {'S', 'M', 'M', 'O', 'D', 'E', 'L', '\0'};
/// kMagic + u32 version + u64 payload size + u32 CRC32 of the payload.
inline constexpr std::size_t kHeaderSize = sizeof(kMagic) + 4 + 8 + 4;
/// The reader refuses payloads larger than this (a hostile size must not allocate).
inline constexpr std::uint64_t kMaxPayloadBytes = 256ull << 20;
}  // namespace model_file

}  // namespace semmap

#pragma once
// Training a Model from real data of three kinds (docs/training.md):
//   (a) frames with point labels and an image (sim:street, KITTI object, a user's recordings),
//   (b) labelled images without scans (CamVid, KITTI seq 15): sampled pixels become points,
//   (c) labelled scans without images (SemanticKITTI).
// Samples go into class-balanced reservoirs; trainModel() then fits the Bayes ground split and
// the experts of model.hpp: geometry from (a)+(c), appearance from (a)+(b), full from (a) when
// it covers the classes, and the appearance ground/non-ground splitter. Every classifier is a
// one-vs-all RBF SVM whose (C, gamma) come from a five-fold cross-validated grid search on
// balanced data, retrained on all its training data and Platt-calibrated on a disjoint
// balanced hold-out.
//
// Pure: frames come in from the caller (the CLI opens the sources), progress goes out through a
// callback.
#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <map>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "pipeline/splitmix64.hpp"
#include "pipeline/frame.hpp"
#include "pipeline/ground_split.hpp"
#include "pipeline/labeller_options.hpp"
#include "pipeline/model.hpp"
#include "pipeline/svm.hpp"

namespace semmap {

enum class SampleKind : std::uint8_t {
  kFrame = 0,      // (a) geometry and appearance
  kImageOnly = 1,  // (b) appearance only
  kScanOnly = 2,   // (c) geometry only
};
const char* toString(SampleKind kind);

// ---- turning frames into labelled feature rows -----------------------------------------------

struct PixelSampleOptions {
  /// Labelled pixels are taken on a grid with this spacing [px] ...
  int stride_px = 4;
  /// ... skipping pixels within this distance of a label boundary [px]: hand labels are
  /// imprecise at edges (KITTI seq 15's are offset by ~8 px) and a 15×15 window there mixes
  /// classes.
  int boundary_margin_px = 4;
  /// At most this many pixels per label per image (random subset).
  int max_per_label = 3000;

  bool isValid(std::string* why = nullptr) const;
};

struct SampleExtractionOptions {
  /// Plane segmentation, projection and appearance as the Labeller uses them (defaults of
  /// LabellerOptions); appearance.focal_px is taken from each frame's camera.
  PlaneOptions planes;
  ProjectionOptions projection;
  AppearanceOptions appearance;
  PixelSampleOptions pixels;
  /// At most this many labelled points per label per frame enter the training set (random);
  /// geometry is still computed on the whole scan.
  int max_points_per_label = 10000;
  /// At most this many labelled points per frame, drawn uniformly (so with the scene's natural
  /// class frequencies, as the paper's ~201,000 unbalanced data), train the ground split.
  int max_ground_points = 20000;
  std::uint32_t seed = 1;

  /// Options matching a Labeller configured with `labeller` and a model of `features`.
  static SampleExtractionOptions fromLabeller(const LabellerOptions& labeller, const FeatureSpec& features);
  bool isValid(std::string* why = nullptr) const;
};

/// Labelled feature rows of one kind (full records, feature_col layout).
struct LabelledRows {
  SampleKind kind = SampleKind::kFrame;
  FeatureMatrix full;           // N × kFullDims
  std::vector<ClassId> labels;  // N labels, never kIgnored
};

/// (height, normal_cos, is_ground) of labelled points, for the ground split.
struct GroundSamples {
  std::vector<float> height_m, normal_cos;
  std::vector<std::uint8_t> is_ground;
  std::size_t size() const { return height_m.size(); }
};

struct FrameTrainingData {
  std::vector<LabelledRows> rows;
  GroundSamples ground;
};

/// Feature rows of one frame: (a) for points that project into the image, (c) for the other
/// labelled points (and for every point when there is no image), (b) for sampled pixels of an
/// image without scan; plus a uniform sample of its labelled points for the ground split. A scan
/// with pixel labels but no point labels takes each point's label from its pixel. Unlabelled
/// frames give nothing. Throws Error(kInvalidArgument) naming the frame for labels that do not
/// match the frame (count, size, unknown class id).
FrameTrainingData extractTrainingData(const Frame& frame, const SampleExtractionOptions& options);
/// The feature rows of extractTrainingData, without the ground samples.
std::vector<LabelledRows> extractTrainingRows(const Frame& frame, const SampleExtractionOptions& options);

/// Pixels of `pixel_labels` (CV_8UC1 ClassIds, 255 = ignored) chosen by `options`, with their
/// labels. Deterministic for a seed.
void samplePixels(const cv::Mat& pixel_labels, const PixelSampleOptions& options, std::uint32_t seed,
                  std::vector<Eigen::Vector2f>* uv_px, std::vector<ClassId>* labels);

/// A data argument of `semmap train` / `semmap eval`: "PATH" (every frame) or "PATH@RANGES" with
/// RANGES = "A:B[,C:D...]", 0-based half-open frame ranges ("camvid@0:3,4:7" holds out frames
/// 3 and 7+). A suffix that does not parse as ranges is part of the path.
struct DataSelection {
  std::string path;
  std::vector<std::pair<std::size_t, std::size_t>> ranges;  // empty = all frames

  static DataSelection parse(const std::string& argument);
  /// Selected frame positions of a source with `num_frames` frames (ranges clipped), ascending.
  std::vector<std::size_t> frames(std::size_t num_frames) const;
};

// ---- the training set ------------------------------------------------------------------------

struct TrainingSetOptions {
  /// Reservoir size per (kind, label, supplementary) [samples]. per_class + calib_per_class of
  /// trainModel is enough; more only costs memory.
  int reservoir_per_class = 10000;
  /// Reservoir of (height, normal_cos, is_ground) for the ground split (unbalanced, like the
  /// paper's ~201,000 data).
  int ground_reservoir = 300000;
  std::uint32_t seed = 1;
};

/// Class-balanced reservoirs of labelled rows. Supplementary rows (synthetic data filling gaps)
/// are kept apart: trainModel uses them only for classes that no regular row of the same
/// expert labels, and never for the full expert.
class TrainingSet {
 public:
  explicit TrainingSet(const ClassSet& classes, const TrainingSetOptions& options = {});

  /// Adds rows (labels must be nodes of the class set; kIgnored rows are skipped).
  void add(const LabelledRows& rows, bool supplementary = false);
  void addGround(const GroundSamples& ground, bool supplementary = false);
  /// Both of the above.
  void add(const FrameTrainingData& frame, bool supplementary = false);

  struct Key {
    SampleKind kind;
    ClassId label;
    bool supplementary;
    auto operator<=>(const Key&) const = default;
  };
  struct Reservoir {
    std::vector<float> values;  // kept rows × kFullDims, row-major (≤ reservoir_per_class rows)
    std::size_t seen = 0;       // rows offered in total
    std::size_t count() const { return values.size() / feature_col::kFullDims; }
    const float* row(std::size_t i) const { return values.data() + i * feature_col::kFullDims; }
  };
  const std::map<Key, Reservoir>& reservoirs() const { return reservoirs_; }
  const ClassSet& classes() const { return classes_; }

  /// Ground-split data: the regular samples, or the supplementary ones when there are no
  /// regular samples. (When no ground samples were added at all, trainModel fits the split on
  /// the reservoir rows that have geometry.)
  struct GroundData : GroundSamples {
    std::size_t seen = 0;
  };
  const GroundData& groundData() const;

  /// "kind label seen→kept" lines for the provenance.
  std::string summary() const;

 private:
  ClassSet classes_;
  TrainingSetOptions options_;
  std::map<Key, Reservoir> reservoirs_;
  GroundData ground_[2];  // regular, supplementary
  SplitMix64 rng_;
  std::uint64_t nextRandom();
};

// ---- training --------------------------------------------------------------------------------

enum class GridPreset { kQuick, kPaper };

struct TrainingOptions {
  FeatureSpec features;
  /// Training data per class and classifier (positives; as many negatives). Paper: 8,000.
  int per_class = 8000;
  /// Calibration hold-out per class (positives; as many negatives). Paper: 2,000.
  int calib_per_class = 2000;
  /// A label with fewer samples than this in an expert's data is not a target of that expert.
  int min_samples = 100;
  /// quick: C ∈ {2, 16, 128}, gamma ∈ {½, 2, 8}/dims, CV on ≤ 1,000 per class.
  /// paper: C ∈ 2^{-1,1,…,11}, gamma ∈ 2^{-5,-3,…,3}/dims, CV on all training data.
  GridPreset grid = GridPreset::kQuick;
  int folds = 5;
  GroundSplitOptions ground;
  SvmTrainOptions svm;
  ReducedSetOptions fast;
  /// Refinement classifiers whose cross-validated accuracy is below this are dropped: a
  /// classifier at chance (e.g. geometry telling brick from stone) only adds noise.
  double min_refinement_accuracy = 0.6;
  /// Train the full expert when the (a) data cover every class the other experts cover.
  bool full_expert = true;
  /// Give the appearance splitter (ground vs non-ground from the image) the texture descriptor
  /// too. Off: colour and image position only — with the descriptor's 32 dimensions its
  /// held-out ground / non-ground error rose on CamVid (models/README.md), while the class
  /// experts gain from them.
  bool splitter_texture = false;
  /// The domain mix: in an expert that takes `--supplement` rows at all, every target with
  /// regular rows holds supplementary rows (of its own label or of leaves under it) up to this
  /// share of its rows, and a target without regular rows all of its own; refinements keep all
  /// their rows. So looking synthetic is no evidence for the synthetic-only classes (grass in the
  /// appearance expert) or for walls. 0 = no supplementary rows in a target that has regular
  /// ones (docs/training.md, "The domain mix").
  double supplement_mix = 0.15;
  /// Classifiers trained concurrently.
  int threads = 2;
  std::uint32_t seed = 1;
  ModelProvenance provenance;

  GridSearchOptions gridOptions() const;
  bool isValid(std::string* why = nullptr) const;
};

struct TrainingProgress {
  std::string stage;           // "ground split", "appearance/ground: tarmac", "reduced set appearance/ground", ...
  std::size_t done = 0, total = 0;  // classifiers; for "reduced set ..." stages, experts
};

/// What was trained, for the CLI's report and the provenance.
struct TrainingReport {
  GroundSplitFit ground;
  struct ClassifierLine {
    ExpertKind expert;
    Branch branch;
    std::string target;  // "tarmac", "wall/brick_wall" for a refinement
    TargetClassifier classifier;
    std::size_t support_vectors = 0;
  };
  std::vector<ClassifierLine> classifiers;
  std::vector<std::string> notes;  // experts skipped and why, dropped classifiers
};

/// Trains a model. Throws Error(kInvalidArgument, "training data", ...) when nothing at all
/// can be trained (no expert has two classes with min_samples each).
Model trainModel(const TrainingSet& data, const TrainingOptions& options,
                 const std::function<void(const TrainingProgress&)>& progress = {}, TrainingReport* report = nullptr);

}  // namespace semmap

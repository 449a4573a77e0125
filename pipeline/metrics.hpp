#pragma once
// Evaluation measures of the paper's Sec. 7 on labelled data:
//  - per-class precision / recall / support, point-wise and voted (Tables 6, 7), for the leaf
//    classes and for the meta classes of ClassSet::metaViewIndex;
//  - confusion matrices normalised by rows (diagonal = precision) and by columns (diagonal =
//    recall) (Figs. 12, 14);
//  - per-class ROC curves by threshold averaging over five folds and AUC mean ± standard error
//    (Table 5, Fig. 11; Fawcett 2006);
//  - the ground / non-ground misclassification rate; per-stage timing mean and max (Table 8).
//
// Ground truth may name an inner node (SemanticKITTI's `building` is `wall`): a prediction is
// correct when ClassSet::covers(truth, prediction). Such truth gets its own confusion column
// and score line when its leaves span several classes of the view.
#include <Eigen/Core>
#include <cstdint>
#include <limits>
#include <span>
#include <string>
#include <vector>

#include "pipeline/class_set.hpp"
#include "pipeline/labelled_scan.hpp"

namespace semmap {

/// Counts of (truth node, predicted leaf) pairs.
class ConfusionTally {
 public:
  explicit ConfusionTally(const ClassSet& classes);
  /// Ignored truth is skipped. Precondition: `predicted` is a leaf, `truth` a node (or kIgnored).
  void add(ClassId truth, ClassId predicted, double count = 1.0);
  /// numLeaves() × size(): counts(predicted leaf, truth node).
  const Eigen::MatrixXd& counts() const { return counts_; }
  double total() const { return counts_.sum(); }
  const ClassSet& classes() const { return classes_; }

 private:
  ClassSet classes_;
  Eigen::MatrixXd counts_;
};

enum class ClassView { kLeaves, kMeta };

struct ClassScore {
  std::string name;
  double precision = std::numeric_limits<double>::quiet_NaN();  // NaN: nothing predicted
  double recall = std::numeric_limits<double>::quiet_NaN();     // NaN: no ground truth
  double support = 0;    // ground-truth points of the class
  double predicted = 0;  // points predicted as the class
  bool coarse = false;   // a ground-truth node spanning several classes of the view
};

struct ViewReport {
  /// Classes of the view (confusion rows) and the truth columns: the same classes followed by
  /// coarse truth nodes.
  std::vector<std::string> classes, truth_columns;
  /// counts(predicted class, truth column).
  Eigen::MatrixXd confusion;
  /// One line per class, then one per coarse truth node present.
  std::vector<ClassScore> scores;

  /// Rows normalised to sum 1 (diagonal = precision); zero rows stay zero.
  Eigen::MatrixXd byRows() const;
  /// Columns normalised to sum 1 (diagonal = recall).
  Eigen::MatrixXd byColumns() const;
  const ClassScore* find(const std::string& name) const;
  /// Correct predictions / scored points (a prediction is correct when its class covers the
  /// truth); NaN without points.
  double accuracy() const;
};

ViewReport scoreView(const ConfusionTally& tally, ClassView view);

struct RocCurve {
  /// The threshold-averaged curve: mean FPR and TPR over folds at each threshold, from the
  /// strictest threshold (0, 0) to the most lenient (1, 1).
  std::vector<double> thresholds, fpr, tpr, tpr_stderr;
  std::vector<double> fold_auc;
  double auc_mean = std::numeric_limits<double>::quiet_NaN();
  double auc_stderr = std::numeric_limits<double>::quiet_NaN();
  std::size_t positives = 0, negatives = 0;
};

/// Area under the ROC of `score` for `positive` (Mann-Whitney U with ties counted half);
/// NaN without both classes.
double areaUnderRoc(std::span<const float> score, std::span<const std::uint8_t> positive);

/// ROC by threshold averaging (Fawcett 2006, Alg. 5) over `folds` stratified random folds with
/// `num_thresholds` thresholds at quantiles of all scores. Folds without both classes are left out.
RocCurve thresholdAveragedRoc(std::span<const float> score, std::span<const std::uint8_t> positive, int folds,
                              std::uint32_t seed, int num_thresholds = 101);

struct TimingStat {
  std::string stage;
  double mean_ms = 0, max_ms = 0;
  std::size_t frames = 0;
};

struct EvaluationOptions {
  int folds = 5;
  /// At most this many scored points are kept for the ROC curves (uniform reservoir).
  int roc_reservoir = 200000;
  int roc_thresholds = 101;
  std::uint32_t seed = 1;
};

struct EvaluationReport {
  std::size_t frames = 0;
  double points = 0;  // scored (non-ignored) points
  double ground_error = std::numeric_limits<double>::quiet_NaN();  // point-wise branch mistakes / points
  /// The same for the voted labels (what the map stores): a segment's vote can move points
  /// across the ground / non-ground boundary.
  double voted_ground_error = std::numeric_limits<double>::quiet_NaN();
  /// voted_ground_error in its two directions, each / all scored points (they sum to it):
  /// ground truth labelled non-ground, and non-ground truth labelled ground (Sec. 7.1's FN and
  /// FP with ground as the positive class).
  double voted_ground_as_non_ground = std::numeric_limits<double>::quiet_NaN();
  double voted_non_ground_as_ground = std::numeric_limits<double>::quiet_NaN();
  ViewReport pointwise_leaves, voted_leaves, pointwise_meta, voted_meta;
  /// One curve per leaf with positives and negatives, then per coarse truth node present
  /// (its score is the summed posterior of its leaves).
  std::vector<std::pair<std::string, RocCurve>> roc;
  /// Per stage, in first-seen order, then "total".
  std::vector<TimingStat> timing;
};

/// Accumulates frames. Not thread-safe.
class Evaluation {
 public:
  explicit Evaluation(const ClassSet& classes, const EvaluationOptions& options = {});

  /// One frame: truth per point (kIgnored = not scored), the point-wise posterior (N × leaves)
  /// and the voted class per point (after the segment vote; equal to the point-wise arg-max
  /// where there was no vote). Throws Error(kInvalidArgument) on size mismatches.
  void addFrame(const std::vector<ClassId>& truth, const Eigen::MatrixXf& posterior, const std::vector<ClassId>& voted,
                const StageTimings& timings);

  EvaluationReport report() const;

 private:
  ClassSet classes_;
  EvaluationOptions options_;
  ConfusionTally pointwise_, voted_;
  std::size_t frames_ = 0;
  double ground_wrong_ = 0, voted_ground_wrong_ = 0, ground_total_ = 0;
  double voted_ground_as_non_ground_ = 0, voted_non_ground_as_ground_ = 0;
  // ROC reservoir: truth and posterior rows.
  std::vector<ClassId> roc_truth_;
  std::vector<float> roc_posterior_;
  std::size_t roc_seen_ = 0;
  std::uint64_t rng_state_;
  std::vector<std::string> stage_order_;
  std::vector<std::vector<double>> stage_ms_;
  std::vector<double> total_ms_;
};

}  // namespace semmap

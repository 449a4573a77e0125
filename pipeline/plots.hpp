#pragma once
// Pictures of evaluation results as 8-bit BGR cv::Mat (the CLI writes them as PNG):
// confusion matrices (Figs. 12, 14), ROC curves (Fig. 11), the ground-split error surface
// (Fig. 10, right). Drawing only; no files.
#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <string>
#include <utility>
#include <vector>

#include "pipeline/class_set.hpp"
#include "pipeline/ground_split.hpp"
#include "pipeline/metrics.hpp"

namespace semmap {

/// Heat map of a normalised confusion matrix (values in [0, 1]), rows = predicted class,
/// columns = truth, each cell labelled with its value in percent.
cv::Mat plotConfusionMatrix(const Eigen::MatrixXd& normalised, const std::vector<std::string>& row_names,
                            const std::vector<std::string>& column_names, const std::string& title);

/// Mean ROC curves (FPR on x, TPR on y) with the chance diagonal and a legend with AUC mean ±
/// standard error. Curve colours come from `classes` where a name matches, grey otherwise.
cv::Mat plotRocCurves(const std::vector<std::pair<std::string, RocCurve>>& curves, const ClassSet& classes,
                      const std::string& title);

/// Precision and recall per class from a leave-one-place-out evaluation: for each class a bar
/// of the pooled value and a dot per place left out (NaN values are not drawn), in two panels
/// (precision above, recall below), bars in the class colours of `classes` where a name matches.
struct PlaceScores {
  std::string name;
  double pooled_precision = 0.0, pooled_recall = 0.0;
  std::vector<double> precision, recall;  // one per place
};
cv::Mat plotPlaceScores(const std::vector<PlaceScores>& rows, const ClassSet& classes, const std::string& title);

/// A reliability diagram: for confidence bins, the fraction of items that were right (bars, width
/// = the bin) against the diagonal, and the fraction right among all items at or above each bin's
/// lower edge (line: "of voxels reported at confidence ≥ p, this share is right").
struct ReliabilityBin {
  double lo = 0.0, hi = 0.0;  // confidence range [lo, hi)
  std::size_t count = 0;
  double right = 0.0;          // fraction right in the bin; NaN when empty
  double right_at_or_above = 0.0;  // fraction right of every item with confidence ≥ lo; NaN when none
};
cv::Mat plotReliability(const std::vector<ReliabilityBin>& bins, const std::string& title);

/// One bar per entry (value in [0, 1]) in the class colour of its name where `classes` has it,
/// with a tick at its target where targets[i] is finite.
cv::Mat plotBars(const std::vector<std::pair<std::string, double>>& bars, const std::vector<double>& targets, const ClassSet& classes,
                 const std::string& title, const std::string& axis);

/// p(error) over the threshold grid of a ground-split fit, with the chosen thresholds marked.
cv::Mat plotGroundSplitError(const GroundSplitFit& fit);

}  // namespace semmap

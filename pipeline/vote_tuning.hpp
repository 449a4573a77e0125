#pragma once
// The image segmentation of the segment vote (Sec. 6.4), chosen on training data. The paper:
// "the image segmentation parameters were determined empirically by inspection of segmentation
// performance on the original training data" (Sec. 7.4). VoteTuner labels each training frame
// that has an image and labels with a trained model once per candidate (FH's k × minimum
// segment size) and keeps, among the candidates whose voted meta-class accuracy over all scored
// points is within `tolerance` of the best, the coarsest (largest k, then largest minimum
// size): fewer segments mean fewer classified points when the Labeller classifies a sample per
// segment, and differences that small are noise on a dozen frames. docs/training.md ("Vote
// segmentation") gives the grid and what it chose.
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "pipeline/frame.hpp"
#include "pipeline/labeller_options.hpp"
#include "pipeline/metrics.hpp"
#include "pipeline/model.hpp"
#include "pipeline/training.hpp"

namespace semmap {

struct VoteTuningOptions {
  std::vector<float> k = {25, 50, 100, 200, 300};
  std::vector<int> min_size_px = {20, 50};
  /// Accuracy (fraction) a coarser candidate may lose against the best and still be chosen.
  double tolerance = 0.005;
  /// Pixels scored on labelled images without scans (as `semmap eval`: every labelled pixel on
  /// a 4 px grid, boundaries included).
  PixelSampleOptions pixels{4, 0, 1 << 30};
  std::uint32_t seed = 1;

  bool isValid(std::string* why = nullptr) const;
};

struct VoteTuningCandidate {
  float k = 0;
  int min_size_px = 0;
  double voted_accuracy = 0;  // meta view, NaN without points
};

class VoteTuner {
 public:
  /// `base` supplies everything but the segmentation's k and min_size_px.
  /// Throws Error(kInvalidArgument) when options or base are invalid or model is null.
  VoteTuner(std::shared_ptr<const Model> model, const LabellerOptions& base, const VoteTuningOptions& options = {});

  /// Scores one frame under every candidate; frames without an image or without labels are
  /// skipped (returns false).
  bool add(const Frame& frame, std::size_t frame_index);

  std::size_t frames() const { return frames_; }
  double points() const { return pointwise_.total(); }
  /// Point-wise meta-class accuracy; NaN without points. (Laser frames classified by sample,
  /// LabellerOptions::max_classified_per_segment, count the first candidate's labels: there an
  /// unclassified point carries its vote group's mean posterior.)
  double pointwiseAccuracy() const;
  /// Every candidate, k ascending (outer), min size ascending (inner).
  std::vector<VoteTuningCandidate> candidates() const;
  /// The coarsest candidate within `tolerance` of the highest voted accuracy, as the model's
  /// VoteSegmentation; the default VoteSegmentation (untuned) when no frame was added.
  VoteSegmentation best() const;

 private:
  std::shared_ptr<const Model> model_;
  LabellerOptions base_;
  VoteTuningOptions options_;
  std::vector<VoteTuningCandidate> grid_;
  std::vector<ConfusionTally> voted_;
  ConfusionTally pointwise_;
  std::size_t frames_ = 0;
};

}  // namespace semmap

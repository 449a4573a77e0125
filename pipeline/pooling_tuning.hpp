#pragma once
// The weight of the appearance experts in the product of experts, chosen on held-out frames.
//
// For a point with a scan and an image (and no full expert), the geometry and appearance
// experts' likelihoods multiply (docs/training.md, "Combination"). The plain product assumes the
// two feature groups independent given the class and each expert calibrated; a Platt sigmoid
// fitted where colour separates the classes well is confident beyond its reliability elsewhere
// (a green car "is" foliage to the appearance expert while geometry sees a car). A logarithmic
// opinion pool tempers it: the appearance expert's target likelihood q_A(t)/π_A(t) is raised to
// w (Expert::pooling_weight; its refinement's shares within t are not). PoolingTuner labels
// frames that have a scan, an image and labels once per candidate w (the appearance experts of
// both branches take it) and scores the point-wise meta classes separately for points whose
// truth is ground and non-ground (the Bayes split decides a scan point's branch, so the two
// choices are independent) by their macro-averaged F1 — every class alike, as the paper's tables
// weigh them, so that a rare class's precision beside a common one counts. Per branch it keeps
// the candidate nearest 1 (the plain product) among those within `tolerance` of the best; a
// branch where the model does not combine experts, or without scored points, keeps 1. The frames
// must not be training frames: an expert is sure of its own training rows. `semmap train
// --pooling-data` (docs/training.md, "The appearance weight") runs it.
#include <array>
#include <cstddef>
#include <memory>
#include <string>
#include <vector>

#include "pipeline/frame.hpp"
#include "pipeline/labeller.hpp"
#include "pipeline/labeller_options.hpp"
#include "pipeline/metrics.hpp"
#include "pipeline/model.hpp"

namespace semmap {

struct PoolingTuningOptions {
  /// Candidate exponents w of the appearance experts' target likelihoods, each in (0, 4]: below
  /// 1 tempers appearance against geometry, above 1 trusts it more.
  std::vector<float> weights = {1.0f, 1.4f, 0.7f, 2.0f, 0.5f, 0.35f, 0.25f};
  /// Macro F1 a candidate further from 1 must gain over one nearer 1 to be chosen.
  double tolerance = 0.002;

  bool isValid(std::string* why = nullptr) const;
};

struct PoolingCandidate {
  float weight = 1.0f;
  /// Macro-averaged F1 of the point-wise meta classes over the points whose truth is ground /
  /// non-ground (index Branch::kGround, Branch::kNonGround); NaN without points.
  std::array<double, 2> macro_f1{};
};

/// True when the model combines a geometry and an appearance expert for points with both kinds
/// of evidence in `branch` (both present, no full expert).
bool combinesExperts(const Model& model, Branch branch);

/// `model` with the appearance experts' pooling weights set per branch (index as above).
Model withAppearanceWeights(const Model& model, const std::array<float, 2>& weights);

class PoolingTuner {
 public:
  /// `base` supplies the projection, kernel and the rest; the tuner labels every point
  /// (no per-segment sample) without the vote. Throws Error(kInvalidArgument) when options or
  /// base are invalid or model is null.
  PoolingTuner(std::shared_ptr<const Model> model, const LabellerOptions& base, const PoolingTuningOptions& options = {});

  /// Scores one frame under every candidate; frames without a scan, an image or labels are
  /// skipped (returns false).
  bool add(const Frame& frame);

  std::size_t frames() const { return frames_; }
  /// Scored points with ground / non-ground truth.
  std::array<double, 2> points() const;
  /// Every candidate, nearest to 1 first (|log w| ascending).
  std::vector<PoolingCandidate> candidates() const;
  /// The chosen weight per branch (see file comment).
  std::array<float, 2> best() const;

 private:
  std::shared_ptr<const Model> model_;
  LabellerOptions base_;
  PoolingTuningOptions options_;
  std::vector<std::unique_ptr<const Labeller>> labellers_;  // one per candidate weight
  std::vector<ConfusionTally> tallies_;  // [candidate * 2 + branch]
  std::size_t frames_ = 0;
};

}  // namespace semmap

// Choice of the vote's image segmentation on training data (vote_tuning.hpp).
#include "pipeline/vote_tuning.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "pipeline/error.hpp"
#include "pipeline/frame_scoring.hpp"
#include "pipeline/labeller.hpp"
#include "pipeline/vote.hpp"

namespace semmap {

bool VoteTuningOptions::isValid(std::string* why) const {
  std::string local;
  std::string& w = why ? *why : local;
  if (k.empty() || min_size_px.empty()) return (w = "vote tuning grid is empty", false);
  for (float v : k)
    if (!(v > 0 && v <= 1e6f)) return (w = "vote tuning k must be in (0, 1e6]", false);
  for (int v : min_size_px)
    if (v < 1 || v > 1000000) return (w = "vote tuning min_size_px must be in [1, 1e6]", false);
  if (!(tolerance >= 0 && tolerance < 1)) return (w = "vote tuning tolerance must be in [0, 1)", false);
  if (!pixels.isValid(&w)) return (w = "vote tuning pixels: " + w, false);
  return true;
}

VoteTuner::VoteTuner(std::shared_ptr<const Model> model, const LabellerOptions& base, const VoteTuningOptions& options)
    : model_(std::move(model)), base_(base), options_(options), pointwise_(model_ ? model_->classes() : ClassSet::defaultSet()) {
  if (!model_) throw Error(ErrorKind::kInvalidArgument, "vote tuning", "no model");
  std::string why;
  if (!options_.isValid(&why)) throw Error(ErrorKind::kInvalidArgument, "vote tuning", why);
  if (!base_.isValid(&why)) throw Error(ErrorKind::kInvalidArgument, "vote tuning", "labeller options: " + why);
  base_.vote = true;
  base_.segmentation_from_model = false;
  std::sort(options_.k.begin(), options_.k.end());
  std::sort(options_.min_size_px.begin(), options_.min_size_px.end());
  for (float k : options_.k)
    for (int m : options_.min_size_px) {
      grid_.push_back({k, m, std::numeric_limits<double>::quiet_NaN()});
      voted_.emplace_back(model_->classes());
    }
}

bool VoteTuner::add(const Frame& frame, std::size_t frame_index) {
  const bool labelled = !frame.point_labels.empty() || !frame.pixel_labels.empty();
  if (!frame.hasImage() || !labelled) return false;
  auto tally = [](ConfusionTally& t, const std::vector<ClassId>& truth, const std::vector<ClassId>& predicted) {
    for (std::size_t i = 0; i < truth.size(); ++i)
      if (!truth[i].isIgnored()) t.add(truth[i], predicted[i]);
  };
  auto options_for = [&](std::size_t c) {
    LabellerOptions o = base_;
    o.segmentation.k = grid_[c].k;
    o.segmentation.min_size_px = grid_[c].min_size_px;
    return o;
  };
  if (frame.hasScan()) {
    for (std::size_t c = 0; c < grid_.size(); ++c) {
      const Labeller labeller(model_, options_for(c));
      const ScoredFrame s = scoreScan(frame, labeller);
      tally(voted_[c], s.truth, s.voted);
      // The point-wise labels do not depend on the segmentation: count them once.
      if (c == 0) {
        const std::vector<int> pw = argmaxRows(s.posterior);
        std::vector<ClassId> pointwise(pw.size());
        for (std::size_t i = 0; i < pw.size(); ++i) pointwise[i] = ClassId(static_cast<std::uint8_t>(pw[i]));
        tally(pointwise_, s.truth, pointwise);
      }
    }
  } else {
    ScoredImage s = scoreImagePointwise(frame, *model_, base_, options_.pixels, options_.seed + static_cast<std::uint32_t>(frame_index));
    tally(pointwise_, s.truth, s.voted);
    for (std::size_t c = 0; c < grid_.size(); ++c) {
      voteImage(frame, options_for(c).segmentation, s);
      tally(voted_[c], s.truth, s.voted);
    }
  }
  ++frames_;
  return true;
}

double VoteTuner::pointwiseAccuracy() const { return scoreView(pointwise_, ClassView::kMeta).accuracy(); }

std::vector<VoteTuningCandidate> VoteTuner::candidates() const {
  std::vector<VoteTuningCandidate> out = grid_;
  for (std::size_t c = 0; c < out.size(); ++c) out[c].voted_accuracy = scoreView(voted_[c], ClassView::kMeta).accuracy();
  return out;
}

VoteSegmentation VoteTuner::best() const {
  VoteSegmentation best;
  if (frames_ == 0 || points() <= 0) return best;
  const std::vector<VoteTuningCandidate> all = candidates();
  double top = -1;
  for (const auto& c : all)
    if (c.voted_accuracy > top) top = c.voted_accuracy;
  for (const auto& c : all) {  // ascending: the last one within tolerance is the coarsest
    if (!(c.voted_accuracy >= top - options_.tolerance)) continue;
    best.k = c.k;
    best.min_size_px = static_cast<std::uint32_t>(c.min_size_px);
    best.training_accuracy = static_cast<float>(c.voted_accuracy);
  }
  return best;
}

}  // namespace semmap

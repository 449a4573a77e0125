// Choice of the appearance experts' weight in the product of experts (pooling_tuning.hpp).
#include "pipeline/pooling_tuning.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "pipeline/error.hpp"
#include "pipeline/frame_scoring.hpp"
#include "pipeline/vote.hpp"

namespace semmap {

namespace {

constexpr std::size_t kBranches = 2;  // Branch::kGround, Branch::kNonGround

bool hasExpert(const Model& model, ExpertKind kind, Branch branch) {
  const auto& experts = model.contents().experts;
  return std::any_of(experts.begin(), experts.end(), [&](const Expert& e) { return e.kind == kind && e.branch == branch; });
}

/// Mean over the classes with ground truth of 2PR / (P + R) (0 where nothing was predicted):
/// every class counts alike, so a rare class's precision (foliage beside many cars) weighs as
/// much as the road's. NaN without points.
double macroF1(const ConfusionTally& tally) {
  if (tally.total() <= 0) return std::numeric_limits<double>::quiet_NaN();
  const ViewReport view = scoreView(tally, ClassView::kMeta);
  double sum = 0;
  int n = 0;
  for (const ClassScore& c : view.scores) {
    if (!(c.support > 0)) continue;
    const double p = std::isnan(c.precision) ? 0.0 : c.precision, r = c.recall;
    sum += p + r > 0 ? 2 * p * r / (p + r) : 0.0;
    ++n;
  }
  return n ? sum / n : std::numeric_limits<double>::quiet_NaN();
}

}  // namespace

bool PoolingTuningOptions::isValid(std::string* why) const {
  std::string local;
  std::string& w = why ? *why : local;
  if (weights.empty()) return (w = "pooling tuning has no candidate weights", false);
  for (float v : weights)
    if (!(v > 0 && v <= 4)) return (w = "pooling weights must be in (0, 4]", false);  // also NaN
  if (!(tolerance >= 0 && tolerance < 1)) return (w = "pooling tuning tolerance must be in [0, 1)", false);
  return true;
}

bool combinesExperts(const Model& model, Branch branch) {
  return !hasExpert(model, ExpertKind::kFull, branch) && hasExpert(model, ExpertKind::kGeometry, branch) &&
         hasExpert(model, ExpertKind::kAppearance, branch);
}

Model withAppearanceWeights(const Model& model, const std::array<float, 2>& weights) {
  ModelContents c = model.contents();
  for (Expert& e : c.experts)
    if (e.kind == ExpertKind::kAppearance && e.branch != Branch::kAll) e.pooling_weight = weights[static_cast<std::size_t>(e.branch)];
  return Model::fromContents(std::move(c));
}

PoolingTuner::PoolingTuner(std::shared_ptr<const Model> model, const LabellerOptions& base, const PoolingTuningOptions& options)
    : model_(std::move(model)), base_(base), options_(options) {
  if (!model_) throw Error(ErrorKind::kInvalidArgument, "pooling tuning", "no model");
  std::string why;
  if (!options_.isValid(&why)) throw Error(ErrorKind::kInvalidArgument, "pooling tuning", why);
  if (!base_.isValid(&why)) throw Error(ErrorKind::kInvalidArgument, "pooling tuning", "labeller options: " + why);
  base_.vote = false;
  base_.max_classified_per_segment = 0;  // every point classified
  // Nearest to the plain product first (|log w| ascending; of two as near, the larger).
  std::sort(options_.weights.begin(), options_.weights.end(), [](float a, float b) {
    const float da = std::abs(std::log(a)), db = std::abs(std::log(b));
    return da != db ? da < db : a > b;
  });
  options_.weights.erase(std::unique(options_.weights.begin(), options_.weights.end()), options_.weights.end());
  for (float w : options_.weights) {
    labellers_.push_back(std::make_unique<const Labeller>(std::make_shared<const Model>(withAppearanceWeights(*model_, {w, w})), base_));
    for (std::size_t b = 0; b < kBranches; ++b) tallies_.emplace_back(model_->classes());
  }
}

bool PoolingTuner::add(const Frame& frame) {
  const bool labelled = !frame.point_labels.empty() || !frame.pixel_labels.empty();
  if (!frame.hasScan() || !frame.hasImage() || !labelled) return false;
  const ClassSet& classes = model_->classes();
  for (std::size_t c = 0; c < labellers_.size(); ++c) {
    const ScoredFrame s = scoreScan(frame, *labellers_[c]);
    const std::vector<int> predicted = argmaxRows(s.posterior);
    for (std::size_t i = 0; i < s.truth.size(); ++i) {
      if (s.truth[i].isIgnored()) continue;
      const std::size_t b = classes.info(s.truth[i]).is_ground ? 0 : 1;
      tallies_[c * kBranches + b].add(s.truth[i], ClassId(static_cast<std::uint8_t>(predicted[i])));
    }
  }
  ++frames_;
  return true;
}

std::array<double, 2> PoolingTuner::points() const {
  if (tallies_.empty()) return {0, 0};
  return {tallies_[0].total(), tallies_[1].total()};
}

std::vector<PoolingCandidate> PoolingTuner::candidates() const {
  std::vector<PoolingCandidate> out;
  for (std::size_t c = 0; c < labellers_.size(); ++c) {
    PoolingCandidate k;
    k.weight = options_.weights[c];
    for (std::size_t b = 0; b < kBranches; ++b) k.macro_f1[b] = macroF1(tallies_[c * kBranches + b]);
    out.push_back(k);
  }
  return out;
}

std::array<float, 2> PoolingTuner::best() const {
  std::array<float, 2> chosen{1.0f, 1.0f};
  const std::vector<PoolingCandidate> all = candidates();
  for (std::size_t b = 0; b < kBranches; ++b) {
    if (!combinesExperts(*model_, static_cast<Branch>(b))) continue;
    double top = -1;
    for (const auto& c : all)
      if (c.macro_f1[b] > top) top = c.macro_f1[b];
    if (top < 0) continue;  // no points in this branch
    for (const auto& c : all)  // nearest to 1 first
      if (c.macro_f1[b] >= top - options_.tolerance) {
        chosen[b] = c.weight;
        break;
      }
  }
  return chosen;
}

}  // namespace semmap

#include "pipeline/metrics.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <numeric>
#include <random>
#include <set>

#include "pipeline/error.hpp"

namespace semmap {

// ---- confusion -------------------------------------------------------------------------------

ConfusionTally::ConfusionTally(const ClassSet& classes)
    : classes_(classes),
      counts_(Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(classes.numLeaves()), static_cast<Eigen::Index>(classes.size()))) {}

void ConfusionTally::add(ClassId truth, ClassId predicted, double count) {
  if (truth.isIgnored()) return;
  assert(predicted.value < classes_.numLeaves() && classes_.contains(truth));
  counts_(predicted.value, truth.value) += count;
}

Eigen::MatrixXd ViewReport::byRows() const {
  Eigen::MatrixXd m = confusion;
  for (Eigen::Index r = 0; r < m.rows(); ++r)
    if (const double s = m.row(r).sum(); s > 0) m.row(r) /= s;
  return m;
}

Eigen::MatrixXd ViewReport::byColumns() const {
  Eigen::MatrixXd m = confusion;
  for (Eigen::Index c = 0; c < m.cols(); ++c)
    if (const double s = m.col(c).sum(); s > 0) m.col(c) /= s;
  return m;
}

const ClassScore* ViewReport::find(const std::string& name) const {
  for (const auto& s : scores)
    if (s.name == name) return &s;
  return nullptr;
}

double ViewReport::accuracy() const {
  double correct = 0, total = 0;
  for (const auto& s : scores) {
    if (s.support <= 0) continue;
    correct += s.recall * s.support;
    total += s.support;
  }
  return total > 0 ? correct / total : std::numeric_limits<double>::quiet_NaN();
}

ViewReport scoreView(const ConfusionTally& tally, ClassView view) {
  const ClassSet& cs = tally.classes();
  const auto n_leaves = static_cast<Eigen::Index>(cs.numLeaves());
  const auto n_nodes = static_cast<Eigen::Index>(cs.size());
  const Eigen::MatrixXd& counts = tally.counts();

  ViewReport out;
  std::vector<int> group_of_leaf(static_cast<std::size_t>(n_leaves));
  if (view == ClassView::kLeaves) {
    for (Eigen::Index l = 0; l < n_leaves; ++l) {
      group_of_leaf[static_cast<std::size_t>(l)] = static_cast<int>(l);
      out.classes.push_back(cs.info(ClassId(static_cast<std::uint8_t>(l))).name);
    }
  } else {
    out.classes = cs.metaViewNames();
    for (Eigen::Index l = 0; l < n_leaves; ++l)
      group_of_leaf[static_cast<std::size_t>(l)] = cs.metaViewIndex(ClassId(static_cast<std::uint8_t>(l)));
  }
  const auto n_groups = static_cast<Eigen::Index>(out.classes.size());

  // Truth node → its group, or -1 when its leaves span several groups (a coarse column).
  std::vector<int> truth_group(static_cast<std::size_t>(n_nodes), -1);
  for (Eigen::Index t = 0; t < n_nodes; ++t) {
    std::set<int> groups;
    for (Eigen::Index l = 0; l < n_leaves; ++l)
      if (cs.covers(ClassId(static_cast<std::uint8_t>(t)), ClassId(static_cast<std::uint8_t>(l))))
        groups.insert(group_of_leaf[static_cast<std::size_t>(l)]);
    if (groups.size() == 1) truth_group[static_cast<std::size_t>(t)] = *groups.begin();
  }
  std::vector<Eigen::Index> coarse;
  for (Eigen::Index t = 0; t < n_nodes; ++t)
    if (truth_group[static_cast<std::size_t>(t)] < 0 && counts.col(t).sum() > 0) coarse.push_back(t);

  out.truth_columns = out.classes;
  for (auto t : coarse) out.truth_columns.push_back(cs.info(ClassId(static_cast<std::uint8_t>(t))).name);
  out.confusion = Eigen::MatrixXd::Zero(n_groups, static_cast<Eigen::Index>(out.truth_columns.size()));
  for (Eigen::Index p = 0; p < n_leaves; ++p) {
    const int g = group_of_leaf[static_cast<std::size_t>(p)];
    for (Eigen::Index t = 0; t < n_nodes; ++t) {
      if (counts(p, t) == 0) continue;
      const int tg = truth_group[static_cast<std::size_t>(t)];
      Eigen::Index col = tg;
      if (tg < 0) col = n_groups + (std::find(coarse.begin(), coarse.end(), t) - coarse.begin());
      out.confusion(g, col) += counts(p, t);
    }
  }

  auto correct = [&](Eigen::Index p, Eigen::Index t) {
    const int tg = truth_group[static_cast<std::size_t>(t)];
    return tg == group_of_leaf[static_cast<std::size_t>(p)] ||
           cs.covers(ClassId(static_cast<std::uint8_t>(t)), ClassId(static_cast<std::uint8_t>(p)));
  };
  for (Eigen::Index g = 0; g < n_groups; ++g) {
    ClassScore s;
    s.name = out.classes[static_cast<std::size_t>(g)];
    double tp_precision = 0, tp_recall = 0;
    for (Eigen::Index p = 0; p < n_leaves; ++p) {
      const bool in_g = group_of_leaf[static_cast<std::size_t>(p)] == g;
      for (Eigen::Index t = 0; t < n_nodes; ++t) {
        const double c = counts(p, t);
        if (c == 0) continue;
        const bool truth_in_g = truth_group[static_cast<std::size_t>(t)] == g;
        if (in_g) {
          s.predicted += c;
          if (correct(p, t)) tp_precision += c;
        }
        if (truth_in_g) {
          s.support += c;
          if (in_g) tp_recall += c;
        }
      }
    }
    if (s.predicted > 0) s.precision = tp_precision / s.predicted;
    if (s.support > 0) s.recall = tp_recall / s.support;
    out.scores.push_back(s);
  }
  for (Eigen::Index t : coarse) {
    const ClassId node(static_cast<std::uint8_t>(t));
    ClassScore s;
    s.name = cs.info(node).name;
    s.coarse = true;
    double tp_recall = 0, tp_precision = 0;
    for (Eigen::Index p = 0; p < n_leaves; ++p) {
      const bool under = cs.covers(node, ClassId(static_cast<std::uint8_t>(p)));
      s.support += counts(p, t);
      if (under) tp_recall += counts(p, t);
      if (!under) continue;
      for (Eigen::Index u = 0; u < n_nodes; ++u) {
        const double c = counts(p, u);
        if (c == 0) continue;
        s.predicted += c;
        // Correct at this node when the truth lies within it or names an ancestor of p.
        bool within = true;
        for (Eigen::Index l = 0; l < n_leaves; ++l)
          if (cs.covers(ClassId(static_cast<std::uint8_t>(u)), ClassId(static_cast<std::uint8_t>(l))) &&
              !cs.covers(node, ClassId(static_cast<std::uint8_t>(l))))
            within = false;
        if (within || correct(p, u)) tp_precision += c;
      }
    }
    if (s.predicted > 0) s.precision = tp_precision / s.predicted;
    if (s.support > 0) s.recall = tp_recall / s.support;
    out.scores.push_back(s);
  }
  return out;
}

// ---- ROC -------------------------------------------------------------------------------------

double areaUnderRoc(std::span<const float> score, std::span<const std::uint8_t> positive) {
  assert(score.size() == positive.size());
  std::vector<std::size_t> order(score.size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return score[a] < score[b]; });
  // Sum of positive ranks with average ranks for ties.
  double n_pos = 0, n_neg = 0, rank_sum = 0;
  for (std::size_t i = 0; i < order.size();) {
    std::size_t j = i;
    while (j < order.size() && score[order[j]] == score[order[i]]) ++j;
    const double avg_rank = 0.5 * static_cast<double>(i + 1 + j);  // ranks i+1 .. j
    for (std::size_t k = i; k < j; ++k) {
      if (positive[order[k]]) {
        rank_sum += avg_rank;
        ++n_pos;
      } else {
        ++n_neg;
      }
    }
    i = j;
  }
  if (n_pos == 0 || n_neg == 0) return std::numeric_limits<double>::quiet_NaN();
  return (rank_sum - n_pos * (n_pos + 1) / 2) / (n_pos * n_neg);
}

RocCurve thresholdAveragedRoc(std::span<const float> score, std::span<const std::uint8_t> positive, int folds,
                              std::uint32_t seed, int num_thresholds) {
  assert(score.size() == positive.size() && folds >= 1 && num_thresholds >= 2);
  RocCurve roc;
  for (auto p : positive) (p ? roc.positives : roc.negatives) += 1;
  if (roc.positives == 0 || roc.negatives == 0) return roc;

  // Stratified folds.
  std::vector<std::size_t> pos, neg;
  for (std::size_t i = 0; i < positive.size(); ++i) (positive[i] ? pos : neg).push_back(i);
  std::mt19937 rng(seed);
  std::shuffle(pos.begin(), pos.end(), rng);
  std::shuffle(neg.begin(), neg.end(), rng);
  std::vector<int> fold_of(score.size());
  for (std::size_t i = 0; i < pos.size(); ++i) fold_of[pos[i]] = static_cast<int>(i % static_cast<std::size_t>(folds));
  for (std::size_t i = 0; i < neg.size(); ++i) fold_of[neg[i]] = static_cast<int>(i % static_cast<std::size_t>(folds));

  // Thresholds: +inf (nothing positive), then quantiles of all scores from high to low, ending at
  // the minimum (everything positive).
  std::vector<float> sorted(score.begin(), score.end());
  std::sort(sorted.begin(), sorted.end(), std::greater<>());
  roc.thresholds.push_back(std::numeric_limits<double>::infinity());
  for (int k = 0; k < num_thresholds; ++k) {
    const auto at = static_cast<std::size_t>(std::llround(static_cast<double>(k) / (num_thresholds - 1) * static_cast<double>(sorted.size() - 1)));
    const double t = sorted[at];
    if (t != roc.thresholds.back()) roc.thresholds.push_back(t);
  }

  const std::size_t n_t = roc.thresholds.size();
  std::vector<std::vector<double>> fold_tpr, fold_fpr;
  for (int f = 0; f < folds; ++f) {
    std::vector<float> s;
    std::vector<std::uint8_t> y;
    for (std::size_t i = 0; i < score.size(); ++i)
      if (fold_of[i] == f) {
        s.push_back(score[i]);
        y.push_back(positive[i]);
      }
    const double p = static_cast<double>(std::count(y.begin(), y.end(), 1));
    const double n = static_cast<double>(y.size()) - p;
    if (p == 0 || n == 0) continue;
    std::vector<double> tpr(n_t), fpr(n_t);
    for (std::size_t k = 0; k < n_t; ++k) {
      double tp = 0, fp = 0;
      for (std::size_t i = 0; i < s.size(); ++i)
        if (s[i] >= roc.thresholds[k]) (y[i] ? tp : fp) += 1;
      tpr[k] = tp / p;
      fpr[k] = fp / n;
    }
    fold_tpr.push_back(std::move(tpr));
    fold_fpr.push_back(std::move(fpr));
    roc.fold_auc.push_back(areaUnderRoc(s, y));
  }
  const double m = static_cast<double>(fold_tpr.size());
  roc.fpr.assign(n_t, 0.0);
  roc.tpr.assign(n_t, 0.0);
  roc.tpr_stderr.assign(n_t, 0.0);
  for (std::size_t k = 0; k < n_t; ++k) {
    for (std::size_t f = 0; f < fold_tpr.size(); ++f) {
      roc.fpr[k] += fold_fpr[f][k] / m;
      roc.tpr[k] += fold_tpr[f][k] / m;
    }
    if (m > 1) {
      double var = 0;
      for (std::size_t f = 0; f < fold_tpr.size(); ++f) var += std::pow(fold_tpr[f][k] - roc.tpr[k], 2);
      roc.tpr_stderr[k] = std::sqrt(var / (m - 1)) / std::sqrt(m);
    }
  }
  const double auc_mean = std::accumulate(roc.fold_auc.begin(), roc.fold_auc.end(), 0.0) / m;
  roc.auc_mean = auc_mean;
  if (m > 1) {
    double var = 0;
    for (double a : roc.fold_auc) var += (a - auc_mean) * (a - auc_mean);
    roc.auc_stderr = std::sqrt(var / (m - 1)) / std::sqrt(m);
  } else {
    roc.auc_stderr = 0.0;
  }
  return roc;
}

// ---- Evaluation ------------------------------------------------------------------------------

Evaluation::Evaluation(const ClassSet& classes, const EvaluationOptions& options)
    : classes_(classes), options_(options), pointwise_(classes), voted_(classes), rng_state_(0x2545F4914F6CDD1Dull ^ options.seed) {}

void Evaluation::addFrame(const std::vector<ClassId>& truth, const Eigen::MatrixXf& posterior, const std::vector<ClassId>& voted,
                          const StageTimings& timings) {
  const auto n = truth.size();
  const auto k = static_cast<Eigen::Index>(classes_.numLeaves());
  if (static_cast<std::size_t>(posterior.rows()) != n || voted.size() != n)
    throw Error(ErrorKind::kInvalidArgument, "evaluation", "truth, posterior and voted labels differ in length");
  if (n > 0 && posterior.cols() != k)
    throw Error(ErrorKind::kInvalidArgument, "evaluation", "posterior has " + std::to_string(posterior.cols()) + " columns, expected " +
                                                               std::to_string(k));
  ++frames_;
  const auto cap = static_cast<std::size_t>(options_.roc_reservoir);
  for (std::size_t i = 0; i < n; ++i) {
    const ClassId t = truth[i];
    if (t.isIgnored()) continue;
    if (!classes_.contains(t)) throw Error(ErrorKind::kInvalidArgument, "evaluation", "truth id " + std::to_string(t.value) + " is not a class");
    Eigen::Index best;
    posterior.row(static_cast<Eigen::Index>(i)).maxCoeff(&best);
    const ClassId pointwise(static_cast<std::uint8_t>(best));
    if (voted[i].value >= classes_.numLeaves()) throw Error(ErrorKind::kInvalidArgument, "evaluation", "voted class is not a leaf");
    pointwise_.add(t, pointwise);
    voted_.add(t, voted[i]);
    ground_total_ += 1;
    ground_wrong_ += classes_.info(t).is_ground != classes_.info(pointwise).is_ground;
    const bool truth_ground = classes_.info(t).is_ground, voted_ground = classes_.info(voted[i]).is_ground;
    voted_ground_wrong_ += truth_ground != voted_ground;
    voted_ground_as_non_ground_ += truth_ground && !voted_ground;
    voted_non_ground_as_ground_ += !truth_ground && voted_ground;
    // Reservoir of scored points for the ROC curves.
    ++roc_seen_;
    std::size_t slot = roc_truth_.size();
    if (slot >= cap) {
      rng_state_ ^= rng_state_ << 13;
      rng_state_ ^= rng_state_ >> 7;
      rng_state_ ^= rng_state_ << 17;
      slot = rng_state_ % roc_seen_;
    }
    if (slot < cap) {
      if (slot == roc_truth_.size()) {
        roc_truth_.push_back(t);
        roc_posterior_.resize(roc_posterior_.size() + static_cast<std::size_t>(k));
      }
      roc_truth_[slot] = t;
      for (Eigen::Index c = 0; c < k; ++c) roc_posterior_[slot * static_cast<std::size_t>(k) + static_cast<std::size_t>(c)] = posterior(static_cast<Eigen::Index>(i), c);
    }
  }
  for (const auto& [stage, ms] : timings.ms) {
    auto it = std::find(stage_order_.begin(), stage_order_.end(), stage);
    if (it == stage_order_.end()) {
      stage_order_.push_back(stage);
      stage_ms_.emplace_back();
      it = stage_order_.end() - 1;
    }
    stage_ms_[static_cast<std::size_t>(it - stage_order_.begin())].push_back(ms);
  }
  total_ms_.push_back(timings.total());
}

EvaluationReport Evaluation::report() const {
  EvaluationReport r;
  r.frames = frames_;
  r.points = pointwise_.total();
  if (ground_total_ > 0) {
    r.ground_error = ground_wrong_ / ground_total_;
    r.voted_ground_error = voted_ground_wrong_ / ground_total_;
    r.voted_ground_as_non_ground = voted_ground_as_non_ground_ / ground_total_;
    r.voted_non_ground_as_ground = voted_non_ground_as_ground_ / ground_total_;
  }
  r.pointwise_leaves = scoreView(pointwise_, ClassView::kLeaves);
  r.voted_leaves = scoreView(voted_, ClassView::kLeaves);
  r.pointwise_meta = scoreView(pointwise_, ClassView::kMeta);
  r.voted_meta = scoreView(voted_, ClassView::kMeta);

  // ROC targets: leaves, then coarse truth nodes present.
  const std::size_t k = classes_.numLeaves();
  std::vector<ClassId> targets = classes_.leaves();
  std::set<ClassId> truth_nodes(roc_truth_.begin(), roc_truth_.end());
  for (ClassId t : truth_nodes)
    if (!classes_.info(t).is_leaf) targets.push_back(t);
  for (ClassId target : targets) {
    std::vector<float> score;
    std::vector<std::uint8_t> positive;
    for (std::size_t i = 0; i < roc_truth_.size(); ++i) {
      const ClassId t = roc_truth_[i];
      // Positive: the truth lies within the target; negative: disjoint; else ambiguous.
      bool within = true, disjoint = true;
      for (ClassId leaf : classes_.leaves()) {
        if (!classes_.covers(t, leaf)) continue;
        (classes_.covers(target, leaf) ? disjoint : within) = false;
      }
      if (!within && !disjoint) continue;
      float s = 0;
      for (std::size_t l = 0; l < k; ++l)
        if (classes_.covers(target, ClassId(static_cast<std::uint8_t>(l)))) s += roc_posterior_[i * k + l];
      score.push_back(s);
      positive.push_back(within ? 1 : 0);
    }
    RocCurve roc = thresholdAveragedRoc(score, positive, options_.folds, options_.seed, options_.roc_thresholds);
    if (roc.positives > 0 && roc.negatives > 0) r.roc.emplace_back(classes_.info(target).name, std::move(roc));
  }

  auto stat = [](const std::string& name, const std::vector<double>& v) {
    TimingStat s{name, 0, 0, v.size()};
    for (double x : v) {
      s.mean_ms += x / static_cast<double>(v.size());
      s.max_ms = std::max(s.max_ms, x);
    }
    return s;
  };
  for (std::size_t i = 0; i < stage_order_.size(); ++i) r.timing.push_back(stat(stage_order_[i], stage_ms_[i]));
  if (!total_ms_.empty()) r.timing.push_back(stat("total", total_ms_));
  return r;
}

}  // namespace semmap

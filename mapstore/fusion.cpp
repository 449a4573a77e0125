#include "mapstore/fusion.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>

#include "pipeline/error.hpp"

namespace semmap {
namespace {

/// exp(−d · step) for every quantised deficit; the impossible code maps to exactly 0.
const std::array<double, 256>& expTable() {
  static const std::array<double, 256> table = [] {
    std::array<double, 256> t{};
    for (int d = 0; d < 255; ++d) t[d] = std::exp(-d * ClassBelief::kStepNats);
    t[255] = 0.0;
    return t;
  }();
  return table;
}

/// Writes deficits from natural-log scores (−inf allowed): best class gets 0.
void storeLogScores(std::span<const double> log_scores, double max_deficit_nats, ClassBelief& belief) {
  double best = -std::numeric_limits<double>::infinity();
  for (double s : log_scores) best = std::max(best, s);
  const double max_code = std::min(254.0, std::floor(max_deficit_nats / ClassBelief::kStepNats));
  belief.deficit.fill(ClassBelief::kImpossible);
  for (std::size_t c = 0; c < log_scores.size(); ++c) {
    if (!std::isfinite(log_scores[c])) continue;
    const double code = std::round((best - log_scores[c]) / ClassBelief::kStepNats);
    belief.deficit[c] = static_cast<std::uint8_t>(std::min(code, max_code));
  }
}

/// Weighted running mean of distributions: q ← (n·q + p) / (n + 1), in deficit form.
void fuseMean(std::span<const double> p, ClassBelief& belief) {
  const std::size_t k = p.size();
  std::array<double, kMaxMapClasses> q{};
  std::span<double> qs(q.data(), k);
  belief.probabilities(qs);
  const double n = belief.observations;
  std::array<double, kMaxMapClasses> log_q{};
  for (std::size_t c = 0; c < k; ++c) {
    const double mixed = (n * q[c] + p[c]) / (n + 1.0);
    log_q[c] = mixed > 0 ? std::log(mixed) : -std::numeric_limits<double>::infinity();
  }
  // Deficits of a mean are bounded by ln(n+1) plus the smallest posterior: keep the full range.
  storeLogScores(std::span<const double>(log_q.data(), k), 254 * ClassBelief::kStepNats, belief);
}

}  // namespace

const char* toString(FusionRule rule) {
  switch (rule) {
    case FusionRule::kLogPosteriorSum: return "log-posterior-sum";
    case FusionRule::kPosteriorMean: return "posterior-mean";
    case FusionRule::kArgmaxVote: return "argmax-vote";
  }
  return "log-posterior-sum";
}

FusionRule parseFusionRule(std::string_view text, const std::string& where) {
  for (FusionRule r : {FusionRule::kLogPosteriorSum, FusionRule::kPosteriorMean, FusionRule::kArgmaxVote})
    if (text == toString(r)) return r;
  throw Error(ErrorKind::kInvalidArgument, where,
              "unknown fusion rule '" + std::string(text) +
                  "' (expected log-posterior-sum, posterior-mean or argmax-vote)");
}

bool FusionParams::isValid(std::string* why) const {
  auto fail = [&](const char* msg) {
    if (why) *why = msg;
    return false;
  };
  if (!(max_deficit_nats > 0.0 && max_deficit_nats <= 254 * ClassBelief::kStepNats))
    return fail("max_deficit_nats must be in (0, 15.875]");
  if (!(min_probability > 0.0 && min_probability < 1.0)) return fail("min_probability must be in (0, 1)");
  return true;
}

ClassId ClassBelief::best() const {
  if (!observed()) return kIgnored;
  for (std::size_t c = 0; c < deficit.size(); ++c)
    if (deficit[c] == 0) return ClassId(static_cast<std::uint8_t>(c));
  return kIgnored;
}

double ClassBelief::probability(ClassId c) const {
  if (!observed() || c.value >= kMaxMapClasses) return 0.0;
  const auto& e = expTable();
  double z = 0;
  for (std::uint8_t d : deficit) z += e[d];
  return z > 0 ? e[deficit[c.value]] / z : 0.0;
}

void ClassBelief::probabilities(std::span<double> out) const {
  assert(out.size() <= kMaxMapClasses);
  const auto& e = expTable();
  double z = 0;
  for (std::size_t c = 0; c < out.size(); ++c) z += out[c] = observed() ? e[deficit[c]] : 0.0;
  if (z > 0)
    for (double& v : out) v /= z;
}

void fuse(const FusionParams& params, std::span<const float> posterior, ClassBelief& belief) {
  const std::size_t k = posterior.size();
  assert(k >= 1 && k <= kMaxMapClasses);
  std::array<double, kMaxMapClasses> p{};
  double total = 0;
  for (std::size_t c = 0; c < k; ++c) total += p[c] = std::isfinite(posterior[c]) ? std::max(0.0f, posterior[c]) : 0.0;
  if (total <= 0) return;  // an empty observation carries no evidence
  for (std::size_t c = 0; c < k; ++c) p[c] /= total;
  const std::span<const double> ps(p.data(), k);

  switch (params.rule) {
    case FusionRule::kLogPosteriorSum: {
      std::array<double, kMaxMapClasses> s{};
      for (std::size_t c = 0; c < k; ++c) {
        const double prior = belief.observed() ? -belief.deficit[c] * ClassBelief::kStepNats : 0.0;
        const bool impossible = belief.observed() && belief.deficit[c] == ClassBelief::kImpossible;
        s[c] = impossible ? -params.max_deficit_nats : prior;
        s[c] += std::log(std::max(p[c], params.min_probability));
      }
      storeLogScores(std::span<const double>(s.data(), k), params.max_deficit_nats, belief);
      break;
    }
    case FusionRule::kPosteriorMean: fuseMean(ps, belief); break;
    case FusionRule::kArgmaxVote: {
      // One vote, shared by the classes tied at the maximum: a label given at an inner node
      // (mass spread evenly over its leaves) votes for the node, not for its first leaf.
      std::array<double, kMaxMapClasses> vote{};
      const double top = *std::max_element(ps.begin(), ps.end());
      double tied = 0;
      for (std::size_t c = 0; c < k; ++c) tied += vote[c] = p[c] >= top - 1e-6 ? 1.0 : 0.0;
      for (std::size_t c = 0; c < k; ++c) vote[c] /= tied;
      fuseMean(std::span<const double>(vote.data(), k), belief);
      break;
    }
  }
  if (belief.observations < std::numeric_limits<std::uint16_t>::max()) ++belief.observations;
}

double coveredProbability(const ClassBelief& belief, const ClassSet& classes, ClassId node) {
  if (!belief.observed() || !classes.contains(node)) return 0.0;
  std::array<double, kMaxMapClasses> q{};
  const std::size_t k = std::min(classes.numLeaves(), kMaxMapClasses);
  belief.probabilities(std::span<double>(q.data(), k));
  double sum = 0;
  for (std::size_t c = 0; c < k; ++c)
    if (classes.covers(node, ClassId(static_cast<std::uint8_t>(c)))) sum += q[c];
  return sum;
}

double evidenceWeight(const ClassBelief& belief) {
  const double n = belief.observations;
  return n / (n + kConfidencePseudoObservations);
}

double fusedConfidence(const ClassBelief& belief, const ClassSet& classes, ClassId node) {
  return coveredProbability(belief, classes, node) * evidenceWeight(belief);
}

ClassId specificClass(const ClassBelief& belief, const ClassSet& classes, double min_share) {
  ClassId c = belief.best();
  if (c.isIgnored() || !classes.contains(c)) return c;
  double mass = belief.probability(c);
  while (auto parent = classes.info(c).parent) {
    const double parent_mass = coveredProbability(belief, classes, *parent);
    if (mass >= min_share * parent_mass) break;
    c = *parent;
    mass = parent_mass;
  }
  return c;
}

}  // namespace semmap

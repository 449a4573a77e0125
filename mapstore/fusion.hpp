#pragma once
// How a voxel's class distribution is fused over observations.
//
// A voxel keeps a compact, normalised class distribution q (a ClassBelief): per leaf class the
// "deficit" −ln(q_c / max_j q_j), quantised in steps of 1/16 nat into one byte, so the arg-max
// class always has deficit 0 and 16 classes cost 16 bytes. Deficit 255 means q_c = 0.
//
// One observation is one frame's mean posterior over the points that fell into the voxel
// (points of one scan in one voxel are not independent evidence, frames are). Three rules are
// implemented so that they can be measured against each other on the same data
// (tests/mapstore/fusion_test.cpp, bench/mapstore_bench.cpp, docs/map.md):
//   kLogPosteriorSum — Bayesian update assuming independent observations: ln q += ln p, then
//                      renormalise; deficits are clamped at max_deficit_nats so the map can
//                      change its mind when the world changes (like OctoMap's occupancy clamping).
//   kPosteriorMean   — q = mean of the observed posteriors (robust to one confident mistake).
//   kArgmaxVote      — q = fraction of observations whose arg-max was c (majority vote; an
//                      observation tied between classes splits its vote among them).
// The map uses kArgmaxVote by default: it measured best of the three on synthetic streets and
// on SemanticKITTI with simulated segment-level label errors, calibrated or not (docs/map.md
// has the per-class IoU table); the product over-trusts confident patch mistakes, the mean
// sits between. The others stay selectable per map (`semmap ingest --fusion`).
#include <array>
#include <cstdint>
#include <span>
#include <string>
#include <string_view>

#include "pipeline/class_set.hpp"

namespace semmap {

/// Most leaf classes a map can hold (the default taxonomy has 10).
inline constexpr std::size_t kMaxMapClasses = 16;

enum class FusionRule : std::uint8_t { kLogPosteriorSum = 0, kPosteriorMean = 1, kArgmaxVote = 2 };

const char* toString(FusionRule rule);
/// Parses "log-posterior-sum" / "posterior-mean" / "argmax-vote"; throws Error naming `where`.
FusionRule parseFusionRule(std::string_view text, const std::string& where);

struct FusionParams {
  FusionRule rule = FusionRule::kArgmaxVote;
  /// kLogPosteriorSum only: no class falls further than this below the best one [nat]. 10 nat
  /// ≈ odds of 22000:1; two confident contradicting frames can still overturn a label. ≤ 15.8.
  double max_deficit_nats = 10.0;
  /// kLogPosteriorSum only: posteriors are floored here before the log, so a one-hot posterior
  /// (ground truth) is not an infinitely strong vote.
  double min_probability = 1e-3;

  /// Names the offending field in *why when invalid.
  bool isValid(std::string* why = nullptr) const;
};

/// A voxel's fused class distribution (see the file comment). 18 bytes.
struct ClassBelief {
  static constexpr double kStepNats = 1.0 / 16.0;
  static constexpr std::uint8_t kImpossible = 255;

  std::uint16_t observations = 0;  // saturates at 65535
  std::array<std::uint8_t, kMaxMapClasses> deficit{};

  ClassBelief() { deficit.fill(kImpossible); }
  bool operator==(const ClassBelief&) const = default;

  bool observed() const { return observations > 0; }
  /// The arg-max leaf; kIgnored when never observed.
  ClassId best() const;
  /// Normalised probability of leaf c (0 for c outside the map's classes).
  double probability(ClassId c) const;
  /// Normalised probabilities of the first `num_classes` leaves (sum 1 when observed).
  void probabilities(std::span<double> out) const;
};

/// Fuses one observation (a posterior over `posterior.size()` leaves, summing to ~1) into `belief`.
/// Preconditions: 1 <= posterior.size() <= kMaxMapClasses, params.isValid().
void fuse(const FusionParams& params, std::span<const float> posterior, ClassBelief& belief);

/// Probability mass of every leaf that `node` covers (node may be a leaf or an inner node).
double coveredProbability(const ClassBelief& belief, const ClassSet& classes, ClassId node);

/// Pseudo-observations of the confidence's evidence weight (below): fitted so that the mean
/// confidence of voxels seen n times matches their share right on maps of six SemanticKITTI
/// sequences, each labelled by a model trained without it (docs/map.md, "Confidence").
inline constexpr double kConfidencePseudoObservations = 0.4;

/// How much a voxel's fused distribution can be trusted for its evidence: n / (n + κ), n its
/// observations (frames), κ = kConfidencePseudoObservations: 0.71 for a voxel seen once, 0.83
/// twice, 0.91 four times.
double evidenceWeight(const ClassBelief& belief);

/// The confidence the map reports for `node` (hits, min_confidence, exports): the fused
/// probability mass of the leaves `node` covers × evidenceWeight. With the default fusion rule
/// (kArgmaxVote) the mass is the share of frames that agreed, so the confidence falls with
/// disagreeing frames and with few frames.
double fusedConfidence(const ClassBelief& belief, const ClassSet& classes, ClassId node);

/// The most specific class the evidence supports: the arg-max leaf, unless it holds less than
/// `min_share` of its parent's mass, then the parent (and so on up). Labels given at inner
/// nodes (SemanticKITTI's `building` spread over the four wall leaves) thus read back as
/// `wall`, not as whichever wall leaf won a tie. kIgnored when never observed.
ClassId specificClass(const ClassBelief& belief, const ClassSet& classes, double min_share = 0.5);

}  // namespace semmap

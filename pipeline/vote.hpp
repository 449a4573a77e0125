#pragma once
// Weighted majority vote over image segments (Sec. 6.4, eq. 5):
//     Ĉ(N) = argmax_i  Σ_{r ∈ N} p(C_i | f(x_r))
// where N is the set of classified points in one image segment. Every point of the segment,
// classified or not, takes the winner.
#include <Eigen/Core>
#include <cstdint>
#include <vector>

namespace semmap {

struct SegmentVote {
  /// Winning class index (column of the posterior matrix) per segment; -1 for segments
  /// without a voting point.
  std::vector<int> winner;
  /// Σ posterior over the segment's voters, normalised to sum 1 (num_segments × K); rows of
  /// segments without voters are zero.
  Eigen::MatrixXf mean_posterior;
};

/// Sums the posteriors of the voting points per segment. `posterior` is V × K (one row per
/// voter), `segment_of_voter[r]` in [0, num_segments) or -1 (does not vote).
/// Ties go to the lower class index.
SegmentVote voteBySegment(const Eigen::MatrixXf& posterior, const std::vector<std::int32_t>& segment_of_voter,
                          int num_segments);

/// The points to classify when only a sample per segment is classified (the vote spreads the
/// label to the rest): at most `max_per_segment` points of each segment, spread out by greedy
/// farthest-point sampling on `positions` (so a segment's sample covers its extent instead of
/// clustering), seeded deterministically at the point nearest the segment's centroid.
/// Points with segment -1 are always chosen. max_per_segment ≤ 0 chooses every point.
/// Returns indices into segment_of_point, ascending.
/// Precondition: positions.size() == segment_of_point.size().
std::vector<std::uint32_t> sampleVoters(const std::vector<std::int32_t>& segment_of_point,
                                        const std::vector<Eigen::Vector3f>& positions, int num_segments,
                                        int max_per_segment);

/// The arg-max class index of every row of `posterior` (ties: lower index).
std::vector<int> argmaxRows(const Eigen::MatrixXf& posterior);

}  // namespace semmap

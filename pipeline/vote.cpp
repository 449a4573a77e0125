#include "pipeline/vote.hpp"

#include <algorithm>
#include <cassert>
#include <limits>

namespace semmap {
namespace {

/// Greedy farthest-point sampling of `members` (indices into positions): starts at the member
/// nearest the centroid and repeatedly adds the member farthest from everything chosen so far.
void farthestPointSample(const std::vector<std::uint32_t>& members, const std::vector<Eigen::Vector3f>& positions,
                         int count, std::vector<std::uint32_t>& chosen) {
  Eigen::Vector3f centroid = Eigen::Vector3f::Zero();
  for (const auto m : members) centroid += positions[m];
  centroid /= static_cast<float>(members.size());
  std::vector<float> dist(members.size(), std::numeric_limits<float>::infinity());
  std::size_t next = 0;
  float best = std::numeric_limits<float>::infinity();
  for (std::size_t k = 0; k < members.size(); ++k) {
    const float d = (positions[members[k]] - centroid).squaredNorm();
    if (d < best) best = d, next = k;
  }
  for (int c = 0; c < count; ++c) {
    chosen.push_back(members[next]);
    const Eigen::Vector3f& p = positions[members[next]];
    std::size_t far = next;
    float far_d = -1;
    for (std::size_t k = 0; k < members.size(); ++k) {
      dist[k] = std::min(dist[k], (positions[members[k]] - p).squaredNorm());
      if (dist[k] > far_d) far_d = dist[k], far = k;
    }
    next = far;
  }
}

}  // namespace

SegmentVote voteBySegment(const Eigen::MatrixXf& posterior, const std::vector<std::int32_t>& segment_of_voter,
                          int num_segments) {
  assert(static_cast<std::size_t>(posterior.rows()) == segment_of_voter.size() && num_segments >= 0);
  SegmentVote vote;
  vote.mean_posterior = Eigen::MatrixXf::Zero(num_segments, posterior.cols());
  for (Eigen::Index r = 0; r < posterior.rows(); ++r) {
    const std::int32_t s = segment_of_voter[static_cast<std::size_t>(r)];
    if (s >= 0 && s < num_segments) vote.mean_posterior.row(s) += posterior.row(r);  // eq. 5's sum
  }
  vote.winner.assign(static_cast<std::size_t>(num_segments), -1);
  for (int s = 0; s < num_segments; ++s) {
    const float total = vote.mean_posterior.row(s).sum();
    if (!(total > 0)) continue;
    Eigen::Index best = 0;
    vote.mean_posterior.row(s).maxCoeff(&best);  // first maximum: ties go to the lower index
    vote.winner[static_cast<std::size_t>(s)] = static_cast<int>(best);
    vote.mean_posterior.row(s) /= total;
  }
  return vote;
}

std::vector<std::uint32_t> sampleVoters(const std::vector<std::int32_t>& segment_of_point,
                                        const std::vector<Eigen::Vector3f>& positions, int num_segments,
                                        int max_per_segment) {
  assert(positions.size() == segment_of_point.size());
  const std::size_t n = segment_of_point.size();
  std::vector<std::uint32_t> chosen;
  if (max_per_segment <= 0) {
    chosen.resize(n);
    for (std::size_t i = 0; i < n; ++i) chosen[i] = static_cast<std::uint32_t>(i);
    return chosen;
  }
  std::vector<std::vector<std::uint32_t>> members(static_cast<std::size_t>(std::max(0, num_segments)));
  for (std::size_t i = 0; i < n; ++i) {
    const std::int32_t s = segment_of_point[i];
    if (s >= 0 && s < num_segments)
      members[static_cast<std::size_t>(s)].push_back(static_cast<std::uint32_t>(i));
    else
      chosen.push_back(static_cast<std::uint32_t>(i));  // no segment: nothing else can label it
  }
  for (const auto& m : members) {
    if (static_cast<int>(m.size()) <= max_per_segment)
      chosen.insert(chosen.end(), m.begin(), m.end());
    else if (!m.empty())
      farthestPointSample(m, positions, max_per_segment, chosen);
  }
  std::sort(chosen.begin(), chosen.end());
  return chosen;
}

std::vector<int> argmaxRows(const Eigen::MatrixXf& posterior) {
  std::vector<int> out(static_cast<std::size_t>(posterior.rows()), -1);
  if (posterior.cols() == 0) return out;
  for (Eigen::Index r = 0; r < posterior.rows(); ++r) {
    Eigen::Index best = 0;
    posterior.row(r).maxCoeff(&best);
    out[static_cast<std::size_t>(r)] = static_cast<int>(best);
  }
  return out;
}

}  // namespace semmap

#include "pipeline/vote.hpp"

#include <gtest/gtest.h>

#include <algorithm>

namespace semmap {
namespace {

TEST(Vote, LargestSummedPosteriorWinsNotTheMostArgmaxes) {
  // Segment 0: two weak votes for class 0, one confident vote for class 1.
  //   Σ = (0.55 + 0.55 + 0.05, 0.45 + 0.45 + 0.95) = (1.15, 1.85): class 1 wins (eq. 5),
  //   although a plain majority of arg-maxes would pick class 0.
  // Segment 1: a single vote for class 2. Segment 2: no voters.
  Eigen::MatrixXf p(5, 3);
  p << 0.55f, 0.45f, 0.0f,  //
      0.55f, 0.45f, 0.0f,   //
      0.05f, 0.95f, 0.0f,   //
      0.1f, 0.2f, 0.7f,     //
      0.9f, 0.1f, 0.0f;     // does not vote (segment -1)
  const SegmentVote vote = voteBySegment(p, {0, 0, 0, 1, -1}, 3);
  ASSERT_EQ(vote.winner.size(), 3u);
  EXPECT_EQ(vote.winner[0], 1);
  EXPECT_EQ(vote.winner[1], 2);
  EXPECT_EQ(vote.winner[2], -1);
  EXPECT_NEAR(vote.mean_posterior(0, 0), 1.15f / 3.0f, 1e-6f);
  EXPECT_NEAR(vote.mean_posterior.row(1).sum(), 1.0f, 1e-6f);
  EXPECT_TRUE(vote.mean_posterior.row(2).isZero());
}

TEST(Vote, TiesGoToTheLowerClassIndex) {
  Eigen::MatrixXf p(2, 2);
  p << 0.5f, 0.5f, 0.5f, 0.5f;
  EXPECT_EQ(voteBySegment(p, {0, 0}, 1).winner[0], 0);
  EXPECT_EQ(argmaxRows(p), (std::vector<int>{0, 0}));
}

TEST(Vote, SampleVotersKeepsAtMostKPerSegmentSpreadOut) {
  // Segment 0: 101 points on a line x = 0..100; segment 1: 2 points; one point in no segment.
  std::vector<std::int32_t> segment;
  std::vector<Eigen::Vector3f> pos;
  for (int i = 0; i <= 100; ++i) {
    segment.push_back(0);
    pos.emplace_back(static_cast<float>(i), 0.0f, 0.0f);
  }
  segment.insert(segment.end(), {1, 1, -1});
  pos.insert(pos.end(), {Eigen::Vector3f(0, 5, 0), Eigen::Vector3f(1, 5, 0), Eigen::Vector3f(9, 9, 9)});
  const auto chosen = sampleVoters(segment, pos, 2, 3);
  EXPECT_TRUE(std::is_sorted(chosen.begin(), chosen.end()));
  // Farthest-point sampling from the centre picks the middle and both ends of the line.
  EXPECT_EQ(chosen, (std::vector<std::uint32_t>{0, 50, 100, 101, 102, 103}));
  EXPECT_EQ(sampleVoters(segment, pos, 2, 0).size(), segment.size());
}

}  // namespace
}  // namespace semmap

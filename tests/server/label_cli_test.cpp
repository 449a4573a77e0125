// `semmap label` end to end on the shipped sample: the labelled PLY's segments follow the vote
// segmentation the model chose, `--segment-min` / `--segment-k` override it, and bad values are
// usage errors (exit code 2).
#include <gtest/gtest.h>

#include <cstdint>
#include <cstring>
#include <fstream>
#include <iterator>
#include <set>
#include <string>

#include "tests/common/test_data.hpp"

namespace semmap {
namespace {

using test::shellQuote;

const std::string kSample = "data/sample/kitti-raw/2011_09_26/2011_09_26_drive_0052_sync";

/// Distinct `segment` values of a binary PLY written by `semmap label` (x y z intensity: 4 floats,
/// red green blue class: 4 bytes, segment: int32, confidence: float).
std::set<std::int32_t> segmentsOf(const std::string& ply, std::size_t* points) {
  std::ifstream in(ply, std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::string end = "end_header\n";
  const auto body = bytes.find(end);
  std::set<std::int32_t> out;
  *points = 0;
  if (body == std::string::npos) return out;
  constexpr std::size_t kRecord = 16 + 4 + 4 + 4;
  for (std::size_t at = body + end.size(); at + kRecord <= bytes.size(); at += kRecord, ++*points) {
    std::int32_t segment = 0;
    std::memcpy(&segment, bytes.data() + at + 20, sizeof segment);
    out.insert(segment);
  }
  return out;
}

std::set<std::int32_t> label(const std::string& extra, const std::string& tag, std::size_t* points) {
  const std::string dir = test::tempDir(tag);
  std::string out;
  const int status = test::runSemmap("label " + shellQuote(test::sourceDir() + "/" + kSample) + " --model " +
                                         shellQuote(test::sourceDir() + "/models/default.smm") + " --frame 0 --out " +
                                         shellQuote(dir) + extra,
                                     &out);
  EXPECT_EQ(status, 0) << out;
  return segmentsOf(dir + "/0000000000.ply", points);
}

TEST(LabelCli, SegmentMinOverridesTheModelsVoteSegmentation) {
  std::size_t n_model = 0, n_fine = 0;
  const auto model = label("", "label-cli-model", &n_model);
  const auto fine = label(" --segment-min 20", "label-cli-fine", &n_fine);
  ASSERT_GT(n_model, 1000u);
  EXPECT_EQ(n_fine, n_model);  // the same points, labelled over smaller segments
  EXPECT_GT(fine.size(), model.size() + model.size() / 10);
  std::size_t n_coarse = 0;
  const auto coarse = label(" --segment-k 300", "label-cli-coarse", &n_coarse);
  EXPECT_LT(coarse.size(), model.size());

  std::string out;
  const std::string args = "label " + shellQuote(test::sourceDir() + "/" + kSample) + " --model " +
                           shellQuote(test::sourceDir() + "/models/default.smm") + " --frame 0 --out " +
                           shellQuote(test::tempDir("label-cli-bad"));
  EXPECT_EQ(test::runSemmap(args + " --segment-min 0", &out), 2) << out;
  EXPECT_NE(out.find("--segment-min"), std::string::npos) << out;
  EXPECT_EQ(test::runSemmap(args + " --segment-k -3", &out), 2) << out;
}

}  // namespace
}  // namespace semmap

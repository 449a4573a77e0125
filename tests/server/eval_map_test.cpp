// `semmap eval-map` end to end: a map scored against itself answers every query right with no
// distance error and perfectly reliable voxels; a map of another street is mostly wrong; the
// counts add up; bad arguments are usage errors.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <string>

#include "tests/common/test_data.hpp"

namespace semmap {
namespace {

namespace fs = std::filesystem;
using test::shellQuote;

std::string street(int seed) { return "sim:street?frames=3&width=400&height=150&seed=" + std::to_string(seed); }

nlohmann::json readJson(const fs::path& path) {
  std::ifstream in(path);
  EXPECT_TRUE(in.good()) << path;
  return nlohmann::json::parse(in, nullptr, /*allow_exceptions=*/false);
}

class EvalMapTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new fs::path(test::tempDir("eval-map"));
    std::string out;
    for (const auto& [seed, name] : {std::pair{71, "truth.db"}, std::pair{72, "other.db"}})
      ASSERT_EQ(test::runSemmap("ingest " + shellQuote(street(seed)) + " --truth --map " + shellQuote((*dir_ / name).string()), &out), 0)
          << out;
  }
  static void TearDownTestSuite() { delete dir_; }
  static fs::path* dir_;
};
fs::path* EvalMapTest::dir_ = nullptr;

TEST_F(EvalMapTest, AMapAgainstItselfIsRightEverywhere) {
  const std::string truth = (*dir_ / "truth.db").string();
  std::string out;
  ASSERT_EQ(test::runSemmap("eval-map " + shellQuote(truth) + " " + shellQuote(truth) + " --path " + shellQuote(street(71)) +
                                " --classes tarmac,pavement,vehicle,wall --min-patch 0 --out " + shellQuote((*dir_ / "self").string()),
                            &out),
            0)
      << out;
  const nlohmann::json j = readJson(*dir_ / "self" / "report.json");
  EXPECT_EQ(j.at("queries"), 3 * 4);  // 3 poses × 4 points
  for (const char* name : {"tarmac", "pavement", "vehicle", "wall"}) {
    const auto& c = j.at("classes").at(name);
    EXPECT_EQ(c.at("asked"), 12) << name;
    EXPECT_EQ(c.at("answered"), c.at("truth_answered")) << name;
    if (c.at("answered").get<int>() == 0) continue;
    EXPECT_EQ(c.at("right"), c.at("answered")) << name;
    EXPECT_DOUBLE_EQ(c.at("share_right").get<double>(), 1.0) << name;
    EXPECT_DOUBLE_EQ(c.at("distance_error_m").at("p90").get<double>(), 0.0) << name;
  }
  const auto& r = j.at("reliability");
  EXPECT_EQ(r.at("voxels_without_truth"), 0);
  // Every voxel right: each bin's share is 1 and the calibration error is how far the bins' centres fall short of it.
  double gap = 0, voxels = 0;
  for (const auto& bin : r.at("bins")) {
    const double n = bin.at("voxels").get<double>();
    if (n == 0) continue;
    EXPECT_DOUBLE_EQ(bin.at("share_right").get<double>(), 1.0);
    gap += n * (1.0 - 0.5 * (bin.at("lo").get<double>() + bin.at("hi").get<double>()));
    voxels += n;
  }
  EXPECT_NEAR(r.at("expected_calibration_error").get<double>(), gap / voxels, 1e-12);
  for (const char* png : {"answers.png", "reliability.png"}) EXPECT_FALSE(cv::imread((*dir_ / "self" / png).string()).empty()) << png;
}

TEST_F(EvalMapTest, AnotherStreetIsMostlyWrongAndTheCountsAddUp) {
  std::string out;
  ASSERT_EQ(test::runSemmap("eval-map " + shellQuote((*dir_ / "other.db").string()) + " " + shellQuote((*dir_ / "truth.db").string()) +
                                " --path " + shellQuote(street(71)) + " --queries-per-frame 10 --min-patch 0 --out " +
                                shellQuote((*dir_ / "other").string()),
                            &out),
            0)
      << out;
  const nlohmann::json j = readJson(*dir_ / "other" / "report.json");
  double right = 0, answered = 0;
  for (const auto& [name, c] : j.at("classes").items()) {
    std::size_t wrong = 0;
    for (const auto& [truth_class, n] : c.at("wrong_as").items()) wrong += n.get<std::size_t>();
    EXPECT_EQ(c.at("right").get<std::size_t>() + wrong + c.at("unverifiable").get<std::size_t>(), c.at("answered").get<std::size_t>())
        << name;
    right += c.at("right").get<double>();
    answered += c.at("answered").get<double>();
  }
  ASSERT_GT(answered, 0);
  EXPECT_LT(right / answered, 0.8);  // a map of another street answers from places that are not there
  EXPECT_GT(j.at("reliability").at("voxels_without_truth").get<int>(), 0);
}

TEST_F(EvalMapTest, UsageErrors) {
  const std::string truth = (*dir_ / "truth.db").string();
  std::string out;
  EXPECT_EQ(test::runSemmap("eval-map " + shellQuote(truth) + " " + shellQuote(truth), &out), 2) << out;  // no --path
  EXPECT_NE(out.find("--path"), std::string::npos) << out;
  EXPECT_EQ(test::runSemmap("eval-map " + shellQuote(truth) + " " + shellQuote(truth) + " --path " + shellQuote(street(71)) + " --classes lava", &out), 2)
      << out;
  EXPECT_EQ(test::runSemmap("eval-map " + shellQuote(truth) + " /nonexistent/map.db --path " + shellQuote(street(71)), &out), 1) << out;
  EXPECT_NE(out.find("no such map"), std::string::npos) << out;
}

}  // namespace
}  // namespace semmap

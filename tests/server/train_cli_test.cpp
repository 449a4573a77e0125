// `semmap train` end to end: a small model from a synthetic street through the real binary, the
// vote segmentation chosen on its frames (and kept at the former value with --no-vote-tuning),
// the appearance weight chosen on --pooling-data frames, the file read back through the
// validating reader (and shown by `semmap inspect`), and usage errors as exit code 2.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include <nlohmann/json.hpp>

#include "pipeline/model.hpp"
#include "tests/common/test_data.hpp"

namespace semmap {
namespace {

using test::shellQuote;

int train(const std::string& args, std::string* output) { return test::runSemmap("train " + args, output); }

Model readModel(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return Model::read(in, path);
}

const std::string kData = "--data 'sim:street?frames=2&seed=5&width=400&height=150' --per-class 300 --calib-per-class 100 "
                          "--min-samples 50 --centres 64";

TEST(TrainCli, ChoosesTheVoteSegmentationOnItsFramesAndWritesAReadableModel) {
  const std::string dir = test::tempDir("train-cli-model");
  std::string out;
  ASSERT_EQ(train(kData + " --feature-set extgeom-hog-remission --out " + shellQuote(dir + "/m.smm"), &out), 0) << out;
  EXPECT_NE(out.find("vote segmentation on 2 frames"), std::string::npos) << out;
  EXPECT_NE(out.find("<- chosen"), std::string::npos) << out;
  const Model m = readModel(dir + "/m.smm");
  EXPECT_EQ(m.features().name(), "extgeom-hog-remission");
  EXPECT_FALSE(std::isnan(m.segmentation().training_accuracy));
  EXPECT_GT(m.segmentation().training_accuracy, 0.3f);
  bool in_grid = false;
  for (float k : {25.0f, 50.0f, 100.0f, 200.0f, 300.0f}) in_grid = in_grid || m.segmentation().k == k;
  EXPECT_TRUE(in_grid) << m.segmentation().k;
  EXPECT_FALSE(std::filesystem::exists(dir + "/m.smm.tmp"));

  ASSERT_EQ(train(kData + " --no-vote-tuning --out " + shellQuote(dir + "/plain.smm"), &out), 0) << out;
  const Model plain = readModel(dir + "/plain.smm");
  EXPECT_EQ(plain.segmentation().k, VoteSegmentation{}.k);
  EXPECT_TRUE(std::isnan(plain.segmentation().training_accuracy));
  EXPECT_NE(out.find("(not tuned)"), std::string::npos) << out;
}

TEST(TrainCli, ChoosesTheAppearanceWeightOnPoolingFrames) {
  const std::string dir = test::tempDir("train-cli-pooling");
  std::string out;
  // Without the full expert the model multiplies geometry and appearance, so there is a weight to choose.
  ASSERT_EQ(train(kData + " --no-full-expert --no-vote-tuning --pooling-data 'sim:street?frames=1&seed=9&width=400&height=150'" +
                      " --out " + shellQuote(dir + "/m.smm"),
                  &out),
            0)
      << out;
  EXPECT_NE(out.find("appearance weight on 1 frames"), std::string::npos) << out;
  EXPECT_EQ(out.find("warning"), std::string::npos) << out;  // seed 9 is not a training frame
  const Model m = readModel(dir + "/m.smm");
  int appearance = 0;
  for (const auto& e : m.contents().experts) {
    if (e.kind != ExpertKind::kAppearance) {
      EXPECT_EQ(e.pooling_weight, 1.0f) << toString(e.kind);
      continue;
    }
    ++appearance;
    bool in_grid = false;
    for (float w : {1.0f, 1.4f, 0.7f, 2.0f, 0.5f, 0.35f, 0.25f}) in_grid = in_grid || e.pooling_weight == w;
    EXPECT_TRUE(in_grid) << e.pooling_weight;
    EXPECT_NE(out.find(std::string("appearance/") + toString(e.branch) + ": weight"), std::string::npos) << out;
  }
  EXPECT_EQ(appearance, 2);

  // Frames the model was trained on are no hold-out: the command says so (and still runs).
  ASSERT_EQ(train(kData + " --no-full-expert --no-vote-tuning --pooling-data 'sim:street?frames=2&seed=5&width=400&height=150@1:2'" +
                      " --out " + shellQuote(dir + "/overlap.smm"),
                  &out),
            0)
      << out;
  EXPECT_NE(out.find("warning: --pooling-data"), std::string::npos) << out;
}

TEST(InspectCli, ShowsWhatAModelFileHolds) {
  const std::string dir = test::tempDir("inspect-model");
  std::string out;
  ASSERT_EQ(train(kData + " --no-vote-tuning --out " + shellQuote(dir + "/m.smm"), &out), 0) << out;
  const Model m = readModel(dir + "/m.smm");
  ASSERT_EQ(test::runSemmap("inspect " + shellQuote(dir + "/m.smm") + " --json", &out), 0) << out;
  const auto j = nlohmann::json::parse(out.substr(out.find('{')));
  EXPECT_EQ(j["format_version"], Model::kFormatVersion);
  EXPECT_EQ(j["feature_set"], m.features().name());
  EXPECT_EQ(j["support_vectors"], m.numSupportVectors());
  EXPECT_EQ(j["ground_split"]["max_height_m"].get<float>(), m.ground().max_height_m);
  EXPECT_TRUE(j["vote_segmentation"]["training_accuracy"].is_null());  // --no-vote-tuning
  ASSERT_EQ(j["experts"].size(), m.contents().experts.size());
  for (std::size_t i = 0; i < m.contents().experts.size(); ++i) {
    const Expert& e = m.contents().experts[i];
    EXPECT_EQ(j["experts"][i]["kind"], toString(e.kind));
    EXPECT_EQ(j["experts"][i]["classifiers"].size(), e.classifiers.size());
    EXPECT_EQ(j["experts"][i]["pooling_weight"].get<float>(), e.pooling_weight);
  }
  ASSERT_EQ(test::runSemmap("inspect " + shellQuote(dir + "/m.smm"), &out), 0) << out;
  EXPECT_NE(out.find("semmap model, version " + std::to_string(Model::kFormatVersion)), std::string::npos) << out;
  EXPECT_NE(out.find("experts:"), std::string::npos) << out;

  // A truncated model is refused by the validating reader, with the file named.
  std::ifstream in(dir + "/m.smm", std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  std::ofstream(dir + "/cut.smm", std::ios::binary) << bytes.substr(0, bytes.size() / 2);
  EXPECT_EQ(test::runSemmap("inspect " + shellQuote(dir + "/cut.smm"), &out), 1) << out;
  EXPECT_NE(out.find("cut.smm"), std::string::npos) << out;
}

TEST(TrainCli, UsageErrorsExitWithTwo) {
  std::string out;
  EXPECT_EQ(train(kData + " --feature-set surf --out /tmp/never.smm", &out), 2) << out;
  EXPECT_NE(out.find("extgeom-hog-remission"), std::string::npos) << out;  // the error lists the sets
  EXPECT_EQ(train("--out /tmp/never.smm", &out), 2) << out;                // no --data
  for (const char* mix : {"1", "-0.1", "nan", "half"}) {
    EXPECT_EQ(train(kData + " --supplement-mix " + mix + " --out /tmp/never.smm", &out), 2) << mix << ": " << out;
    EXPECT_NE(out.find("supplement"), std::string::npos) << out;
  }
  EXPECT_FALSE(std::filesystem::exists("/tmp/never.smm"));
}

}  // namespace
}  // namespace semmap

// `semmap eval-places` end to end through the real binary: every place is scored by the model of
// the fold that left it out (the same numbers `semmap eval` gives with that fold's saved model),
// the pooled report adds the places up, the worst place is the lowest one, a SemanticKITTI root
// splits into its sequences, and what would score a place it trained on is a usage error.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <string>

#include "tests/common/test_data.hpp"

namespace semmap {
namespace {

namespace fs = std::filesystem;
using test::shellQuote;

const std::string kTraining = " --per-class 300 --calib-per-class 100 --min-samples 50 --centres 32 --centre-iterations 0";

std::string sim(int seed) { return "sim:street?frames=1&width=400&height=150&seed=" + std::to_string(seed); }

nlohmann::json readJson(const fs::path& path) {
  std::ifstream in(path);
  EXPECT_TRUE(in.good()) << path;
  return nlohmann::json::parse(in, nullptr, /*allow_exceptions=*/false);
}

TEST(EvalPlaces, EveryPlaceIsScoredByTheModelTrainedWithoutIt) {
  const fs::path dir = test::tempDir("eval-places");
  std::string out;
  const std::string places = " --data " + shellQuote(sim(61)) + " --data " + shellQuote(sim(62)) + " --data " + shellQuote(sim(63));
  ASSERT_EQ(test::runSemmap("eval-places" + places + kTraining + " --vote-segment 50,50 --min-support 50 --out " +
                                shellQuote((dir / "out").string()) + " --save-models " + shellQuote((dir / "models").string()),
                            &out),
            0)
      << out;
  EXPECT_NE(out.find("leave-one-place-out over 3 places, 3 scored"), std::string::npos) << out;
  const nlohmann::json j = readJson(dir / "out" / "report.json");
  ASSERT_TRUE(j.is_object());
  ASSERT_EQ(j.at("places").size(), 3u);

  // The pooled report counts every scored point of every place once.
  double points = 0;
  for (const auto& place : j.at("places")) points += place.at("points").get<double>();
  EXPECT_EQ(j.at("pooled").at("points").get<double>(), points);
  for (const auto& [name, pooled] : j.at("pooled").at("classes").items()) {
    double support = 0;
    for (const auto& place : j.at("places")) support += place.at("classes").at(name).at("support").get<double>();
    EXPECT_EQ(pooled.at("support").get<double>(), support) << name;
  }

  // Place 2's numbers are those of `semmap eval` with the fold's saved model on place 2 alone.
  const nlohmann::json& second = j.at("places").at(1);
  EXPECT_EQ(second.at("place"), sim(62));
  std::string eval_out;
  const fs::path fold_model = dir / "models" / (std::string("sim_street_frames_1_width_400_height_150_seed_62") + ".smm");
  ASSERT_TRUE(fs::exists(fold_model)) << fold_model;
  ASSERT_EQ(test::runSemmap("eval " + shellQuote(sim(62)) + " --model " + shellQuote(fold_model.string()) + " --out " +
                                shellQuote((dir / "eval62").string()),
                            &eval_out),
            0)
      << eval_out;
  const nlohmann::json alone = readJson(dir / "eval62" / "report.json");
  EXPECT_EQ(alone.at("points"), second.at("points"));
  EXPECT_EQ(alone.at("classes"), second.at("classes"));
  EXPECT_EQ(alone.at("voted_ground_error"), second.at("voted_ground_error"));

  // The fold that scored place 2 trained on places 1 and 3 only.
  std::ifstream log_file(dir / "out" / "training.log");
  const std::string log((std::istreambuf_iterator<char>(log_file)), std::istreambuf_iterator<char>());
  const std::size_t fold = log.find("== fold without " + sim(62));
  ASSERT_NE(fold, std::string::npos) << log;
  const std::string fold_log = log.substr(fold, log.find("== fold", fold + 1) - fold);
  EXPECT_EQ(fold_log.find("data " + sim(62)), std::string::npos) << fold_log;
  EXPECT_NE(fold_log.find("data " + sim(61)), std::string::npos) << fold_log;
  EXPECT_NE(fold_log.find("data " + sim(63)), std::string::npos) << fold_log;

  // The worst place of a class is the lowest of the places with enough support.
  for (const auto& [name, worst] : j.at("worst").at("classes").items()) {
    if (worst.at("worst_recall").is_null()) continue;
    double lowest = std::numeric_limits<double>::infinity();
    for (const auto& place : j.at("places")) {
      const auto& s = place.at("classes").at(name);
      if (s.at("support").get<double>() >= 50 && !s.at("recall").is_null()) lowest = std::min(lowest, s.at("recall").get<double>());
    }
    EXPECT_DOUBLE_EQ(worst.at("worst_recall").at("value").get<double>(), lowest) << name;
  }
  for (const char* png : {"places_meta.png", "places_classes.png", "pooled/confusion_voted_meta_recall.png"}) {
    const cv::Mat img = cv::imread((dir / "out" / png).string());
    EXPECT_FALSE(img.empty()) << png;
  }
  EXPECT_TRUE(j.at("pooled").at("iou").at("mean").is_number());
}

TEST(EvalPlaces, ASemanticKittiRootIsOnePlacePerSequence) {
  const fs::path root = fs::path(test::tempDir("eval-places-root")) / "semantic-kitti";
  fs::create_directories(root / "sequences");
  for (const char* seq : {"00", "07"})
    fs::copy(test::fixture("semantic-kitti/sequences/00"), root / "sequences" / seq, fs::copy_options::recursive);
  const fs::path out_dir = root.parent_path() / "out";
  std::string out;
  // The tiny scans have a few hundred labelled points: a synthetic frame fills the training set.
  ASSERT_EQ(test::runSemmap("eval-places --data " + shellQuote(root.string()) + " --also-train " + shellQuote(sim(64)) + kTraining +
                                " --no-vote-tuning --out " + shellQuote(out_dir.string()),
                            &out),
            0)
      << out;
  const nlohmann::json j = readJson(out_dir / "report.json");
  ASSERT_EQ(j.at("places").size(), 2u);
  EXPECT_EQ(j.at("places").at(0).at("place"), "00");
  EXPECT_EQ(j.at("places").at(1).at("place"), "07");
  EXPECT_EQ(j.at("places").at(0).at("frames"), 1);  // frame 1 of the fixture has no labels
  EXPECT_EQ(j.at("places").at(0).at("frames_without_labels"), 1);
  EXPECT_EQ(j.at("places").at(0).at("points"), j.at("places").at(1).at("points"));  // the same frames
  std::ifstream log_file(out_dir / "training.log");
  const std::string log((std::istreambuf_iterator<char>(log_file)), std::istreambuf_iterator<char>());
  EXPECT_NE(log.find("data " + root.string() + "@2:4"), std::string::npos) << log;  // the fold without 00 trains on 07

  // Each sequence has its own world frame: the root is no one map.
  const std::string map = (root.parent_path() / "m.db").string();
  EXPECT_EQ(test::runSemmap("ingest " + shellQuote(root.string()) + " --truth --map " + shellQuote(map) + " --origin 49,8,100", &out), 2)
      << out;
  EXPECT_NE(out.find("spans 2 places"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(map));
  EXPECT_EQ(test::runSemmap("ingest " + shellQuote(root.string()) + " --sequences 07 --frames 0:1 --truth --map " + shellQuote(map) + " --origin 49,8,100", &out), 0)
      << out;
}

TEST(EvalPlaces, FoldsScoresOnlyTheNamedPlaces) {
  const fs::path dir = test::tempDir("eval-places-folds");
  std::string out;
  ASSERT_EQ(test::runSemmap("eval-places --data " + shellQuote(sim(61)) + " --data " + shellQuote(sim(62)) + " --data " + shellQuote(sim(63)) +
                                " --folds " + shellQuote(sim(63)) + kTraining + " --no-vote-tuning --out " + shellQuote(dir.string()),
                            &out),
            0)
      << out;
  EXPECT_NE(out.find("over 3 places, 1 scored"), std::string::npos) << out;
  const nlohmann::json j = readJson(dir / "report.json");
  ASSERT_EQ(j.at("places").size(), 1u);
  EXPECT_EQ(j.at("places").at(0).at("place"), sim(63));
  EXPECT_EQ(j.at("pooled").at("points"), j.at("places").at(0).at("points"));
  std::ifstream log_file(dir / "training.log");
  const std::string log((std::istreambuf_iterator<char>(log_file)), std::istreambuf_iterator<char>());
  EXPECT_NE(log.find("data " + sim(61)), std::string::npos) << log;  // the other places still train
  EXPECT_NE(log.find("data " + sim(62)), std::string::npos) << log;
  EXPECT_EQ(log.find("== fold without " + sim(61)), std::string::npos) << log;
}

TEST(EvalPlaces, UsageErrors) {
  std::string out;
  EXPECT_EQ(test::runSemmap("eval-places --data " + shellQuote(sim(61)) + kTraining, &out), 2) << out;
  EXPECT_NE(out.find("at least two places"), std::string::npos) << out;
  EXPECT_EQ(test::runSemmap("eval-places --data " + shellQuote(sim(61)) + " --data " + shellQuote(sim(62)) + " --pooling-data " +
                                shellQuote(sim(62)) + kTraining,
                            &out),
            2)
      << out;
  EXPECT_NE(out.find("overlaps place"), std::string::npos) << out;
  EXPECT_EQ(test::runSemmap("eval-places --data " + shellQuote(sim(61)) + " --data " + shellQuote(sim(62)) + " --also-train " +
                                shellQuote(sim(61)) + kTraining,
                            &out),
            2)
      << out;
  EXPECT_NE(out.find("every fold trains on it"), std::string::npos) << out;
  EXPECT_EQ(test::runSemmap("eval-places --data " + shellQuote(sim(61)) + " --data " + shellQuote(sim(62)) + " --vote-segment 0,50", &out), 2)
      << out;
  EXPECT_EQ(test::runSemmap("eval-places --data " + shellQuote(sim(61)) + " --data " + shellQuote(sim(62)) + " --folds nowhere", &out), 2)
      << out;
  EXPECT_NE(out.find("no place 'nowhere'"), std::string::npos) << out;
  EXPECT_EQ(test::runSemmap("eval-places --help", &out), 0);
  EXPECT_NE(out.find("--also-train"), std::string::npos) << out;
}

}  // namespace
}  // namespace semmap

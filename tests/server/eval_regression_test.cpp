// Accuracy regression of the shipped model: `semmap eval --json` on (1) a semmap log recorded at
// test time from a fixed synthetic street seed, (1b) four other synthetic seeds pooled, and (2) real frames held out of training
// (SemanticKITTI sequence 00, CamVid holdouts; skipped without ../shared), compared with baselines
// committed in tests/data/baselines/. A class's precision or recall dropping by more than the
// baseline's stated tolerance fails; improvements pass (and are printed, so the baseline can be
// raised). Regenerate a baseline with the command stored in it.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "tests/common/test_data.hpp"

namespace semmap {
namespace {

using test::semmapBinary;
using test::shellQuote;

/// Runs a command, returns its exit status; stdout goes to `out_file`.
int run(const std::string& command, const std::string& out_file) {
  const std::string full = command + " > " + shellQuote(out_file) + " 2> " + shellQuote(out_file + ".err");
  return std::system(full.c_str());
}

nlohmann::json readJson(const std::string& path) {
  std::ifstream in(path);
  EXPECT_TRUE(in.good()) << "cannot read " << path;
  return nlohmann::json::parse(in, nullptr, /*allow_exceptions=*/false);
}

nlohmann::json evalJson(const std::string& data, const std::string& tag, const std::string& extra = "") {
  const std::string dir = test::tempDir(tag);
  const std::string out = dir + "/eval.json";
  const std::string model = test::sourceDir() + "/models/default.smm";
  const int status = run(shellQuote(semmapBinary()) + " eval " + shellQuote(data) + " --model " + shellQuote(model) + " --json" + extra, out);
  EXPECT_EQ(status, 0) << "semmap eval failed; see " << out << ".err";
  return readJson(out);
}

/// Every baseline class with enough support must keep its precision and recall within the
/// tolerance; supports must match exactly (else the data, not the model, changed).
void compareWithBaseline(const nlohmann::json& now, const nlohmann::json& base, const std::string& what) {
  ASSERT_TRUE(now.is_object()) << what << ": no JSON from semmap eval";
  const double tol = base.at("regression").at("tolerance").get<double>();
  const double min_support = base.at("regression").at("min_support").get<double>();
  EXPECT_EQ(now.at("frames"), base.at("frames")) << what;
  const double ge_now = now.at("ground_error").get<double>(), ge_base = base.at("ground_error").get<double>();
  EXPECT_LE(ge_now, ge_base + tol) << what << ": ground / non-ground error rose";
  if (base.contains("voted_ground_error")) {
    EXPECT_LE(now.at("voted_ground_error").get<double>(), base.at("voted_ground_error").get<double>() + tol)
        << what << ": voted ground / non-ground error rose";
  }
  for (const char* table : {"classes", "pointwise", "meta"}) {
    for (const auto& [name, b] : base.at(table).items()) {
      if (b.at("support").get<double>() < min_support) continue;
      ASSERT_TRUE(now.at(table).contains(name)) << what << ": " << table << "." << name << " missing";
      const auto& n = now.at(table).at(name);
      EXPECT_EQ(n.at("support").get<double>(), b.at("support").get<double>())
          << what << ": " << table << "." << name << " support changed: the data changed, regenerate the baseline ("
          << base.at("regression").at("regenerate").get<std::string>() << ")";
      for (const char* m : {"precision", "recall"}) {
        if (b.at(m).is_null()) continue;
        ASSERT_FALSE(n.at(m).is_null()) << what << ": " << table << "." << name << "." << m << " became undefined";
        const double vn = n.at(m).get<double>(), vb = b.at(m).get<double>();
        EXPECT_GE(vn, vb - tol) << what << ": " << table << "." << name << "." << m << " fell from " << vb << " to " << vn;
        if (vn > vb + tol) std::cout << what << ": " << table << "." << name << "." << m << " improved " << vb << " -> " << vn << "\n";
      }
    }
  }
}

TEST(EvalRegression, SyntheticLogMatchesBaseline) {
  const nlohmann::json base = readJson(test::fixture("baselines/eval_sim_street.json"));
  ASSERT_TRUE(base.is_object());
  const std::string dir = test::tempDir("eval-regression-log");
  const std::string log = dir + "/street.semlog";
  const std::string uri = base.at("regression").at("source").get<std::string>();
  ASSERT_EQ(run(shellQuote(semmapBinary()) + " record " + shellQuote(uri) + " --out " + shellQuote(log), dir + "/record.txt"), 0)
      << "semmap record failed; see " << dir << "/record.txt.err";
  const std::string figures = dir + "/figures";
  compareWithBaseline(evalJson(log, "eval-regression-sim", " --out " + shellQuote(figures)), base, "synthetic log");
  // The figures of --out are real PNGs.
  for (const char* f : {"roc.png", "confusion_voted_classes_precision.png", "confusion_voted_meta_recall.png"}) {
    std::ifstream png(figures + "/" + f, std::ios::binary);
    char magic[8] = {};
    png.read(magic, 8);
    EXPECT_EQ(std::string(magic + 1, 3), "PNG") << f;
  }
  const nlohmann::json report = readJson(figures + "/report.json");
  EXPECT_TRUE(report.is_object() && report.contains("timing_ms"));
}

TEST(EvalRegression, FreshSyntheticSeedsPooledMatchBaseline) {
  // Generalisation, not one scene: four seeds no session chose anything on, in one report.
  const nlohmann::json base = readJson(test::fixture("baselines/eval_sim_fresh_seeds.json"));
  ASSERT_TRUE(base.is_object());
  const auto& sources = base.at("regression").at("sources");
  ASSERT_GE(sources.size(), 2u);
  std::string also;
  for (std::size_t i = 1; i < sources.size(); ++i) also += " --also " + shellQuote(sources[i].get<std::string>());
  compareWithBaseline(evalJson(sources[0].get<std::string>(), "eval-regression-fresh", also), base, "fresh synthetic seeds");
}

TEST(EvalRegression, AlsoPoolsSourcesIntoOneReport) {
  const std::string a = "sim:street?frames=1&seed=3", b = "sim:street?frames=1&seed=4";
  const nlohmann::json ja = evalJson(a, "eval-also-a"), jb = evalJson(b, "eval-also-b");
  const nlohmann::json pooled = evalJson(a, "eval-also-ab", " --also " + shellQuote(b));
  ASSERT_TRUE(ja.is_object() && jb.is_object() && pooled.is_object());
  EXPECT_EQ(pooled.at("frames").get<int>(), ja.at("frames").get<int>() + jb.at("frames").get<int>());
  EXPECT_DOUBLE_EQ(pooled.at("points").get<double>(), ja.at("points").get<double>() + jb.at("points").get<double>());
  EXPECT_EQ(pooled.at("sources"), nlohmann::json({a, b}));
  // Every class's support and predicted count add up, and so do the ground errors' counts.
  for (const auto& [name, c] : pooled.at("classes").items()) {
    auto count = [&](const nlohmann::json& j, const char* what) {
      return j.at("classes").contains(name) ? j.at("classes").at(name).at(what).get<double>() : 0.0;
    };
    EXPECT_DOUBLE_EQ(c.at("support").get<double>(), count(ja, "support") + count(jb, "support")) << name;
    EXPECT_DOUBLE_EQ(c.at("predicted").get<double>(), count(ja, "predicted") + count(jb, "predicted")) << name;
  }
  const double wrong = ja.at("voted_ground_error").get<double>() * ja.at("points").get<double>() +
                       jb.at("voted_ground_error").get<double>() * jb.at("points").get<double>();
  EXPECT_NEAR(pooled.at("voted_ground_error").get<double>() * pooled.at("points").get<double>(), wrong, 1e-6);
  // A source that does not open fails the run before anything is scored.
  const std::string dir = test::tempDir("eval-also-bad");
  EXPECT_NE(run(shellQuote(semmapBinary()) + " eval " + shellQuote(a) + " --also " + shellQuote(dir + "/missing") + " --json", dir + "/out"), 0);
}

TEST(EvalRegression, RealHeldOutFramesMatchBaseline) {
  SEMMAP_SHARED_OR_SKIP(shared, "");
  for (const char* name : {"eval_semantic_kitti_holdout.json", "eval_camvid_holdout.json"}) {
    const nlohmann::json base = readJson(test::fixture(std::string("baselines/") + name));
    ASSERT_TRUE(base.is_object()) << name;
    const std::string data = shared + "/" + base.at("regression").at("source").get<std::string>();
    compareWithBaseline(evalJson(data, "eval-regression-real"), base, name);
  }
}

}  // namespace
}  // namespace semmap

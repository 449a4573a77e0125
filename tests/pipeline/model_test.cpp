#include "pipeline/model.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <sstream>

#include "pipeline/crc32.hpp"
#include "pipeline/error.hpp"

namespace semmap {
namespace {

const ClassSet& cs() { return ClassSet::defaultSet(); }
ClassId id(const char* name) { return *cs().find(name); }

// ---- handcrafted experts with constant outputs: exact arithmetic checks -----------------------

/// A classifier whose calibrated probability is `p` for every input: decision value = bias =
/// logit(p) and Platt (A, B) = (-1, 0).
void addConstant(Expert& e, ClassId target, double p, std::optional<ClassId> refines = std::nullopt) {
  TargetClassifier c;
  c.target = target;
  c.refines = refines;
  c.platt = PlattSigmoid{-1.0, 0.0};
  c.params = SvmParams{1.0, 1.0};
  e.classifiers.push_back(c);
  RbfFunction f;
  f.gamma = 1.0;
  f.bias = std::log(p / (1.0 - p));
  f.weight = Eigen::VectorXd::Zero(1);
  e.exact.functions.push_back(f);
}

Expert constantExpert(ExpertKind kind, Branch branch, std::vector<int> columns) {
  Expert e;
  e.kind = kind;
  e.branch = branch;
  e.columns = std::move(columns);
  const auto d = static_cast<Eigen::Index>(e.columns.size());
  e.scaling.offset = Eigen::VectorXf::Zero(d);
  e.scaling.scale = Eigen::VectorXf::Ones(d);
  e.exact.basis = SampleMatrix::Zero(1, d);
  return e;
}

FeatureMatrix zeros(Eigen::Index n) { return FeatureMatrix::Zero(n, feature_col::kFullDims); }

TEST(Model, DefaultModelIsUniformOverTheBranch) {
  const Model m;
  const auto p = m.posteriors(zeros(2), true, {1, 0});
  const auto ground = cs().groundLeaves(), other = cs().nonGroundLeaves();
  for (ClassId l : ground) EXPECT_FLOAT_EQ(p(0, l.value), 1.0f / static_cast<float>(ground.size()));
  for (ClassId l : other) EXPECT_FLOAT_EQ(p(0, l.value), 0.0f);
  for (ClassId l : other) EXPECT_FLOAT_EQ(p(1, l.value), 1.0f / static_cast<float>(other.size()));
}

TEST(Model, OneExpertGivesItsNormalisedOneVsAllPosterior) {
  ModelContents c;
  Expert g = constantExpert(ExpertKind::kGeometry, Branch::kGround, {0, 3});
  addConstant(g, id("tarmac"), 0.6);
  addConstant(g, id("grass"), 0.2);
  c.experts.push_back(g);
  const Model m = Model::fromContents(c);
  const auto p = m.posteriors(zeros(1), false, {1});
  EXPECT_NEAR(p(0, id("tarmac").value), 0.75, 1e-5);
  EXPECT_NEAR(p(0, id("grass").value), 0.25, 1e-5);
  EXPECT_EQ(p(0, id("pavement").value), 0.0f);  // never seen by the expert
  EXPECT_NEAR(p.row(0).sum(), 1.0, 1e-5);
}

TEST(Model, CoarseTargetIsNotPenalisedForItsLeaves) {
  // Geometry knows only `wall` (SemanticKITTI labels buildings that coarsely).
  ModelContents c;
  Expert g = constantExpert(ExpertKind::kGeometry, Branch::kNonGround, {0, 1, 2, 3});
  addConstant(g, id("wall"), 0.5);
  addConstant(g, id("foliage"), 0.3);
  addConstant(g, id("vehicle"), 0.2);
  c.experts.push_back(g);
  const Model m = Model::fromContents(c);
  const auto p = m.posteriors(zeros(1), false, {0});
  Eigen::Index best;
  p.row(0).maxCoeff(&best);
  EXPECT_TRUE(cs().covers(id("wall"), ClassId(static_cast<std::uint8_t>(best))));
  EXPECT_NEAR(p.row(0).sum(), 1.0, 1e-5);
  EXPECT_GT(p(0, id("foliage").value), p(0, id("vehicle").value));
}

TEST(Model, RefinementSharesTheCoarseMass) {
  ModelContents c;
  Expert a = constantExpert(ExpertKind::kAppearance, Branch::kNonGround, {6, 7});
  addConstant(a, id("wall"), 0.6);
  addConstant(a, id("foliage"), 0.2);
  addConstant(a, id("brick_wall"), 0.8, id("wall"));
  addConstant(a, id("stone_wall"), 0.2, id("wall"));
  c.experts.push_back(a);
  const Model m = Model::fromContents(c);
  const auto p = m.posteriors(zeros(1), true, {0});
  // q(brick) = 0.75 · (2/4 · 0.8) = 0.3, q(stone) = 0.075, unrefined concrete/rendered 0.1875;
  // decision scaling lifts the wall group so its best leaf carries 0.75, then rows sum to 1.
  Eigen::Index best;
  p.row(0).maxCoeff(&best);
  EXPECT_EQ(best, id("brick_wall").value);
  EXPECT_GT(p(0, id("brick_wall").value), p(0, id("concrete_wall").value));
  EXPECT_GT(p(0, id("concrete_wall").value), p(0, id("stone_wall").value));
  EXPECT_NEAR(p.row(0).sum(), 1.0, 1e-5);
}

TEST(Model, ExpertsCombineAsAProductOfLikelihoods) {
  ModelContents c;
  Expert g = constantExpert(ExpertKind::kGeometry, Branch::kGround, {0});
  addConstant(g, id("tarmac"), 0.5);
  addConstant(g, id("pavement"), 0.5);
  addConstant(g, id("grass"), 0.5);  // geometry cannot tell them apart
  Expert a = constantExpert(ExpertKind::kAppearance, Branch::kGround, {6});
  addConstant(a, id("tarmac"), 0.8);
  addConstant(a, id("pavement"), 0.2);  // appearance never saw grass
  c.experts = {g, a};
  const Model m = Model::fromContents(c);
  const auto p = m.posteriors(zeros(1), true, {1});
  // λ_G = 1 everywhere (uniform / uniform prior); λ_A = (0.8, 0.2)/(1/2) and 1 for grass;
  // prior = mean of priors: tarmac/pavement (1/3 + 1/2)/2, grass 1/3.
  const double t = 1.6 * (5.0 / 12), pv = 0.4 * (5.0 / 12), gr = 1.0 / 3;
  EXPECT_NEAR(p(0, id("tarmac").value), t / (t + pv + gr), 1e-5);
  EXPECT_NEAR(p(0, id("grass").value), gr / (t + pv + gr), 1e-5);
  // Without appearance only geometry speaks.
  const auto q = m.posteriors(zeros(1), false, {1});
  EXPECT_NEAR(q(0, id("tarmac").value), 1.0 / 3, 1e-5);
}

/// Geometry: wall 0.6, vehicle 0.4. Appearance: wall 0.2 (refined: brick 0.9, stone 0.1),
/// vehicle 0.8, with pooling weight `w`.
Model pooledModel(float w) {
  ModelContents c;
  Expert g = constantExpert(ExpertKind::kGeometry, Branch::kNonGround, {0});
  addConstant(g, id("wall"), 0.6);
  addConstant(g, id("vehicle"), 0.4);
  Expert a = constantExpert(ExpertKind::kAppearance, Branch::kNonGround, {6});
  addConstant(a, id("wall"), 0.2);
  addConstant(a, id("vehicle"), 0.8);
  addConstant(a, id("brick_wall"), 0.9, id("wall"));
  addConstant(a, id("stone_wall"), 0.1, id("wall"));
  a.pooling_weight = w;
  c.experts = {g, a};
  return Model::fromContents(c);
}

TEST(Model, PoolingWeightTempersAnExpertsTargetsNotItsRefinement) {
  const auto plain = pooledModel(1.0f).posteriors(zeros(1), true, {0});
  const auto tempered = pooledModel(0.25f).posteriors(zeros(1), true, {0});
  Eigen::Index best;
  plain.row(0).maxCoeff(&best);
  EXPECT_EQ(best, id("vehicle").value);  // appearance's 0.8 against 0.2 outweighs geometry's 0.6 / 0.4
  tempered.row(0).maxCoeff(&best);
  EXPECT_EQ(best, id("brick_wall").value);  // tempered, geometry's wall wins
  // Likelihoods (prior 1/2 per target, 1/8 per wall leaf): geometry vehicle 0.8, wall leaves 1.2;
  // appearance's target factor (q(t) / ½)^w — vehicle 1.6^w, wall 0.4^w — times its share of
  // the wall leaves × 4: brick 1.8, stone 0.2, concrete and rendered 1 each.
  const double w = 0.25, wall = std::pow(0.4, w);
  const double vehicle = 0.5 * 0.8 * std::pow(1.6, w);
  const double brick = 0.125 * 1.2 * wall * 1.8, stone = 0.125 * 1.2 * wall * 0.2, other = 0.125 * 1.2 * wall;
  const double lift = (brick + stone + 2 * other) / brick;  // decision scaling of the wall group
  const double total = vehicle + lift * (brick + stone + 2 * other);
  EXPECT_NEAR(tempered(0, id("vehicle").value), vehicle / total, 1e-5);
  EXPECT_NEAR(tempered(0, id("brick_wall").value), lift * brick / total, 1e-5);
  // The refinement's shares are untouched: brick / stone = 0.9 / 0.1 either way.
  for (const auto* p : {&plain, &tempered})
    EXPECT_NEAR((*p)(0, id("brick_wall").value) / (*p)(0, id("stone_wall").value), 9.0, 1e-3);
  // An expert that speaks alone ignores its weight.
  ModelContents alone = pooledModel(0.25f).contents();
  alone.experts.erase(alone.experts.begin());
  ModelContents alone_plain = alone;
  alone_plain.experts[0].pooling_weight = 1.0f;
  EXPECT_TRUE(Model::fromContents(alone).posteriors(zeros(1), true, {0}).isApprox(
      Model::fromContents(alone_plain).posteriors(zeros(1), true, {0})));
}

TEST(Model, AppearanceOnlyUsesTheSplitter) {
  ModelContents c;
  Expert s = constantExpert(ExpertKind::kSplitter, Branch::kAll, {6});
  addConstant(s, id("ground"), 0.9);
  Expert ag = constantExpert(ExpertKind::kAppearance, Branch::kGround, {6});
  addConstant(ag, id("tarmac"), 0.7);
  addConstant(ag, id("grass"), 0.3);
  Expert an = constantExpert(ExpertKind::kAppearance, Branch::kNonGround, {6});
  addConstant(an, id("vehicle"), 0.5);
  addConstant(an, id("foliage"), 0.5);
  c.experts = {s, ag, an};
  const Model m = Model::fromContents(c);
  const auto p = m.posteriors(zeros(1), Evidence::kAppearanceOnly, {});
  EXPECT_NEAR(p(0, id("tarmac").value), 0.9 * 0.7, 1e-5);
  EXPECT_NEAR(p(0, id("vehicle").value), 0.1 * 0.5, 1e-5);
  EXPECT_NEAR(p.row(0).sum(), 1.0, 1e-5);
}

TEST(Model, RejectsInconsistentContents) {
  ModelContents c;
  Expert g = constantExpert(ExpertKind::kGeometry, Branch::kNonGround, {0});
  addConstant(g, id("wall"), 0.5);
  addConstant(g, id("brick_wall"), 0.5);  // overlaps `wall` at the top level
  c.experts = {g};
  try {
    Model::fromContents(c);
    FAIL() << "overlapping targets accepted";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kInvalidArgument);
    EXPECT_NE(std::string(e.what()).find("overlap"), std::string::npos);
  }
  Expert bad = constantExpert(ExpertKind::kGeometry, Branch::kGround, {3, 0});  // not ascending
  addConstant(bad, id("tarmac"), 0.5);
  c.experts = {bad};
  EXPECT_THROW(Model::fromContents(c), Error);
  Expert wrong_branch = constantExpert(ExpertKind::kGeometry, Branch::kGround, {0});
  addConstant(wrong_branch, id("vehicle"), 0.5);
  c.experts = {wrong_branch};
  EXPECT_THROW(Model::fromContents(c), Error);
}

// ---- a trained model on synthetic clusters -----------------------------------------------------

/// Rows of a class: Gaussian around a class-specific mean in every column.
FeatureMatrix clusterRows(ClassId leaf, int n, std::mt19937& rng) {
  std::normal_distribution<float> noise(0.0f, 0.08f);
  FeatureMatrix x(n, feature_col::kFullDims);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < feature_col::kFullDims; ++j) {
      const float mean = static_cast<float>((leaf.value * 37 + j * 11) % 17) / 17.0f;
      x(i, j) = mean + noise(rng);
    }
  return x;
}

Expert trainedExpert(ExpertKind kind, Branch branch, const std::vector<int>& columns, const std::vector<ClassId>& targets,
                     std::mt19937& rng) {
  Expert e;
  e.kind = kind;
  e.branch = branch;
  e.columns = columns;
  const int per = 60;
  SampleMatrix x(per * static_cast<int>(targets.size()), static_cast<Eigen::Index>(columns.size()));
  std::vector<int> label;
  for (std::size_t t = 0; t < targets.size(); ++t) {
    const FeatureMatrix rows = clusterRows(targets[t], per, rng);
    for (int i = 0; i < per; ++i) {
      for (std::size_t j = 0; j < columns.size(); ++j)
        x(static_cast<Eigen::Index>(t) * per + i, static_cast<Eigen::Index>(j)) = rows(i, columns[j]);
      label.push_back(static_cast<int>(t));
    }
  }
  e.scaling = FeatureScaling::fit(x);
  e.scaling.apply(x);
  std::vector<TrainedSvm> svms;
  for (std::size_t t = 0; t < targets.size(); ++t) {
    std::vector<std::uint8_t> y(label.size());
    for (std::size_t i = 0; i < y.size(); ++i) y[i] = label[i] == static_cast<int>(t);
    svms.push_back(trainRbfSvm(x, y, SvmParams{4.0, 0.5}));
    const Eigen::MatrixXd f = makeExactBank(x, {svms.back()}).evaluateExact(x);
    std::vector<double> fv(f.data(), f.data() + f.rows());
    TargetClassifier c;
    c.target = targets[t];
    c.platt = fitPlatt(fv, y).sigmoid;
    c.params = SvmParams{4.0, 0.5};
    e.classifiers.push_back(c);
  }
  e.exact = makeExactBank(x, svms);
  ReducedSetOptions reduce;
  reduce.centres = 24;
  e.fast = reduceBank(e.exact, reduce);
  return e;
}

Model syntheticModel() {
  std::mt19937 rng(11);
  ModelContents c;
  c.ground = GroundSplit{0.25f, 0.85f, 0.02f};
  c.provenance = ModelProvenance{"2024-01-01T00:00:00Z", "test", "synthetic clusters", "test"};
  c.experts.push_back(trainedExpert(ExpertKind::kGeometry, Branch::kGround, {0, 1, 2, 3}, {id("tarmac"), id("grass")}, rng));
  c.experts.push_back(
      trainedExpert(ExpertKind::kAppearance, Branch::kNonGround, {4, 5, 6, 7, 8}, {id("brick_wall"), id("foliage"), id("vehicle")}, rng));
  return Model::fromContents(c);
}

TEST(Model, TrainedExpertsClassifyTheirClusters) {
  const Model m = syntheticModel();
  std::mt19937 rng(99);
  int correct_exact = 0, agree = 0, n = 0;
  for (ClassId truth : {id("tarmac"), id("grass"), id("brick_wall"), id("foliage"), id("vehicle")}) {
    const FeatureMatrix x = clusterRows(truth, 40, rng);
    const std::vector<std::uint8_t> ground(40, cs().info(truth).is_ground ? 1 : 0);
    ClassifyOptions exact;
    exact.kernel = ClassifyOptions::Kernel::kExact;
    const auto pe = m.posteriors(x, true, ground, exact);
    const auto pf = m.posteriors(x, true, ground);
    for (Eigen::Index i = 0; i < x.rows(); ++i, ++n) {
      Eigen::Index be, bf;
      pe.row(i).maxCoeff(&be);
      pf.row(i).maxCoeff(&bf);
      correct_exact += be == truth.value;
      agree += be == bf;
      EXPECT_NEAR(pe.row(i).sum(), 1.0, 1e-4);
    }
  }
  EXPECT_GT(static_cast<double>(correct_exact) / n, 0.9);
  EXPECT_GT(static_cast<double>(agree) / n, 0.95);
}

// ---- the file ----------------------------------------------------------------------------------

std::string bytesOf(const Model& m) {
  std::ostringstream out;
  m.write(out);
  return out.str();
}

Model readBytes(const std::string& bytes) {
  std::istringstream in(bytes);
  return Model::read(in, "test.smm");
}

TEST(ModelFile, RoundTripIsExact) {
  const Model m = syntheticModel();
  const std::string bytes = bytesOf(m);
  const Model back = readBytes(bytes);
  EXPECT_EQ(bytesOf(back), bytes);
  EXPECT_EQ(back.classes(), m.classes());
  EXPECT_EQ(back.ground().max_height_m, m.ground().max_height_m);
  EXPECT_EQ(back.provenance().data_summary, "synthetic clusters");
  EXPECT_EQ(back.numSupportVectors(), m.numSupportVectors());
  std::mt19937 rng(5);
  const FeatureMatrix x = clusterRows(id("foliage"), 10, rng);
  const std::vector<std::uint8_t> g(10, 0);
  EXPECT_EQ((back.posteriors(x, true, g) - m.posteriors(x, true, g)).cwiseAbs().maxCoeff(), 0.0f);
}

void expectCorrupt(const std::string& bytes, const std::string& what) {
  try {
    readBytes(bytes);
    ADD_FAILURE() << what << ": accepted";
  } catch (const Error& e) {
    EXPECT_TRUE(e.kind() == ErrorKind::kCorrupt || e.kind() == ErrorKind::kUnsupported) << what << ": " << e.what();
    EXPECT_EQ(e.where().rfind("test.smm", 0), 0u) << e.what();
  }
}

TEST(ModelFile, EveryTruncationIsAnError) {
  const std::string bytes = bytesOf(syntheticModel());
  for (std::size_t n = 0; n < bytes.size(); ++n) expectCorrupt(bytes.substr(0, n), "truncated to " + std::to_string(n));
}

TEST(ModelFile, FlippedBytesAreCaught) {
  const std::string bytes = bytesOf(syntheticModel());
  for (std::size_t i = 0; i < bytes.size(); i += 7) {
    std::string bad = bytes;
    bad[i] = static_cast<char>(bad[i] ^ 0x10);
    expectCorrupt(bad, "byte " + std::to_string(i) + " flipped");
  }
}

TEST(ModelFile, HostileFieldsWithValidChecksumNeverCrash) {
  // Overwrite 4 bytes at every payload offset with huge counts / NaN bit patterns and re-sign
  // the payload: the reader must throw Error or return a valid model, never crash or allocate
  // without bound.
  const std::string bytes = bytesOf(syntheticModel());
  const std::size_t h = model_file::kHeaderSize;
  int accepted = 0, rejected = 0;
  for (std::uint32_t pattern : {0xFFFFFFFFu, 0x7FC00000u, 0x40000000u}) {
    for (std::size_t at = h; at + 4 <= bytes.size(); ++at) {
      std::string bad = bytes;
      for (int k = 0; k < 4; ++k) bad[at + static_cast<std::size_t>(k)] = static_cast<char>(pattern >> (8 * k));
      const std::uint32_t crc = crc32(std::string_view(bad).substr(h));
      for (int k = 0; k < 4; ++k) bad[h - 4 + static_cast<std::size_t>(k)] = static_cast<char>(crc >> (8 * k));
      try {
        const Model m = readBytes(bad);
        ++accepted;  // e.g. a changed weight: still a consistent model
        std::mt19937 rng(1);
        const auto p = m.posteriors(clusterRows(id("tarmac"), 2, rng), true, {1, 0});
        EXPECT_TRUE(p.allFinite()) << "offset " << at;
      } catch (const Error& e) {
        ++rejected;
        EXPECT_EQ(e.kind(), ErrorKind::kCorrupt) << "offset " << at << ": " << e.what();
      }
    }
  }
  EXPECT_GT(rejected, 0);
  EXPECT_GT(accepted, 0);
}

TEST(ModelFile, HeaderChecks) {
  const std::string bytes = bytesOf(syntheticModel());
  std::string bad = bytes;
  bad[0] = 'X';
  expectCorrupt(bad, "magic");
  bad = bytes;
  bad[8] = 9;  // version 9
  try {
    readBytes(bad);
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kUnsupported);
  }
  bad = bytes;
  for (int k = 0; k < 8; ++k) bad[12 + static_cast<std::size_t>(k)] = static_cast<char>(0xFF);  // payload size 2^64-1
  expectCorrupt(bad, "huge payload size");
}

/// The same model as an older format wrote it: version 3 has no pooling weights (one f32 per
/// expert at the end), version 2 no vote segmentation either (12 bytes after
/// ground.low_height_m), version 1 neither ground.low_height_m (after ground.training_error).
std::string asVersion(const std::string& current, std::uint32_t version) {
  const std::size_t n_experts = readBytes(current).contents().experts.size();
  const auto u32At = [&](std::size_t at) {
    std::uint32_t v = 0;
    for (int i = 0; i < 4; ++i) v |= static_cast<std::uint32_t>(static_cast<unsigned char>(current[at + static_cast<std::size_t>(i)])) << (8 * i);
    return v;
  };
  const auto putU32 = [](std::string& b, std::size_t at, std::uint32_t v) {
    for (int i = 0; i < 4; ++i) b[at + static_cast<std::size_t>(i)] = static_cast<char>(v >> (8 * i));
  };
  std::string payload = current.substr(model_file::kHeaderSize);
  payload.erase(payload.size() - 4 * n_experts);  // pooling weights
  const std::size_t low_at = 4 + u32At(model_file::kHeaderSize) + 1 + 3 * 4;  // class set, kind, three f32
  if (version < 3) payload.erase(low_at + 4, 12);  // segmentation k, min size, training accuracy
  if (version < 2) payload.erase(low_at, 4);
  std::string old = current.substr(0, model_file::kHeaderSize) + payload;
  putU32(old, 8, version);
  for (int i = 0; i < 8; ++i) old[12 + static_cast<std::size_t>(i)] = static_cast<char>(static_cast<std::uint64_t>(payload.size()) >> (8 * i));
  putU32(old, 20, crc32(payload));
  return old;
}

TEST(ModelFile, VersionOneFilesStillReadWithThePapersGroundRule) {
  ModelContents c = syntheticModel().contents();
  c.ground.low_height_m = 0.05f;
  const Model with_band = Model::fromContents(c);
  const std::string v3 = bytesOf(with_band);
  EXPECT_EQ(readBytes(v3).ground().low_height_m, 0.05f);
  EXPECT_EQ(readBytes(asVersion(v3, 2)).ground().low_height_m, 0.05f);
  const Model v1 = readBytes(asVersion(v3, 1));
  EXPECT_TRUE(std::isinf(v1.ground().low_height_m) && v1.ground().low_height_m < 0);
  EXPECT_EQ(v1.ground().max_height_m, with_band.ground().max_height_m);
  EXPECT_EQ(v1.numSupportVectors(), with_band.numSupportVectors());
  EXPECT_TRUE(v1.ground().isGround(0.01f, 0.99f));
  EXPECT_FALSE(v1.ground().isGround(0.01f, 0.1f));     // a kerb face: non-ground by the paper's rule
  EXPECT_TRUE(with_band.ground().isGround(0.01f, 0.1f));  // ground below the low band
}

TEST(ModelFile, GroundLowBandMustLieBelowTheHeightThreshold) {
  for (const float bad : {std::nanf(""), 0.3f, std::numeric_limits<float>::infinity()}) {
    ModelContents c = syntheticModel().contents();
    c.ground.low_height_m = bad;  // max_height_m is 0.25
    EXPECT_THROW(Model::fromContents(c), Error) << bad;
  }
}

TEST(ModelFile, VoteSegmentationRoundTripsAndOlderFilesGetTheFormerDefaults) {
  ModelContents c = syntheticModel().contents();
  c.segmentation = VoteSegmentation{50.0f, 20, 0.854f};
  const std::string v3 = bytesOf(Model::fromContents(c));
  const Model back = readBytes(v3);
  EXPECT_EQ(back.segmentation().k, 50.0f);
  EXPECT_EQ(back.segmentation().min_size_px, 20u);
  EXPECT_EQ(back.segmentation().training_accuracy, 0.854f);
  for (std::uint32_t version : {1u, 2u}) {
    const Model old = readBytes(asVersion(v3, version));
    EXPECT_EQ(old.segmentation().k, 300.0f) << version;  // the segmentation every model used before
    EXPECT_EQ(old.segmentation().min_size_px, 50u) << version;
    EXPECT_TRUE(std::isnan(old.segmentation().training_accuracy)) << version;
  }
  // An untuned model (NaN accuracy) round-trips too.
  EXPECT_TRUE(std::isnan(readBytes(bytesOf(syntheticModel())).segmentation().training_accuracy));
}

TEST(ModelFile, PoolingWeightsRoundTripAndOlderFilesGetOne) {
  ModelContents c = syntheticModel().contents();
  c.experts[1].pooling_weight = 0.35f;
  const std::string current = bytesOf(Model::fromContents(c));
  EXPECT_EQ(readBytes(current).contents().experts[1].pooling_weight, 0.35f);
  EXPECT_EQ(readBytes(current).contents().experts[0].pooling_weight, 1.0f);
  for (std::uint32_t version : {1u, 2u, 3u})
    for (const auto& e : readBytes(asVersion(current, version)).contents().experts) EXPECT_EQ(e.pooling_weight, 1.0f) << version;
  for (const float bad : {0.0f, -0.5f, 4.5f, std::nanf(""), std::numeric_limits<float>::infinity()}) {
    ModelContents h = syntheticModel().contents();
    h.experts[0].pooling_weight = bad;
    EXPECT_THROW(Model::fromContents(h), Error) << bad;
    // The same value in a file with a valid checksum: a corrupt-file error, not a model.
    std::string bytes = bytesOf(syntheticModel());
    const std::size_t at = bytes.size() - 8;  // expert 0's weight: the last two f32 are the weights
    std::memcpy(bytes.data() + at, &bad, 4);
    std::string payload = bytes.substr(model_file::kHeaderSize);
    const std::uint32_t crc = crc32(payload);
    for (int i = 0; i < 4; ++i) bytes[20 + static_cast<std::size_t>(i)] = static_cast<char>(crc >> (8 * i));
    expectCorrupt(bytes, "hostile pooling weight");
  }
}

TEST(ModelFile, HostileVoteSegmentationIsRefused) {
  for (const VoteSegmentation bad : {VoteSegmentation{0.0f, 50, 0.5f}, VoteSegmentation{std::nanf(""), 50, 0.5f},
                                     VoteSegmentation{std::numeric_limits<float>::infinity(), 50, 0.5f},
                                     VoteSegmentation{300.0f, 0, 0.5f}, VoteSegmentation{300.0f, 0xFFFFFFFFu, 0.5f},
                                     VoteSegmentation{300.0f, 50, 1.5f}, VoteSegmentation{300.0f, 50, -0.1f}}) {
    ModelContents c = syntheticModel().contents();
    c.segmentation = bad;
    EXPECT_THROW(Model::fromContents(c), Error) << bad.k << " " << bad.min_size_px << " " << bad.training_accuracy;
  }
}

TEST(ModelFile, Crc32MatchesTheStandardCheckValue) { EXPECT_EQ(crc32("123456789"), 0xCBF43926u); }

}  // namespace
}  // namespace semmap

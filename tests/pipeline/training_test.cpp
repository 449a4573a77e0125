#include "pipeline/training.hpp"

#include <gtest/gtest.h>

#include <algorithm>

#include <cmath>
#include <map>
#include <random>
#include <set>
#include <string>

#include "pipeline/error.hpp"

namespace semmap {
namespace {

const ClassSet& cs() { return ClassSet::defaultSet(); }
ClassId id(const char* name) { return *cs().find(name); }

TEST(DataSelection, ParsesRangesAndKeepsPlainPaths) {
  const DataSelection a = DataSelection::parse("/data/camvid@0:3,4:7");
  EXPECT_EQ(a.path, "/data/camvid");
  EXPECT_EQ(a.frames(12), (std::vector<std::size_t>{0, 1, 2, 4, 5, 6}));
  const DataSelection b = DataSelection::parse("sim:street?frames=3&seed=1");
  EXPECT_EQ(b.path, "sim:street?frames=3&seed=1");
  EXPECT_EQ(b.frames(3).size(), 3u);
  EXPECT_EQ(DataSelection::parse("me@host/dir").path, "me@host/dir");  // not a range list
  EXPECT_EQ(DataSelection::parse("x@5:100").frames(7), (std::vector<std::size_t>{5, 6}));
}

TEST(SamplePixels, SkipsBoundariesIgnoredAndCaps) {
  cv::Mat labels(40, 60, CV_8UC1, cv::Scalar(kIgnored.value));
  labels(cv::Rect(0, 0, 30, 40)).setTo(id("tarmac").value);
  labels(cv::Rect(30, 0, 30, 40)).setTo(id("grass").value);
  labels(cv::Rect(50, 30, 10, 10)).setTo(kIgnored.value);
  PixelSampleOptions o;
  o.stride_px = 2;
  o.boundary_margin_px = 3;
  o.max_per_label = 1000;
  std::vector<Eigen::Vector2f> uv;
  std::vector<ClassId> l;
  samplePixels(labels, o, 1, &uv, &l);
  ASSERT_EQ(uv.size(), l.size());
  ASSERT_FALSE(uv.empty());
  for (std::size_t i = 0; i < uv.size(); ++i) {
    EXPECT_FALSE(l[i].isIgnored());
    EXPECT_GT(std::abs(uv[i].x() - 29.5f), 3.0f) << "boundary pixel kept";
    EXPECT_EQ(labels.at<std::uint8_t>(static_cast<int>(uv[i].y()), static_cast<int>(uv[i].x())), l[i].value);
  }
  o.max_per_label = 5;
  samplePixels(labels, o, 1, &uv, &l);
  EXPECT_EQ(uv.size(), 10u);
}

TEST(TrainingSet, ReservoirsAreCappedUniformSamples) {
  TrainingSetOptions o;
  o.reservoir_per_class = 500;
  TrainingSet set(cs(), o);
  LabelledRows rows;
  rows.kind = SampleKind::kScanOnly;
  rows.full = FeatureMatrix::Zero(20000, feature_col::kFullDims);
  for (int i = 0; i < 20000; ++i) {
    rows.full(i, 0) = static_cast<float>(i);
    rows.labels.push_back(i % 2 ? id("tarmac") : kIgnored);
  }
  set.add(rows);
  ASSERT_EQ(set.reservoirs().size(), 1u);
  const auto& r = set.reservoirs().begin()->second;
  EXPECT_EQ(r.seen, 10000u);
  ASSERT_EQ(r.count(), 500u);
  double mean = 0;
  for (std::size_t i = 0; i < r.count(); ++i) mean += r.row(i)[0] / 500.0;
  EXPECT_NEAR(mean, 10000.0, 1200.0);  // uniform over 0..20000: sd of the mean ~ 260
  rows.labels[1] = ClassId(200);
  EXPECT_THROW(set.add(rows), Error);
}

/// A street corner in front of a KITTI-like rig: road (tarmac) and a building face (labelled
/// coarsely as `wall`), plus road behind the car that the camera does not see.
Frame syntheticFrame() {
  Frame f;
  f.id = "synthetic";
  f.camera.K << 160, 0, 160, 0, 160, 60, 0, 0, 1;
  f.camera.width = 320;
  f.camera.height = 120;
  Eigen::Matrix3d R;
  R << 0, -1, 0, 0, 0, -1, 1, 0, 0;  // camera z = lidar x, x = -y, y = -z
  f.T_camera_lidar = Eigen::Isometry3d::Identity();
  f.T_camera_lidar.linear() = R;
  f.image_bgr = cv::Mat(120, 320, CV_8UC3, cv::Scalar(60, 60, 60));
  f.image_bgr(cv::Rect(0, 0, 320, 60)).setTo(cv::Scalar(40, 40, 180));
  std::vector<Eigen::Vector4f> pts;
  for (float x = -15; x <= 20; x += 0.25f)
    for (float y = -4; y <= 4; y += 0.25f) {
      if (std::abs(x) < 3) continue;
      pts.emplace_back(x, y, -1.73f, 0.3f);
      f.point_labels.push_back(id("tarmac"));
    }
  for (float x = 4; x <= 20; x += 0.25f)
    for (float z = -1.5f; z <= 2.0f; z += 0.25f) {
      pts.emplace_back(x, 4.5f, z, 0.5f);
      f.point_labels.push_back(id("wall"));
    }
  f.points_lidar.resize(static_cast<Eigen::Index>(pts.size()), 4);
  for (std::size_t i = 0; i < pts.size(); ++i) f.points_lidar.row(static_cast<Eigen::Index>(i)) = pts[i].transpose();
  return f;
}

TEST(ExtractTrainingData, SplitsAFrameIntoKinds) {
  const Frame frame = syntheticFrame();
  const auto options = SampleExtractionOptions::fromLabeller(LabellerOptions{}, FeatureSpec{});
  const FrameTrainingData d = extractTrainingData(frame, options);
  bool have_frame = false, have_scan = false;
  int road = 0, level = 0;  // road rows, and those whose plane reads as level
  for (const auto& rows : d.rows) {
    ASSERT_EQ(static_cast<std::size_t>(rows.full.rows()), rows.labels.size());
    for (Eigen::Index i = 0; i < rows.full.rows(); ++i) {
      const float hist = rows.full.row(i).segment(feature_col::kSatHist, feature_col::kBins).sum();
      if (rows.kind == SampleKind::kFrame) {
        EXPECT_GE(rows.full(i, feature_col::kImageX), 0.0f);
        EXPECT_LE(rows.full(i, feature_col::kImageX), 1.0f);
        EXPECT_NEAR(hist, 1.0f, 1e-3f);  // the saturation histogram sums to 1
      } else {
        EXPECT_EQ(hist, 0.0f);  // no image, no appearance
      }
      if (rows.labels[static_cast<std::size_t>(i)] == id("tarmac")) {
        ++road;
        level += rows.full(i, feature_col::kNormalCos) > 0.9f;
      }
    }
    have_frame |= rows.kind == SampleKind::kFrame;
    have_scan |= rows.kind == SampleKind::kScanOnly;
  }
  EXPECT_TRUE(have_frame);
  EXPECT_TRUE(have_scan);  // the road behind the car
  EXPECT_GT(level, road * 9 / 10);  // cells straddling road and wall may tilt a few
  ASSERT_GT(d.ground.size(), 0u);
  std::size_t ground = 0;
  for (auto g : d.ground.is_ground) ground += g;
  EXPECT_GT(ground, 0u);
  EXPECT_LT(ground, d.ground.size());

  Frame bad = frame;
  bad.point_labels.pop_back();
  EXPECT_THROW(extractTrainingData(bad, options), Error);
}

TEST(ExtractTrainingData, LabelImagesGivePixelRows) {
  Frame f;
  f.id = "image";
  f.image_bgr = cv::Mat(60, 80, CV_8UC3, cv::Scalar(30, 160, 40));
  f.camera.K << 80, 0, 40, 0, 80, 30, 0, 0, 1;
  f.camera.width = 80;
  f.camera.height = 60;
  f.pixel_labels = cv::Mat(60, 80, CV_8UC1, cv::Scalar(id("foliage").value));
  const auto d = extractTrainingData(f, SampleExtractionOptions{});
  ASSERT_EQ(d.rows.size(), 1u);
  EXPECT_EQ(d.rows[0].kind, SampleKind::kImageOnly);
  EXPECT_GT(d.rows[0].full.rows(), 100);
  EXPECT_EQ(d.ground.size(), 0u);
}

// ---- trainModel on synthetic clusters ---------------------------------------------------------

/// Rows around a class mean in every column (appearance columns zero for scans).
LabelledRows clusterRows(SampleKind kind, ClassId label, int n, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> noise(0.0f, 0.07f);
  LabelledRows rows;
  rows.kind = kind;
  rows.full = FeatureMatrix::Zero(n, feature_col::kFullDims);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < feature_col::kFullDims; ++j) {
      if (kind == SampleKind::kScanOnly && FeatureSpec::isAppearanceColumn(j)) continue;
      if (kind == SampleKind::kImageOnly && !FeatureSpec::isAppearanceColumn(j)) continue;
      rows.full(i, j) = static_cast<float>((label.value * 29 + j * 13) % 19) / 19.0f + noise(rng);
    }
    // Ground split features: ground low and level, the rest tall and vertical.
    if (kind != SampleKind::kImageOnly) {
      const bool g = cs().info(label).is_ground;
      rows.full(i, feature_col::kHeight) = g ? 0.02f * noise(rng) : 1.0f + std::abs(noise(rng)) * 10;
      rows.full(i, feature_col::kNormalCos) = g ? 0.98f : 0.1f + std::abs(noise(rng));
    }
    rows.labels.push_back(label);
  }
  return rows;
}

TEST(TrainModel, TrainsExpertsFromEachKindOfData) {
  TrainingSet set(cs());
  std::uint32_t seed = 1;
  for (const char* c : {"tarmac", "grass", "wall", "foliage"}) set.add(clusterRows(SampleKind::kScanOnly, id(c), 150, seed++));
  for (const char* c : {"tarmac", "pavement", "wall", "foliage", "vehicle"}) set.add(clusterRows(SampleKind::kImageOnly, id(c), 150, seed++));
  // Synthetic wall materials fill what no regular data labels; synthetic tarmac is not needed.
  for (const char* c : {"brick_wall", "stone_wall", "tarmac"}) set.add(clusterRows(SampleKind::kImageOnly, id(c), 150, seed++), true);

  TrainingOptions o;
  o.per_class = 80;
  o.calib_per_class = 30;
  o.min_samples = 40;
  o.seed = 3;
  TrainingReport report;
  int calls = 0;
  const Model m = trainModel(set, o, [&](const TrainingProgress&) { ++calls; }, &report);
  EXPECT_GT(calls, 0);

  auto find = [&](ExpertKind k, Branch b) -> const Expert* {
    for (const auto& e : m.contents().experts)
      if (e.kind == k && e.branch == b) return &e;
    return nullptr;
  };
  ASSERT_NE(find(ExpertKind::kGeometry, Branch::kGround), nullptr);
  ASSERT_NE(find(ExpertKind::kGeometry, Branch::kNonGround), nullptr);
  ASSERT_NE(find(ExpertKind::kSplitter, Branch::kAll), nullptr);
  EXPECT_EQ(find(ExpertKind::kFull, Branch::kGround), nullptr);  // no frames with both
  const Expert* app = find(ExpertKind::kAppearance, Branch::kNonGround);
  ASSERT_NE(app, nullptr);
  bool refined = false;
  for (const auto& c : app->classifiers) {
    if (c.refines) {
      refined = true;
      EXPECT_EQ(*c.refines, id("wall"));
    }
  }
  EXPECT_TRUE(refined) << "supplementary wall materials should refine `wall`";
  for (const auto& c : find(ExpertKind::kAppearance, Branch::kGround)->classifiers)
    if (c.target == id("tarmac")) {
      EXPECT_LE(c.train_positives + c.calib_positives, 150u) << "supplementary tarmac was used";
    }

  // Held-out rows of every kind are classified.
  int correct = 0, n = 0;
  for (const char* c : {"tarmac", "grass", "wall", "foliage"}) {
    const LabelledRows rows = clusterRows(SampleKind::kScanOnly, id(c), 30, 100 + seed++);
    std::vector<std::uint8_t> g(30);
    for (std::size_t i = 0; i < 30; ++i) g[i] = m.ground().isGround(rows.full(static_cast<Eigen::Index>(i), feature_col::kHeight),
                                                                     rows.full(static_cast<Eigen::Index>(i), feature_col::kNormalCos));
    const auto p = m.posteriors(rows.full, false, g);
    for (Eigen::Index i = 0; i < p.rows(); ++i, ++n) {
      Eigen::Index best;
      p.row(i).maxCoeff(&best);
      correct += cs().covers(id(c), ClassId(static_cast<std::uint8_t>(best)));
    }
  }
  for (const char* c : {"pavement", "vehicle", "brick_wall"}) {
    const LabelledRows rows = clusterRows(SampleKind::kImageOnly, id(c), 30, 200 + seed++);
    const auto p = m.posteriors(rows.full, Evidence::kAppearanceOnly, {});
    for (Eigen::Index i = 0; i < p.rows(); ++i, ++n) {
      Eigen::Index best;
      p.row(i).maxCoeff(&best);
      correct += best == id(c).value;
    }
  }
  EXPECT_GT(static_cast<double>(correct) / n, 0.85);
  EXPECT_LT(m.ground().training_error, 0.02f);
}

/// Synthetic rows may refine a real target of a geometry expert (wall materials under `wall`) but
/// not add a target of their own beside real ones (a synthetic-only dirt path would be learned as
/// "synthetic", not as dirt); appearance experts take both, and a geometry expert with no real
/// rows takes the supplement whole.
TEST(TrainModel, GeometryTakesSupplementaryRowsOnlyAsRefinements) {
  TrainingOptions o;
  o.per_class = 80;
  o.calib_per_class = 30;
  o.min_samples = 40;
  o.seed = 3;
  auto targets = [](const Model& m, ExpertKind k, Branch b) {
    std::set<std::string> names;
    for (const auto& e : m.contents().experts)
      if (e.kind == k && e.branch == b)
        for (const auto& c : e.classifiers) names.insert(cs().info(c.target).name);
    return names;
  };
  std::uint32_t seed = 11;
  TrainingSet set(cs());
  for (const char* c : {"tarmac", "grass", "wall", "foliage"}) set.add(clusterRows(SampleKind::kScanOnly, id(c), 150, seed++));
  for (const char* c : {"tarmac", "pavement", "wall", "foliage"}) set.add(clusterRows(SampleKind::kImageOnly, id(c), 150, seed++));
  for (const char* c : {"dirt_path", "brick_wall", "stone_wall"}) {
    set.add(clusterRows(SampleKind::kScanOnly, id(c), 150, seed++), true);
    set.add(clusterRows(SampleKind::kImageOnly, id(c), 150, seed++), true);
  }
  const Model m = trainModel(set, o, {});
  const auto geometry_ground = targets(m, ExpertKind::kGeometry, Branch::kGround);
  EXPECT_EQ(geometry_ground, (std::set<std::string>{"tarmac", "grass"}));
  const auto geometry_non_ground = targets(m, ExpertKind::kGeometry, Branch::kNonGround);
  EXPECT_TRUE(geometry_non_ground.count("brick_wall") && geometry_non_ground.count("stone_wall"))
      << "the wall materials refine the real `wall`";
  EXPECT_TRUE(targets(m, ExpertKind::kAppearance, Branch::kGround).count("dirt_path"));

  TrainingSet synthetic_scans(cs());
  for (const char* c : {"tarmac", "pavement", "wall", "foliage"}) synthetic_scans.add(clusterRows(SampleKind::kImageOnly, id(c), 150, seed++));
  for (const char* c : {"tarmac", "dirt_path", "wall", "foliage"}) synthetic_scans.add(clusterRows(SampleKind::kScanOnly, id(c), 150, seed++), true);
  const Model s = trainModel(synthetic_scans, o, {});
  EXPECT_EQ(targets(s, ExpertKind::kGeometry, Branch::kGround), (std::set<std::string>{"tarmac", "dirt_path"}));
}

/// Supplementary rows that differ from the real ones in every appearance column (a domain) and
/// alone label grass: without the mix, the appearance expert learns "looks synthetic" as grass and
/// calls synthetic pavement grass; with supplementary pavement mixed into the real pavement it
/// tells the classes apart in either domain.
TEST(TrainModel, SupplementaryRowsAreMixedIntoRealClassesSoTheDomainIsNoCue) {
  auto shifted = [](LabelledRows rows) {
    for (Eigen::Index i = 0; i < rows.full.rows(); ++i)
      for (int j = 0; j < feature_col::kFullDims; ++j)
        if (FeatureSpec::isAppearanceColumn(j)) rows.full(i, j) += 0.5f;
    return rows;
  };
  std::uint32_t seed = 60;
  TrainingSet set(cs());
  for (const char* c : {"tarmac", "pavement", "wall", "foliage"}) set.add(clusterRows(SampleKind::kImageOnly, id(c), 400, seed++));
  for (const char* c : {"grass", "pavement", "tarmac"}) set.add(shifted(clusterRows(SampleKind::kImageOnly, id(c), 400, seed++)), true);
  const LabelledRows synthetic_pavement = shifted(clusterRows(SampleKind::kImageOnly, id("pavement"), 100, 99));
  const LabelledRows real_pavement = clusterRows(SampleKind::kImageOnly, id("pavement"), 100, 98);
  auto shareCalledPavement = [&](const Model& m, const LabelledRows& rows) {
    const auto p = m.posteriors(rows.full, Evidence::kAppearanceOnly, {});
    int pavement = 0;
    for (Eigen::Index i = 0; i < p.rows(); ++i) {
      // Among the ground leaves only: the splitter's branch is not what this test is about.
      ClassId best = kIgnored;
      for (ClassId leaf : cs().groundLeaves())
        if (best.isIgnored() || p(i, leaf.value) > p(i, best.value)) best = leaf;
      pavement += best == id("pavement");
    }
    return static_cast<double>(pavement) / static_cast<double>(p.rows());
  };
  TrainingOptions o;
  o.per_class = 600;  // more than there are: every row is used
  o.calib_per_class = 150;
  o.min_samples = 40;
  o.seed = 5;
  o.supplement_mix = 0;
  const Model unmixed = trainModel(set, o);
  EXPECT_LT(shareCalledPavement(unmixed, synthetic_pavement), 0.5);
  o.supplement_mix = 0.25;
  const Model mixed = trainModel(set, o);
  EXPECT_GT(shareCalledPavement(mixed, synthetic_pavement), 0.9);
  EXPECT_GT(shareCalledPavement(mixed, real_pavement), 0.9);
  for (const auto& e : mixed.contents().experts)
    if (e.kind == ExpertKind::kAppearance && e.branch == Branch::kGround)
      for (const auto& c : e.classifiers)
        if (c.target == id("pavement")) {
          EXPECT_EQ(c.train_positives + c.calib_positives, 400u + 133u) << "a quarter synthetic";
        }
  o.supplement_mix = 1.0;
  EXPECT_THROW(trainModel(set, o), Error);
}

/// Supplementary wall materials under a real `wall` train the material refinement, and feed the
/// `wall` target itself only up to the mix share: fed to it whole (three synthetic rows to every
/// real one here), "looks synthetic" would become evidence for `wall` against the foliage.
TEST(TrainModel, SupplementaryLeavesUnderARealTargetFeedItOnlyUpToTheMix) {
  std::uint32_t seed = 80;
  TrainingSet set(cs());
  for (const char* c : {"tarmac", "grass", "wall", "foliage"}) set.add(clusterRows(SampleKind::kScanOnly, id(c), 200, seed++));
  for (const char* c : {"brick_wall", "stone_wall", "foliage"}) set.add(clusterRows(SampleKind::kScanOnly, id(c), 300, seed++), true);
  TrainingOptions o;
  o.per_class = 1000;  // more than there are: every row is used
  o.calib_per_class = 250;
  o.min_samples = 40;
  auto positives = [&](const Model& m) {
    std::map<std::string, std::size_t> n;
    for (const auto& e : m.contents().experts)
      if (e.kind == ExpertKind::kGeometry && e.branch == Branch::kNonGround)
        for (const auto& c : e.classifiers)
          n[(c.refines ? "refines " : "") + cs().info(c.target).name] = c.train_positives + c.calib_positives;
    return n;
  };
  o.supplement_mix = 0;
  const auto none = positives(trainModel(set, o));
  EXPECT_EQ(none.at("wall"), 200u) << "the real walls only";
  EXPECT_EQ(none.at("foliage"), 200u);
  EXPECT_EQ(none.at("refines brick_wall"), 300u);
  EXPECT_EQ(none.at("refines stone_wall"), 300u);
  o.supplement_mix = 0.25;
  const auto mixed = positives(trainModel(set, o));
  EXPECT_EQ(mixed.at("wall"), 200u + 67u) << "a quarter synthetic, both materials";
  EXPECT_EQ(mixed.at("foliage"), 200u + 67u) << "synthetic foliage mixed in as well";
  EXPECT_EQ(mixed.at("refines brick_wall"), 300u);
}

TEST(TrainModel, TheSplitterLeavesOutTheTextureDescriptorUnlessAsked) {
  TrainingSet set(cs());
  std::uint32_t seed = 40;
  for (const char* c : {"tarmac", "grass", "wall", "foliage"}) set.add(clusterRows(SampleKind::kImageOnly, id(c), 150, seed++));
  TrainingOptions o;
  o.features = FeatureSpec{FeatureSetKind::kExtGeomHogRemission};
  o.per_class = 60;
  o.calib_per_class = 30;
  o.min_samples = 40;
  const auto columnsOf = [](const Model& m, ExpertKind kind, Branch branch) {
    for (const auto& e : m.contents().experts)
      if (e.kind == kind && e.branch == branch) return e.columns;
    return std::vector<int>{};
  };
  const auto hasDescriptor = [](const std::vector<int>& cols) {
    return std::any_of(cols.begin(), cols.end(), [](int c) { return c >= feature_col::kDescriptor && c < feature_col::kRemission; });
  };
  const Model without = trainModel(set, o);
  EXPECT_FALSE(hasDescriptor(columnsOf(without, ExpertKind::kSplitter, Branch::kAll)));
  EXPECT_FALSE(columnsOf(without, ExpertKind::kSplitter, Branch::kAll).empty());
  EXPECT_TRUE(hasDescriptor(columnsOf(without, ExpertKind::kAppearance, Branch::kNonGround)));  // the class experts keep it
  o.splitter_texture = true;
  EXPECT_TRUE(hasDescriptor(columnsOf(trainModel(set, o), ExpertKind::kSplitter, Branch::kAll)));
}

/// The splitter's sides pool every label of their branch: each takes a class's budget per label.
TEST(TrainModel, EachSplitterSideTakesAClassBudgetPerLabelItHolds) {
  TrainingSet set(cs());
  std::uint32_t seed = 60;
  for (const char* c : {"tarmac", "pavement", "grass", "wall", "foliage"}) set.add(clusterRows(SampleKind::kImageOnly, id(c), 150, seed++));
  TrainingOptions o;
  o.per_class = 60;
  o.calib_per_class = 30;
  o.min_samples = 40;
  TrainingReport report;
  trainModel(set, o, {}, &report);
  const TargetClassifier* splitter = nullptr;
  for (const auto& c : report.classifiers)
    if (c.expert == ExpertKind::kSplitter) splitter = &c.classifier;
  ASSERT_NE(splitter, nullptr);
  EXPECT_EQ(splitter->train_positives, 3u * 60u);  // ground: tarmac, pavement, grass
  EXPECT_EQ(splitter->train_negatives, 2u * 60u);  // non-ground: wall, foliage (all there is)
  EXPECT_EQ(splitter->calib_positives, 30u);       // the hold-out stays one class's
  // The class experts keep one class's budget per target.
  for (const auto& c : report.classifiers)
    if (c.expert == ExpertKind::kAppearance) {
      EXPECT_EQ(c.classifier.train_positives, 60u) << c.target;
    }
}

TEST(TrainModel, RefusesDataWithNothingToLearn) {
  TrainingSet set(cs());
  set.add(clusterRows(SampleKind::kScanOnly, id("tarmac"), 200, 1));
  EXPECT_THROW(trainModel(set, TrainingOptions{}), Error);
  TrainingOptions bad;
  bad.per_class = 0;
  EXPECT_THROW(trainModel(set, bad), Error);
}

}  // namespace
}  // namespace semmap

#include "pipeline/labeller.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <fstream>
#include <limits>
#include <map>
#include <optional>
#include <random>
#include <set>

#include "drivers/source.hpp"
#include "pipeline/error.hpp"
#include "pipeline/labeller_options.hpp"
#include "pipeline/metrics.hpp"
#include "pipeline/projection.hpp"
#include "pipeline/training.hpp"
#include "pipeline/pooling_tuning.hpp"
#include "pipeline/vote_tuning.hpp"
#include "tests/common/test_data.hpp"

namespace semmap {
namespace {

// ---- a synthetic street, rendered consistently into a scan and an image ----------------------
//
// Lidar frame: x forward, y left, z up; the sensor 1.7 m above a road. Left of the road a brick
// wall (y = 7), ahead a rendered wall (x = 30), right of the road grass (y < -3). The camera
// looks forward; the scan is 360°.

const ClassSet& classes() { return ClassSet::defaultSet(); }
ClassId classNamed(const char* name) { return *classes().find(name); }

struct Surface {
  ClassId cls;
  cv::Vec3b bgr;  // base colour
};

/// Which surface a lidar-frame point on the scene belongs to (the scene is piecewise planar).
std::optional<Surface> surfaceAt(const Eigen::Vector3d& p) {
  if (std::abs(p.x() - 30.0) < 1e-6 && p.y() > -12.0 && p.y() < 7.0 && p.z() < 4.0)
    return Surface{classNamed("rendered_wall"), {205, 212, 218}};
  if (std::abs(p.y() - 7.0) < 1e-6 && p.z() < 4.0) return Surface{classNamed("brick_wall"), {40, 60, 170}};
  if (std::abs(p.z() + 1.7) < 1e-6) {
    if (p.y() < -3.0) return Surface{classNamed("grass"), {40, 150, 60}};
    return Surface{classNamed("tarmac"), {95, 90, 90}};
  }
  return std::nullopt;
}

/// The nearest intersection of a ray (lidar frame) with the wall or the ground, if any.
std::optional<Eigen::Vector3d> castRay(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir) {
  std::optional<Eigen::Vector3d> best;
  double best_t = 80.0;
  auto consider = [&](double t, const Eigen::Vector3d& hit) {
    if (t > 0.1 && t < best_t && surfaceAt(hit)) best_t = t, best = hit;
  };
  if (std::abs(dir.y()) > 1e-9) {
    const double t = (7.0 - origin.y()) / dir.y();
    Eigen::Vector3d hit = origin + t * dir;
    hit.y() = 7.0;
    if (hit.z() >= -1.7) consider(t, hit);
  }
  if (std::abs(dir.x()) > 1e-9) {
    const double t = (30.0 - origin.x()) / dir.x();
    Eigen::Vector3d hit = origin + t * dir;
    hit.x() = 30.0;
    if (hit.z() >= -1.7) consider(t, hit);
  }
  if (std::abs(dir.z()) > 1e-9) {
    const double t = (-1.7 - origin.z()) / dir.z();
    Eigen::Vector3d hit = origin + t * dir;
    hit.z() = -1.7;
    if (hit.y() <= 7.0) consider(t, hit);
  }
  return best;
}

CameraModel smallCamera() {
  CameraModel c;
  c.K << 300, 0, 200, 0, 300, 75, 0, 0, 1;
  c.width = 400;
  c.height = 150;
  return c;
}

Eigen::Isometry3d cameraFromLidar() {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() << 0, -1, 0, 0, 0, -1, 1, 0, 0;
  T.translation() = Eigen::Vector3d(0.0, -0.1, -0.3);
  return T;
}

Frame syntheticFrame(std::uint32_t seed) {
  std::mt19937 rng(seed);
  Frame f;
  f.id = "synthetic#" + std::to_string(seed);
  f.stamp_ns = seed;
  f.camera = smallCamera();
  f.T_camera_lidar = cameraFromLidar();
  const Eigen::Isometry3d T_lidar_camera = f.T_camera_lidar.inverse();

  // Image: ray-cast every pixel; texture is noise around each surface's colour.
  f.image_bgr = cv::Mat(f.camera.height, f.camera.width, CV_8UC3, cv::Scalar(235, 200, 170));  // sky
  std::normal_distribution<double> texture(0, 8);
  for (int v = 0; v < f.camera.height; ++v)
    for (int u = 0; u < f.camera.width; ++u) {
      const Eigen::Vector3d ray_cam = f.camera.unproject({u, v}, 1.0);
      const auto hit = castRay(T_lidar_camera.translation(), T_lidar_camera.linear() * ray_cam);
      if (!hit) continue;
      const cv::Vec3b base = surfaceAt(*hit)->bgr;
      cv::Vec3b px;
      for (int c = 0; c < 3; ++c) px[c] = cv::saturate_cast<std::uint8_t>(base[c] + texture(rng));
      f.image_bgr.at<cv::Vec3b>(v, u) = px;
    }

  // Scan: rays on a spinning-lidar pattern (all azimuths, 32 elevations), 2 cm range noise.
  std::normal_distribution<double> range_noise(0, 0.02);
  std::vector<Eigen::Vector4f> pts;
  std::vector<ClassId> labels;
  for (int ring = 0; ring < 32; ++ring) {
    const double elevation = (-24.0 + 0.8 * ring) * 3.14159265358979 / 180.0;
    for (int a = 0; a < 900; ++a) {
      const double azimuth = a * 2 * 3.14159265358979 / 900.0;
      const Eigen::Vector3d dir(std::cos(elevation) * std::cos(azimuth), std::cos(elevation) * std::sin(azimuth),
                                std::sin(elevation));
      const auto hit = castRay(Eigen::Vector3d::Zero(), dir);
      if (!hit) continue;
      const Eigen::Vector3d p = *hit + range_noise(rng) * dir;
      pts.emplace_back(p.cast<float>().x(), p.cast<float>().y(), p.cast<float>().z(), 0.5f);
      labels.push_back(surfaceAt(*hit)->cls);
    }
  }
  f.points_lidar.resize(static_cast<Eigen::Index>(pts.size()), 4);
  for (std::size_t i = 0; i < pts.size(); ++i) f.points_lidar.row(static_cast<Eigen::Index>(i)) = pts[i].transpose();
  f.point_labels = labels;
  return f;
}

/// A model trained on synthetic frames (seed 1 and 2) through the learning engineer's trainer,
/// small and quick.
std::shared_ptr<const Model> trainSynthetic(bool full_expert) {
  TrainingSet data(classes());
  const auto extraction = SampleExtractionOptions::fromLabeller(LabellerOptions{}, FeatureSpec{});
  for (const std::uint32_t seed : {1u, 2u})
    for (const auto& rows : extractTrainingRows(syntheticFrame(seed), extraction)) data.add(rows);
  TrainingOptions options;
  options.per_class = 300;
  options.calib_per_class = 150;
  options.min_samples = 50;
  options.grid = GridPreset::kQuick;
  options.full_expert = full_expert;
  return std::make_shared<const Model>(trainModel(data, options));
}

/// Built once for the whole suite; the frames have image and scan, so it has the full expert.
std::shared_ptr<const Model> syntheticModel() {
  static const std::shared_ptr<const Model> model = trainSynthetic(true);
  return model;
}

/// The same without the full expert: geometry × appearance, as with real data.
std::shared_ptr<const Model> pooledSyntheticModel() {
  static const std::shared_ptr<const Model> model = trainSynthetic(false);
  return model;
}

double accuracy(const LabelledScan& scan, const Frame& frame) {
  std::size_t correct = 0;
  for (std::size_t k = 0; k < scan.size(); ++k)
    correct += classes().covers(frame.point_labels[scan.source_index[k]], scan.class_id[k]);
  return scan.size() ? static_cast<double>(correct) / static_cast<double>(scan.size()) : 0.0;
}

void expectWellFormed(const LabelledScan& scan, const Frame& frame, std::size_t num_classes) {
  ASSERT_EQ(scan.source_index.size(), scan.size());
  ASSERT_EQ(scan.segment_id.size(), scan.size());
  ASSERT_EQ(static_cast<std::size_t>(scan.points_lidar.rows()), scan.size());
  ASSERT_EQ(static_cast<std::size_t>(scan.posterior.rows()), scan.size());
  ASSERT_EQ(static_cast<std::size_t>(scan.posterior.cols()), num_classes);
  EXPECT_EQ(scan.frame_id, frame.id);
  EXPECT_EQ(scan.stamp_ns, frame.stamp_ns);
  EXPECT_EQ(std::set<std::uint32_t>(scan.source_index.begin(), scan.source_index.end()).size(), scan.size());
  for (std::size_t k = 0; k < scan.size(); ++k) {
    ASSERT_LT(scan.source_index[k], frame.points_lidar.rows());
    EXPECT_EQ(scan.points_lidar.row(static_cast<Eigen::Index>(k)), frame.points_lidar.row(scan.source_index[k]));
    EXPECT_NEAR(scan.posterior.row(static_cast<Eigen::Index>(k)).sum(), 1.0f, 1e-3f);
    EXPECT_LT(scan.class_id[k].value, num_classes);
  }
}

/// The rows of `frame` that project into its image, ascending.
std::vector<std::uint32_t> visibleRows(const Frame& frame, const LabellerOptions& options) {
  return projectToImage(frame.points_lidar, frame.camera, frame.T_camera_lidar, options.projection).index;
}

std::vector<std::uint32_t> sortedSources(const LabelledScan& scan) {
  std::vector<std::uint32_t> s = scan.source_index;
  std::sort(s.begin(), s.end());
  return s;
}

TEST(LabellerOptions, OverrideSegmentationKeepsTheModelsOtherValue) {
  VoteSegmentation model;
  model.k = 50;
  model.min_size_px = 50;
  LabellerOptions o;
  const SegmentationOptions before = o.segmentation;
  o.overrideSegmentation(model, std::nullopt, std::nullopt);
  EXPECT_TRUE(o.segmentation_from_model);  // nothing given: the model decides, as before
  EXPECT_EQ(o.segmentation.k, before.k);
  o.overrideSegmentation(model, std::nullopt, 20);
  EXPECT_FALSE(o.segmentation_from_model);
  EXPECT_EQ(o.segmentation.k, 50);
  EXPECT_EQ(o.segmentation.min_size_px, 20);
  LabellerOptions k_only;
  k_only.overrideSegmentation(model, 300.0, std::nullopt);
  EXPECT_EQ(k_only.segmentation.k, 300);
  EXPECT_EQ(k_only.segmentation.min_size_px, 50);
}

TEST(Labeller, LabelsExactlyTheInFrustumPointsOfASyntheticStreet) {
  const Frame frame = syntheticFrame(7);
  const Labeller labeller(syntheticModel());
  const LabelledScan scan = labeller.label(frame);
  expectWellFormed(scan, frame, classes().numLeaves());
  EXPECT_EQ(sortedSources(scan), visibleRows(frame, LabellerOptions{}));
  EXPECT_LT(scan.size(), static_cast<std::size_t>(frame.points_lidar.rows()) / 2);  // the rest is out of view
  for (const auto s : scan.segment_id) EXPECT_GE(s, 0);
  // Road, grass and walls are separable in colour and geometry: labels must mostly be right.
  RecordProperty("accuracy", std::to_string(accuracy(scan, frame)));
  EXPECT_GT(accuracy(scan, frame), 0.9);
  std::vector<std::string> stages;
  for (const auto& [name, ms] : scan.timings.ms) {
    stages.push_back(name);
    EXPECT_GE(ms, 0.0);
  }
  EXPECT_EQ(stages, (std::vector<std::string>{"plane_segmentation", "feature_extraction", "image_segmentation",
                                              "classification", "vote"}));
}

TEST(Labeller, VoteGivesEveryPointOfAVoteGroupOneLabel) {
  const Frame frame = syntheticFrame(8);
  LabellerOptions options;
  options.vote_within_ground_branch = false;  // eq. 5 over whole segments
  const LabelledScan scan = Labeller(syntheticModel(), options).label(frame);
  std::map<std::int32_t, std::set<std::uint8_t>> labels_of_segment;
  for (std::size_t k = 0; k < scan.size(); ++k) labels_of_segment[scan.segment_id[k]].insert(scan.class_id[k].value);
  for (const auto& [segment, labels] : labels_of_segment) EXPECT_EQ(labels.size(), 1u) << "segment " << segment;
}

TEST(Labeller, PaperExactMethodAgreesWithTheFastDefault) {
  const Frame frame = syntheticFrame(9);
  const LabelledScan fast = Labeller(syntheticModel()).label(frame);
  const LabelledScan exact = Labeller(syntheticModel(), LabellerOptions::paperExact()).label(frame);
  expectWellFormed(exact, frame, classes().numLeaves());
  EXPECT_EQ(sortedSources(exact), sortedSources(fast));
  RecordProperty("accuracy_exact", std::to_string(accuracy(exact, frame)));
  RecordProperty("accuracy_fast", std::to_string(accuracy(fast, frame)));
  EXPECT_GT(accuracy(exact, frame), 0.9);
  // Same options, one thread: the same labels (threads change timing, not results).
  LabellerOptions single;
  single.threads = 1;
  const LabelledScan one = Labeller(syntheticModel(), single).label(frame);
  EXPECT_EQ(one.class_id, fast.class_id);
}

TEST(Labeller, ScanWithoutImageLabelsEveryPointByGeometry) {
  Frame frame = syntheticFrame(10);
  frame.image_bgr = cv::Mat();
  const LabelledScan scan = Labeller(syntheticModel()).label(frame);
  expectWellFormed(scan, frame, classes().numLeaves());
  EXPECT_EQ(scan.size(), static_cast<std::size_t>(frame.points_lidar.rows()));
  for (const auto s : scan.segment_id) EXPECT_EQ(s, -1);
  // Geometry alone separates ground from wall.
  std::size_t branch_correct = 0;
  for (std::size_t k = 0; k < scan.size(); ++k)
    branch_correct += classes().info(scan.class_id[k]).is_ground ==
                      classes().info(frame.point_labels[scan.source_index[k]]).is_ground;
  EXPECT_GT(static_cast<double>(branch_correct) / static_cast<double>(scan.size()), 0.95);
}

TEST(Labeller, ImageWithoutScanGivesAnEmptyScan) {
  Frame frame = syntheticFrame(11);
  frame.points_lidar.resize(0, 4);
  const LabelledScan scan = Labeller(syntheticModel()).label(frame);
  EXPECT_EQ(scan.size(), 0u);
}

TEST(Labeller, RejectsInconsistentFramesAndOptions) {
  Frame frame = syntheticFrame(12);
  frame.camera.width = 640;  // no longer the image's size
  EXPECT_THROW(Labeller(syntheticModel()).label(frame), Error);
  frame = syntheticFrame(12);
  frame.image_bgr = cv::Mat(frame.camera.height, frame.camera.width, CV_8UC1, cv::Scalar(0));
  EXPECT_THROW(Labeller(syntheticModel()).label(frame), Error);
  frame = syntheticFrame(12);
  frame.T_camera_lidar.translation().x() = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(Labeller(syntheticModel()).label(frame), Error);
  LabellerOptions bad;
  bad.planes.cell_size_m = -1;
  try {
    Labeller(syntheticModel(), bad);
    ADD_FAILURE() << "invalid options accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("planes.cell_size_m"), std::string::npos) << e.what();
  }
  EXPECT_THROW(Labeller(nullptr), Error);
}

/// Labels frame 0 of a KITTI raw drive folder and checks the mechanics on real data (not
/// accuracy: KITTI raw has no labels). Uses the shipped model when there is one, otherwise the
/// synthetic one.
void labelRealKittiFrame(const std::string& drive) {
  const Frame frame = openSource(drive)->frame(0);
  ASSERT_GT(frame.points_lidar.rows(), 100000);
  std::shared_ptr<const Model> model = syntheticModel();
  std::ifstream shipped(test::sourceDir() + "/models/default.smm", std::ios::binary);
  if (shipped) model = std::make_shared<const Model>(Model::read(shipped, "models/default.smm"));
  const LabelledScan scan = Labeller(model).label(frame);
  expectWellFormed(scan, frame, model->classes().numLeaves());
  EXPECT_EQ(sortedSources(scan), visibleRows(frame, LabellerOptions{}));
  EXPECT_GT(scan.size(), 10000u);
  EXPECT_LT(scan.size(), static_cast<std::size_t>(frame.points_lidar.rows()) / 3);
}

TEST(Labeller, RealKittiFrameLabelsOnlyInFrustumPoints) {
  SEMMAP_SHARED_OR_SKIP(drive, "kitti-raw/2011_09_26/2011_09_26_drive_0052_sync");
  labelRealKittiFrame(drive);
}

TEST(Labeller, ShippedKittiSampleLabelsOnlyInFrustumPoints) {
  const std::string drive = test::sourceDir() + "/data/sample/kitti-raw/2011_09_26/2011_09_26_drive_0052_sync";
  if (!std::ifstream(drive + "/velodyne_points/data/0000000000.bin")) GTEST_SKIP() << "no shipped sample at " << drive;
  labelRealKittiFrame(drive);
}


// ---- the vote's segmentation: from the model, chosen on training frames ------------------------

std::shared_ptr<const Model> withSegmentation(float k, std::uint32_t min_size_px) {
  ModelContents c = syntheticModel()->contents();
  c.segmentation = VoteSegmentation{k, min_size_px, 0.5f};
  return std::make_shared<const Model>(Model::fromContents(std::move(c)));
}

int numSegments(const LabelledScan& scan) {
  return scan.segment_id.empty() ? 0 : *std::max_element(scan.segment_id.begin(), scan.segment_id.end()) + 1;
}

TEST(Labeller, VotesOverTheModelsSegmentationUnlessToldOtherwise) {
  const auto fine = withSegmentation(20.0f, 5), coarse = withSegmentation(5000.0f, 200);
  EXPECT_EQ(Labeller(fine).options().segmentation.k, 20.0);
  EXPECT_EQ(Labeller(fine).options().segmentation.min_size_px, 5);
  const Frame frame = syntheticFrame(7);
  EXPECT_GT(numSegments(Labeller(fine).label(frame)), numSegments(Labeller(coarse).label(frame)));
  LabellerOptions own;
  own.segmentation_from_model = false;
  own.segmentation.k = 5000.0;
  own.segmentation.min_size_px = 200;
  EXPECT_EQ(Labeller(fine, own).options().segmentation.k, 5000.0);
  EXPECT_EQ(numSegments(Labeller(fine, own).label(frame)), numSegments(Labeller(coarse).label(frame)));
}

/// The image of a synthetic frame with per-pixel labels (ray-cast) and no scan, like CamVid.
Frame labelledImageOnly(std::uint32_t seed) {
  Frame f = syntheticFrame(seed);
  f.pixel_labels = cv::Mat(f.camera.height, f.camera.width, CV_8U, cv::Scalar(kIgnored.value));
  const Eigen::Isometry3d T_lidar_camera = f.T_camera_lidar.inverse();
  for (int v = 0; v < f.camera.height; ++v)
    for (int u = 0; u < f.camera.width; ++u) {
      const auto hit = castRay(T_lidar_camera.translation(), T_lidar_camera.linear() * f.camera.unproject({u, v}, 1.0));
      if (hit) f.pixel_labels.at<std::uint8_t>(v, u) = surfaceAt(*hit)->cls.value;
    }
  f.points_lidar.resize(0, 4);
  f.point_labels.clear();
  return f;
}

/// Voted meta-class accuracy of one candidate, computed independently through the Labeller.
double votedAccuracy(const Frame& frame, float k, int min_size_px) {
  LabellerOptions o;
  o.segmentation_from_model = false;
  o.segmentation.k = k;
  o.segmentation.min_size_px = min_size_px;
  const LabelledScan scan = Labeller(syntheticModel(), o).label(frame);
  ConfusionTally tally(classes());
  for (std::size_t i = 0; i < scan.size(); ++i) tally.add(frame.point_labels[scan.source_index[i]], scan.class_id[i]);
  return scoreView(tally, ClassView::kMeta).accuracy();
}

TEST(VoteTuner, ScoresEveryCandidateAndChoosesTheCoarsestWithinTolerance) {
  VoteTuningOptions options;
  options.k = {3000, 20, 300};  // sorted by the tuner
  options.min_size_px = {20};
  options.tolerance = 0.0;
  VoteTuner tuner(syntheticModel(), LabellerOptions{}, options);
  Frame no_image = syntheticFrame(8);
  no_image.image_bgr = cv::Mat();
  EXPECT_FALSE(tuner.add(no_image, 0));
  Frame no_labels = syntheticFrame(8);
  no_labels.point_labels.clear();
  EXPECT_FALSE(tuner.add(no_labels, 0));
  EXPECT_EQ(tuner.frames(), 0u);
  EXPECT_TRUE(std::isnan(tuner.best().training_accuracy));  // nothing scored: untuned defaults
  EXPECT_EQ(tuner.best().k, VoteSegmentation{}.k);

  const Frame frame = syntheticFrame(7);
  ASSERT_TRUE(tuner.add(frame, 7));
  const auto candidates = tuner.candidates();
  ASSERT_EQ(candidates.size(), 3u);
  double top = 0;
  for (std::size_t c = 0; c < candidates.size(); ++c) {
    EXPECT_EQ(candidates[c].k, (std::array<float, 3>{20, 300, 3000}[c]));
    EXPECT_NEAR(candidates[c].voted_accuracy, votedAccuracy(frame, candidates[c].k, 20), 1e-12) << candidates[c].k;
    top = std::max(top, candidates[c].voted_accuracy);
  }
  EXPECT_EQ(tuner.best().training_accuracy, static_cast<float>(top));

  // A labelled image without scan counts its sampled pixels.
  const double points = tuner.points();
  ASSERT_TRUE(tuner.add(labelledImageOnly(9), 9));
  EXPECT_GT(tuner.points(), points + 100);
  EXPECT_EQ(tuner.frames(), 2u);

  // Any loss allowed: the coarsest candidate wins.
  options.tolerance = 0.99;
  VoteTuner lenient(syntheticModel(), LabellerOptions{}, options);
  lenient.add(frame, 7);
  EXPECT_EQ(lenient.best().k, 3000.0f);
  options.k.clear();
  EXPECT_THROW(VoteTuner(syntheticModel(), LabellerOptions{}, options), Error);
}

/// Macro F1 of the point-wise meta classes of `model` on `frame`, per truth branch, computed
/// independently of the tuner.
std::array<double, 2> pooledMacroF1(const std::shared_ptr<const Model>& model, const Frame& frame) {
  LabellerOptions o;
  o.vote = false;
  o.max_classified_per_segment = 0;
  const LabelledScan scan = Labeller(model, o).label(frame);
  std::array<ConfusionTally, 2> tally{ConfusionTally(classes()), ConfusionTally(classes())};
  for (std::size_t i = 0; i < scan.size(); ++i) {
    const ClassId truth = frame.point_labels[scan.source_index[i]];
    if (!truth.isIgnored()) tally[classes().info(truth).is_ground ? 0 : 1].add(truth, scan.class_id[i]);
  }
  std::array<double, 2> f1{};
  for (std::size_t b = 0; b < 2; ++b) {
    double sum = 0;
    int n = 0;
    for (const ClassScore& c : scoreView(tally[b], ClassView::kMeta).scores) {
      if (c.support <= 0) continue;
      const double p = std::isnan(c.precision) ? 0 : c.precision;
      sum += p + c.recall > 0 ? 2 * p * c.recall / (p + c.recall) : 0;
      ++n;
    }
    f1[b] = sum / n;
  }
  return f1;
}

TEST(PoolingTuner, ScoresEveryWeightAndChoosesTheNearestOneWithinTolerance) {
  const auto model = pooledSyntheticModel();
  ASSERT_TRUE(combinesExperts(*model, Branch::kNonGround));
  ASSERT_TRUE(combinesExperts(*model, Branch::kGround));
  EXPECT_FALSE(combinesExperts(*syntheticModel(), Branch::kNonGround));  // the full expert decides there

  PoolingTuningOptions options;
  options.weights = {0.25f, 1.0f, 0.5f, 2.0f};  // ordered by the tuner: nearest 1 first
  options.tolerance = 0.0;
  PoolingTuner tuner(model, LabellerOptions{}, options);
  Frame no_image = syntheticFrame(8);
  no_image.image_bgr = cv::Mat();
  EXPECT_FALSE(tuner.add(no_image));
  Frame no_labels = syntheticFrame(8);
  no_labels.point_labels.clear();
  EXPECT_FALSE(tuner.add(no_labels));
  EXPECT_FALSE(tuner.add(labelledImageOnly(9)));  // no scan: nothing to pool
  EXPECT_EQ(tuner.frames(), 0u);
  EXPECT_EQ(tuner.best(), (std::array<float, 2>{1.0f, 1.0f}));  // nothing scored: the plain product

  const Frame frame = syntheticFrame(7);
  ASSERT_TRUE(tuner.add(frame));
  const auto candidates = tuner.candidates();
  ASSERT_EQ(candidates.size(), 4u);
  std::array<double, 2> top{-1, -1};
  std::array<float, 2> argmax{};
  for (std::size_t c = 0; c < candidates.size(); ++c) {
    EXPECT_EQ(candidates[c].weight, (std::array<float, 4>{1.0f, 2.0f, 0.5f, 0.25f}[c]));  // 2 and 0.5 as near: the larger first
    const auto expected = pooledMacroF1(std::make_shared<const Model>(withAppearanceWeights(*model, {candidates[c].weight, candidates[c].weight})), frame);
    for (std::size_t b = 0; b < 2; ++b) {
      EXPECT_NEAR(candidates[c].macro_f1[b], expected[b], 1e-12) << candidates[c].weight << " branch " << b;
      if (candidates[c].macro_f1[b] > top[b]) top[b] = candidates[c].macro_f1[b], argmax[b] = candidates[c].weight;
    }
  }
  EXPECT_EQ(tuner.best(), argmax);  // no tolerance: the best per branch (the first of equals)
  EXPECT_GT(tuner.points()[0], 500);
  EXPECT_GT(tuner.points()[1], 500);

  // Any loss allowed: the plain product stays.
  options.tolerance = 0.99;
  PoolingTuner lenient(model, LabellerOptions{}, options);
  lenient.add(frame);
  EXPECT_EQ(lenient.best(), (std::array<float, 2>{1.0f, 1.0f}));
  // A model with the full expert has nothing to pool.
  options.tolerance = 0.0;
  PoolingTuner full(syntheticModel(), LabellerOptions{}, options);
  full.add(frame);
  EXPECT_EQ(full.best(), (std::array<float, 2>{1.0f, 1.0f}));

  for (const std::vector<float>& bad : {std::vector<float>{}, {0.0f}, {5.0f}, {std::nanf("")}}) {
    options.weights = bad;
    EXPECT_THROW(PoolingTuner(model, LabellerOptions{}, options), Error);
  }
  EXPECT_THROW(PoolingTuner(nullptr, LabellerOptions{}), Error);
}

}  // namespace
}  // namespace semmap

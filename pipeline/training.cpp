#include "pipeline/training.hpp"

#include <algorithm>
#include <atomic>
#include <cassert>
#include <cmath>
#include <functional>
#include <map>
#include <mutex>
#include <numeric>
#include <opencv2/imgproc.hpp>
#include <random>
#include <set>
#include <sstream>
#include <thread>

#include "pipeline/appearance.hpp"
#include "pipeline/error.hpp"
#include "pipeline/planes.hpp"
#include "pipeline/projection.hpp"

namespace semmap {

const char* toString(SampleKind kind) {
  switch (kind) {
    case SampleKind::kFrame: return "frame";
    case SampleKind::kImageOnly: return "image";
    case SampleKind::kScanOnly: return "scan";
  }
  return "unknown";
}

// ---- options ---------------------------------------------------------------------------------

bool PixelSampleOptions::isValid(std::string* why) const {
  auto fail = [&](const char* m) { return (why ? (*why = m, false) : false); };
  if (stride_px < 1) return fail("pixels.stride_px must be >= 1");
  if (boundary_margin_px < 0) return fail("pixels.boundary_margin_px must be >= 0");
  if (max_per_label < 1) return fail("pixels.max_per_label must be >= 1");
  return true;
}

SampleExtractionOptions SampleExtractionOptions::fromLabeller(const LabellerOptions& labeller, const FeatureSpec& features) {
  SampleExtractionOptions o;
  o.planes = labeller.planes;
  o.projection = labeller.projection;
  o.appearance = labeller.appearance;
  o.appearance.descriptor = features.descriptor();
  return o;
}

bool SampleExtractionOptions::isValid(std::string* why) const {
  std::string inner;
  auto fail = [&](const std::string& m) { return (why ? (*why = m, false) : false); };
  if (!planes.isValid(&inner)) return fail("planes." + inner);
  if (!projection.isValid(&inner)) return fail("projection." + inner);
  if (!appearance.isValid(&inner)) return fail("appearance." + inner);
  if (!pixels.isValid(&inner)) return fail(inner);
  if (max_points_per_label < 1) return fail("max_points_per_label must be >= 1");
  return true;
}

GridSearchOptions TrainingOptions::gridOptions() const {
  GridSearchOptions g;
  if (grid == GridPreset::kPaper) {
    g.C_values = {0.5, 2.0, 8.0, 32.0, 128.0, 512.0, 2048.0};
    g.gamma_factors = {1.0 / 32, 1.0 / 8, 0.5, 2.0, 8.0};
    g.max_per_class = 0;
  } else {
    g.C_values = {2.0, 16.0, 128.0};
    g.gamma_factors = {0.5, 2.0, 8.0};
    g.max_per_class = 1000;
  }
  g.folds = folds;
  g.threads = 1;  // trainModel runs classifiers in parallel instead
  g.seed = seed;
  g.train = svm;
  return g;
}

bool TrainingOptions::isValid(std::string* why) const {
  std::string inner;
  auto fail = [&](const std::string& m) { return (why ? (*why = m, false) : false); };
  if (per_class < 10) return fail("per_class must be >= 10");
  if (calib_per_class < 10) return fail("calib_per_class must be >= 10");
  if (min_samples < 10) return fail("min_samples must be >= 10");
  if (folds < 2) return fail("folds must be >= 2");
  if (threads < 1) return fail("threads must be >= 1");
  if (!(min_refinement_accuracy >= 0 && min_refinement_accuracy <= 1)) return fail("min_refinement_accuracy must be in [0, 1]");
  if (!(supplement_mix >= 0 && supplement_mix < 1)) return fail("supplement_mix must be in [0, 1)");
  if (!ground.isValid(&inner)) return fail("ground." + inner);
  if (!svm.isValid(&inner)) return fail("svm." + inner);
  if (!fast.isValid(&inner)) return fail("fast." + inner);
  return true;
}

// ---- data selection --------------------------------------------------------------------------

DataSelection DataSelection::parse(const std::string& argument) {
  DataSelection sel{argument, {}};
  const auto at = argument.rfind('@');
  if (at == std::string::npos || at == 0) return sel;
  std::vector<std::pair<std::size_t, std::size_t>> ranges;
  std::stringstream list(argument.substr(at + 1));
  std::string item;
  while (std::getline(list, item, ',')) {
    const auto colon = item.find(':');
    if (colon == std::string::npos || colon == 0 || colon + 1 == item.size()) return sel;
    const std::string a = item.substr(0, colon), b = item.substr(colon + 1);
    if (a.find_first_not_of("0123456789") != std::string::npos || b.find_first_not_of("0123456789") != std::string::npos ||
        a.size() > 12 || b.size() > 12)
      return sel;
    ranges.emplace_back(std::stoull(a), std::stoull(b));
  }
  if (ranges.empty()) return sel;
  sel.path = argument.substr(0, at);
  sel.ranges = std::move(ranges);
  return sel;
}

std::vector<std::size_t> DataSelection::frames(std::size_t num_frames) const {
  std::vector<std::size_t> out;
  if (ranges.empty()) {
    out.resize(num_frames);
    std::iota(out.begin(), out.end(), std::size_t{0});
    return out;
  }
  std::set<std::size_t> chosen;
  for (const auto& [a, b] : ranges)
    for (std::size_t i = a; i < std::min(b, num_frames); ++i) chosen.insert(i);
  return {chosen.begin(), chosen.end()};
}

// ---- frames → rows ---------------------------------------------------------------------------

void samplePixels(const cv::Mat& pixel_labels, const PixelSampleOptions& options, std::uint32_t seed,
                  std::vector<Eigen::Vector2f>* uv_px, std::vector<ClassId>* labels) {
  assert(options.isValid());
  uv_px->clear();
  labels->clear();
  if (pixel_labels.empty()) return;
  if (pixel_labels.type() != CV_8UC1) throw Error(ErrorKind::kInvalidArgument, "pixel_labels", "expected a CV_8UC1 label image");
  // Interior pixels: the label is constant over the (2m+1)² square around them.
  cv::Mat lo, hi;  // fresh buffers: erode/dilate must not write into the labels they read
  if (options.boundary_margin_px == 0) {
    lo = hi = pixel_labels;
  } else {
    const int k = 2 * options.boundary_margin_px + 1;
    const cv::Mat kernel = cv::getStructuringElement(cv::MORPH_RECT, cv::Size(k, k));
    cv::erode(pixel_labels, lo, kernel);
    cv::dilate(pixel_labels, hi, kernel);
  }
  std::map<std::uint8_t, std::vector<Eigen::Vector2f>> by_label;
  const int s = options.stride_px;
  for (int v = s / 2; v < pixel_labels.rows; v += s) {
    for (int u = s / 2; u < pixel_labels.cols; u += s) {
      const std::uint8_t l = pixel_labels.at<std::uint8_t>(v, u);
      if (l == kIgnored.value || lo.at<std::uint8_t>(v, u) != l || hi.at<std::uint8_t>(v, u) != l) continue;
      by_label[l].emplace_back(static_cast<float>(u), static_cast<float>(v));
    }
  }
  std::mt19937 rng(seed);
  for (auto& [label, pts] : by_label) {
    if (pts.size() > static_cast<std::size_t>(options.max_per_label)) {
      std::shuffle(pts.begin(), pts.end(), rng);
      pts.resize(static_cast<std::size_t>(options.max_per_label));
    }
    for (const auto& p : pts) {
      uv_px->push_back(p);
      labels->push_back(ClassId(label));
    }
  }
}

namespace {

/// Up to `cap` of `rows` per label, chosen at random.
std::vector<std::uint32_t> capPerLabel(const std::vector<std::uint32_t>& rows, const std::vector<ClassId>& label_of_row, int cap,
                                       std::mt19937& rng) {
  std::map<std::uint8_t, std::vector<std::uint32_t>> by_label;
  for (auto r : rows) by_label[label_of_row[r].value].push_back(r);
  std::vector<std::uint32_t> out;
  for (auto& [l, v] : by_label) {
    if (v.size() > static_cast<std::size_t>(cap)) {
      std::shuffle(v.begin(), v.end(), rng);
      v.resize(static_cast<std::size_t>(cap));
    }
    out.insert(out.end(), v.begin(), v.end());
  }
  std::sort(out.begin(), out.end());
  return out;
}

LabelledRows gatherRows(SampleKind kind, const FeatureMatrix& full, const std::vector<std::uint32_t>& rows,
                        const std::vector<ClassId>& labels) {
  LabelledRows out;
  out.kind = kind;
  out.full.resize(static_cast<Eigen::Index>(rows.size()), feature_col::kFullDims);
  for (std::size_t i = 0; i < rows.size(); ++i) {
    out.full.row(static_cast<Eigen::Index>(i)) = full.row(rows[i]);
    out.labels.push_back(labels[rows[i]]);
  }
  return out;
}

AppearanceOptions appearanceFor(const Frame& frame, AppearanceOptions a) {
  if (frame.camera.isValid() && frame.camera.K(0, 0) > 0) a.focal_px = frame.camera.K(0, 0);
  return a;
}

/// Point labels of a scan: its own, or those of the pixels its points project to.
std::vector<ClassId> pointLabels(const Frame& frame, const ProjectedPoints* projected) {
  const auto n = static_cast<std::size_t>(frame.points_lidar.rows());
  if (!frame.point_labels.empty()) {
    if (frame.point_labels.size() != n)
      throw Error(ErrorKind::kInvalidArgument, frame.id + ": point_labels",
                  std::to_string(frame.point_labels.size()) + " labels for " + std::to_string(n) + " points");
    return frame.point_labels;
  }
  std::vector<ClassId> labels(n, kIgnored);
  if (!projected || frame.pixel_labels.empty()) return labels;
  const cv::Mat& pl = frame.pixel_labels;
  for (std::size_t i = 0; i < projected->size(); ++i) {
    const int u = std::clamp(static_cast<int>(std::lround(projected->uv_px[i].x())), 0, pl.cols - 1);
    const int v = std::clamp(static_cast<int>(std::lround(projected->uv_px[i].y())), 0, pl.rows - 1);
    labels[projected->index[i]] = ClassId(pl.at<std::uint8_t>(v, u));
  }
  return labels;
}

void checkLabels(const Frame& frame, const std::vector<ClassId>& labels, const ClassSet& classes) {
  for (ClassId l : labels)
    if (!l.isIgnored() && !classes.contains(l))
      throw Error(ErrorKind::kInvalidArgument, frame.id + ": labels", "label id " + std::to_string(l.value) + " is not a class");
}

}  // namespace

FrameTrainingData extractTrainingData(const Frame& frame, const SampleExtractionOptions& options) {
  assert(options.isValid());
  FrameTrainingData data;
  std::vector<LabelledRows>& out = data.rows;
  std::mt19937 rng(options.seed);
  const AppearanceOptions appearance = appearanceFor(frame, options.appearance);
  const ClassSet& classes = ClassSet::defaultSet();

  if (!frame.hasScan()) {
    if (!frame.hasImage() || frame.pixel_labels.empty()) return data;
    if (frame.pixel_labels.size() != frame.image_bgr.size())
      throw Error(ErrorKind::kInvalidArgument, frame.id + ": pixel_labels", "label image size differs from the image");
    std::vector<Eigen::Vector2f> uv;
    std::vector<ClassId> labels;
    samplePixels(frame.pixel_labels, options.pixels, options.seed, &uv, &labels);
    if (uv.empty()) return data;
    LabelledRows rows;
    rows.kind = SampleKind::kImageOnly;
    rows.full = FeatureMatrix::Zero(static_cast<Eigen::Index>(uv.size()), feature_col::kFullDims);
    computeAppearanceFeatures(frame.image_bgr, uv, {}, appearance, rows.full);
    rows.labels = std::move(labels);
    out.push_back(std::move(rows));
    return data;
  }

  const bool with_image = frame.hasImage() && frame.camera.isValid();
  ProjectedPoints projected;
  if (with_image) projected = projectToImage(frame.points_lidar, frame.camera, frame.T_camera_lidar, options.projection);
  const std::vector<ClassId> labels = pointLabels(frame, with_image ? &projected : nullptr);
  checkLabels(frame, labels, classes);

  std::vector<std::uint8_t> in_image(labels.size(), 0);
  for (auto i : projected.index) in_image[i] = 1;
  std::vector<std::uint32_t> image_rows, scan_rows;
  for (std::size_t i = 0; i < labels.size(); ++i) {
    if (labels[i].isIgnored()) continue;
    (in_image[i] ? image_rows : scan_rows).push_back(static_cast<std::uint32_t>(i));
  }
  if (image_rows.empty() && scan_rows.empty()) return data;

  FeatureMatrix full;
  computeGeometricFeatures(frame.points_lidar, options.planes, full);

  std::vector<std::uint32_t> labelled(image_rows);
  labelled.insert(labelled.end(), scan_rows.begin(), scan_rows.end());
  std::shuffle(labelled.begin(), labelled.end(), rng);
  labelled.resize(std::min(labelled.size(), static_cast<std::size_t>(options.max_ground_points)));
  for (auto r : labelled) {
    data.ground.height_m.push_back(full(r, feature_col::kHeight));
    data.ground.normal_cos.push_back(full(r, feature_col::kNormalCos));
    data.ground.is_ground.push_back(classes.info(labels[r]).is_ground ? 1 : 0);
  }

  image_rows = capPerLabel(image_rows, labels, options.max_points_per_label, rng);
  scan_rows = capPerLabel(scan_rows, labels, options.max_points_per_label, rng);
  if (!image_rows.empty()) {
    // Position of each chosen point among the projected ones (both ascending).
    std::vector<Eigen::Vector2f> uv;
    std::vector<float> depth;
    std::size_t p = 0;
    for (auto r : image_rows) {
      while (projected.index[p] != r) ++p;
      uv.push_back(projected.uv_px[p]);
      depth.push_back(projected.depth_m[p]);
    }
    LabelledRows rows = gatherRows(SampleKind::kFrame, full, image_rows, labels);
    computeAppearanceFeatures(frame.image_bgr, uv, depth, appearance, rows.full);
    out.push_back(std::move(rows));
  }
  if (!scan_rows.empty()) out.push_back(gatherRows(SampleKind::kScanOnly, full, scan_rows, labels));
  return data;
}

std::vector<LabelledRows> extractTrainingRows(const Frame& frame, const SampleExtractionOptions& options) {
  return extractTrainingData(frame, options).rows;
}

// ---- TrainingSet -----------------------------------------------------------------------------

TrainingSet::TrainingSet(const ClassSet& classes, const TrainingSetOptions& options)
    : classes_(classes), options_(options), rng_(kSplitMixGamma ^ options.seed) {}

// Reservoirs must be reproducible on every platform: SplitMix64.
std::uint64_t TrainingSet::nextRandom() { return rng_.next(); }

void TrainingSet::add(const LabelledRows& rows, bool supplementary) {
  assert(rows.full.cols() == feature_col::kFullDims && static_cast<std::size_t>(rows.full.rows()) == rows.labels.size());
  const auto cap = static_cast<std::size_t>(options_.reservoir_per_class);
  for (Eigen::Index i = 0; i < rows.full.rows(); ++i) {
    const ClassId label = rows.labels[static_cast<std::size_t>(i)];
    if (label.isIgnored()) continue;
    if (!classes_.contains(label))
      throw Error(ErrorKind::kInvalidArgument, "training rows", "label id " + std::to_string(label.value) + " is not a class");
    // Algorithm R: the reservoir is a uniform sample of everything offered.
    Reservoir& r = reservoirs_[Key{rows.kind, label, supplementary}];
    ++r.seen;
    std::size_t slot = r.count();
    if (slot >= cap) {
      slot = nextRandom() % r.seen;
      if (slot >= cap) continue;  // not kept
    }
    if (slot == r.count()) r.values.resize(r.values.size() + feature_col::kFullDims);
    std::copy(rows.full.row(i).data(), rows.full.row(i).data() + feature_col::kFullDims,
              r.values.begin() + static_cast<std::ptrdiff_t>(slot * feature_col::kFullDims));
  }
}

void TrainingSet::addGround(const GroundSamples& samples, bool supplementary) {
  GroundData& ground = ground_[supplementary ? 1 : 0];
  const auto cap = static_cast<std::size_t>(options_.ground_reservoir);
  for (std::size_t i = 0; i < samples.size(); ++i) {
    ++ground.seen;
    std::size_t g = ground.height_m.size();
    if (g >= cap) {
      g = nextRandom() % ground.seen;
      if (g >= cap) continue;
    }
    if (g == ground.height_m.size()) {
      ground.height_m.push_back(samples.height_m[i]);
      ground.normal_cos.push_back(samples.normal_cos[i]);
      ground.is_ground.push_back(samples.is_ground[i]);
    } else {
      ground.height_m[g] = samples.height_m[i];
      ground.normal_cos[g] = samples.normal_cos[i];
      ground.is_ground[g] = samples.is_ground[i];
    }
  }
}

void TrainingSet::add(const FrameTrainingData& frame, bool supplementary) {
  for (const auto& rows : frame.rows) add(rows, supplementary);
  addGround(frame.ground, supplementary);
}

const TrainingSet::GroundData& TrainingSet::groundData() const {
  return ground_[0].height_m.empty() ? ground_[1] : ground_[0];
}

std::string TrainingSet::summary() const {
  std::ostringstream s;
  for (const auto& [key, r] : reservoirs_)
    s << toString(key.kind) << (key.supplementary ? "+supplement" : "") << ' ' << classes_.info(key.label).name << ' '
      << r.seen << "->" << r.count() << '\n';
  const auto& g = groundData();
  s << "ground-split " << g.seen << "->" << g.height_m.size() << '\n';
  return s.str();
}

// ---- trainModel ------------------------------------------------------------------------------

namespace {

/// Which supplementary labels an expert takes whole (labels its regular rows lack); with any of
/// them it also takes a share of the others (TrainingOptions::supplement_mix).
enum class SupplementUse {
  kNone,
  /// Only labels under a label its regular rows have (the wall materials under SemanticKITTI's
  /// `wall`), unless it has no regular rows at all. A top-level target learned from synthetic
  /// rows alone next to real ones teaches a geometry expert the domain, not the class: with
  /// synthetic dirt path beside real pavement and grass, a geometry expert called 71 % of
  /// synthetic pavement and 57 % of synthetic grass dirt, and 9.6 % of SemanticKITTI's pavement.
  kRefinementsOnly,
  kAny,
};

struct ExpertConfig {
  ExpertKind kind;
  Branch branch;
  std::vector<SampleKind> kinds;
  SupplementUse supplement;
};

/// The rows one expert learns from: selected columns (scaled in place later) and labels.
struct ExpertData {
  ExpertConfig config;
  std::vector<int> columns;
  SampleMatrix x;
  std::vector<ClassId> label;
  std::vector<std::uint8_t> supplementary;  // per row: from a --supplement source
};

bool nodeInBranch(const ClassSet& classes, ClassId node, Branch branch) {
  if (branch == Branch::kAll) return true;
  return classes.info(node).is_ground == (branch == Branch::kGround);
}

/// True when `node` covers every leaf of the branch (a label that says nothing within it).
bool coversBranch(const ClassSet& classes, ClassId node, Branch branch) {
  for (ClassId leaf : classes.leaves())
    if (nodeInBranch(classes, leaf, branch) && !classes.covers(node, leaf)) return false;
  return true;
}

/// Supplementary rows that make up `share` of a target with `regular` regular rows.
std::size_t mixedRows(double share, std::size_t regular) {
  return static_cast<std::size_t>(std::llround(share / (1.0 - share) * static_cast<double>(regular)));
}

ExpertData gatherExpertData(const TrainingSet& data, const ExpertConfig& config, const std::vector<int>& columns,
                            double supplement_mix) {
  const ClassSet& classes = data.classes();
  auto eligible = [&](const TrainingSet::Key& key) {
    if (std::find(config.kinds.begin(), config.kinds.end(), key.kind) == config.kinds.end()) return false;
    if (!nodeInBranch(classes, key.label, config.branch)) return false;
    return config.branch == Branch::kAll || !coversBranch(classes, key.label, config.branch);
  };
  std::map<ClassId, std::size_t> regular_rows;  // the labels the regular rows have, and how many
  for (const auto& [key, r] : data.reservoirs())
    if (!key.supplementary && eligible(key) && r.count() > 0) regular_rows[key.label] += r.count();

  auto refinesRegular = [&](ClassId label) {
    for (const auto& regular : regular_rows)
      if (regular.first != label && classes.covers(regular.first, label)) return true;
    return false;
  };
  // Supplementary rows fill labels that no regular row of this expert has.
  auto fills = [&](const TrainingSet::Key& key) {
    if (!eligible(key) || !key.supplementary) return false;
    if (config.supplement == SupplementUse::kNone || regular_rows.count(key.label)) return false;
    return config.supplement == SupplementUse::kAny || regular_rows.empty() || refinesRegular(key.label);
  };
  bool takes_supplement = false;
  for (const auto& [key, r] : data.reservoirs()) takes_supplement = takes_supplement || (fills(key) && r.count() > 0);
  // Rows taken from each reservoir: all of a regular one or a filling one; of a supplementary
  // reservoir whose label the regular rows have, a share when the expert takes supplementary
  // rows at all (the domain mix, TrainingOptions::supplement_mix; planTargets caps every
  // target's supplementary rows at the same share).
  auto rowsOf = [&](const TrainingSet::Key& key, std::size_t count) -> std::size_t {
    if (!eligible(key)) return 0;
    if (!key.supplementary || fills(key)) return count;
    const auto regular = regular_rows.find(key.label);
    if (!takes_supplement || supplement_mix <= 0 || regular == regular_rows.end()) return 0;
    return std::min(count, mixedRows(supplement_mix, regular->second));
  };

  ExpertData d;
  d.config = config;
  d.columns = columns;
  std::size_t n = 0;
  for (const auto& [key, r] : data.reservoirs()) n += rowsOf(key, r.count());
  d.x.resize(static_cast<Eigen::Index>(n), static_cast<Eigen::Index>(columns.size()));
  Eigen::Index row = 0;
  for (const auto& [key, r] : data.reservoirs()) {
    const std::size_t take = rowsOf(key, r.count());
    for (std::size_t k = 0; k < take; ++k, ++row) {
      // Evenly spaced through the reservoir: its order follows the frames it was filled from.
      const float* src = r.row(k * r.count() / take);
      for (std::size_t j = 0; j < columns.size(); ++j) d.x(row, static_cast<Eigen::Index>(j)) = src[columns[j]];
      d.label.push_back(key.label);
      d.supplementary.push_back(key.supplementary ? 1 : 0);
    }
  }
  return d;
}

/// A classifier to train: positives vs negatives, each split into training and calibration.
struct Job {
  std::size_t expert;  // index into the plans
  TargetClassifier head;
  std::string name;
  std::vector<std::uint32_t> train_pos, train_neg, calib_pos, calib_neg;  // rows of ExpertData::x
  bool is_refinement = false;
  // results
  TrainedSvm svm;  // sv_rows index ExpertData::x
  bool trained = false;
};

/// Rows per target, split into calibration (first) and training parts.
struct TargetRows {
  ClassId target;
  std::vector<std::uint32_t> train, calib;
};

TargetRows splitRows(ClassId target, std::vector<std::uint32_t> rows, const TrainingOptions& o, std::mt19937& rng) {
  std::shuffle(rows.begin(), rows.end(), rng);
  TargetRows t{target, {}, {}};
  const std::size_t n_calib = std::min<std::size_t>(static_cast<std::size_t>(o.calib_per_class), rows.size() / 5);
  const std::size_t n_train = std::min<std::size_t>(static_cast<std::size_t>(o.per_class), rows.size() - n_calib);
  t.calib.assign(rows.begin(), rows.begin() + static_cast<std::ptrdiff_t>(n_calib));
  t.train.assign(rows.begin() + static_cast<std::ptrdiff_t>(n_calib), rows.begin() + static_cast<std::ptrdiff_t>(n_calib + n_train));
  return t;
}

/// `count` rows drawn round-robin across `sources` (negatives "drawn across the other classes").
std::vector<std::uint32_t> roundRobin(const std::vector<const std::vector<std::uint32_t>*>& sources, std::size_t count) {
  std::vector<std::uint32_t> out;
  std::vector<std::size_t> at(sources.size(), 0);
  bool progress = true;
  while (out.size() < count && progress) {
    progress = false;
    for (std::size_t s = 0; s < sources.size() && out.size() < count; ++s) {
      if (at[s] < sources[s]->size()) {
        out.push_back((*sources[s])[at[s]++]);
        progress = true;
      }
    }
  }
  return out;
}

void addOneVsAll(std::size_t expert, const std::vector<TargetRows>& targets, std::optional<ClassId> refines,
                 const ClassSet& classes, std::vector<Job>& jobs) {
  for (std::size_t t = 0; t < targets.size(); ++t) {
    std::vector<const std::vector<std::uint32_t>*> others_train, others_calib;
    for (std::size_t o = 0; o < targets.size(); ++o) {
      if (o == t) continue;
      others_train.push_back(&targets[o].train);
      others_calib.push_back(&targets[o].calib);
    }
    Job job;
    job.expert = expert;
    job.head.target = targets[t].target;
    job.head.refines = refines;
    job.is_refinement = refines.has_value();
    job.name = (refines ? classes.info(*refines).name + "/" : std::string()) + classes.info(targets[t].target).name;
    job.train_pos = targets[t].train;
    job.train_neg = roundRobin(others_train, job.train_pos.size());
    job.calib_pos = targets[t].calib;
    job.calib_neg = roundRobin(others_calib, job.calib_pos.size());
    jobs.push_back(std::move(job));
  }
}

struct ExpertPlanT {
  ExpertData data;
  std::vector<ClassId> top;  // top-level targets
  std::set<ClassId> covered_leaves;
};

/// The rows of one target: its regular rows, and of its supplementary rows all when it has no
/// regular ones, else up to TrainingOptions::supplement_mix of the target's rows, evenly spaced.
std::vector<std::uint32_t> targetRows(const ExpertData& d, const std::function<bool(ClassId)>& covered, double share) {
  std::vector<std::uint32_t> regular, supplementary;
  for (std::size_t i = 0; i < d.label.size(); ++i)
    if (covered(d.label[i])) (d.supplementary[i] ? supplementary : regular).push_back(static_cast<std::uint32_t>(i));
  const std::size_t take = regular.empty() ? supplementary.size() : std::min(supplementary.size(), mixedRows(share, regular.size()));
  for (std::size_t k = 0; k < take; ++k) regular.push_back(supplementary[k * supplementary.size() / take]);
  return regular;
}

/// Chooses the targets of one expert and queues its classifiers (see training.hpp).
bool planTargets(ExpertPlanT& plan, std::size_t expert_index, const TrainingOptions& o, const ClassSet& classes,
                 std::vector<Job>& jobs, std::vector<std::string>& notes) {
  const ExpertData& d = plan.data;
  const std::string name = std::string(toString(d.config.kind)) + "/" + toString(d.config.branch);
  std::mt19937 rng(o.seed + 7919u * static_cast<std::uint32_t>(expert_index));

  if (d.config.kind == ExpertKind::kSplitter) {
    std::optional<ClassId> ground_root;
    for (const auto& n : classes.nodes())
      if (!n.parent && n.is_ground) ground_root = n.id;
    const auto g = targetRows(d, [&](ClassId l) { return classes.info(l).is_ground; }, o.supplement_mix);
    const auto ng = targetRows(d, [&](ClassId l) { return !classes.info(l).is_ground; }, o.supplement_mix);
    if (!ground_root || g.size() < static_cast<std::size_t>(o.min_samples) || ng.size() < static_cast<std::size_t>(o.min_samples)) {
      notes.push_back(name + ": skipped (needs ground and non-ground image data)");
      return false;
    }
    // A side pools every label of its branch, so one class's budget would under-sample it: each
    // side takes up to per_class rows per label it holds (the calibration hold-out stays one
    // class's): CamVid's held-out ground error fell from 3.27 to 2.73 % voted with the fast
    // kernel, whose reduced set is fitted at these rows.
    auto sideRows = [&](const std::vector<std::uint32_t>& rows, std::mt19937& r) {
      std::set<ClassId> labels;
      for (auto i : rows) labels.insert(d.label[i]);
      TrainingOptions side = o;
      side.per_class = o.per_class * static_cast<int>(std::max<std::size_t>(1, labels.size()));
      return splitRows(*ground_root, rows, side, r);
    };
    const std::vector<TargetRows> sides{sideRows(g, rng), sideRows(ng, rng)};
    std::vector<Job> two;
    addOneVsAll(expert_index, sides, std::nullopt, classes, two);
    two[0].name = "ground-vs-non-ground";
    jobs.push_back(std::move(two[0]));  // one classifier: "ground" against the rest
    return true;
  }

  std::map<ClassId, std::size_t> counts;
  for (ClassId l : d.label) ++counts[l];
  auto valid = [&](ClassId n) { return counts.count(n) && counts[n] >= static_cast<std::size_t>(o.min_samples); };
  // Top-level targets: labelled nodes with enough data and no labelled ancestor.
  for (const auto& [node, n] : counts) {
    if (!valid(node)) continue;
    bool has_valid_ancestor = false;
    for (auto p = classes.info(node).parent; p; p = classes.info(*p).parent) has_valid_ancestor |= valid(*p);
    if (!has_valid_ancestor) plan.top.push_back(node);
  }
  if (plan.top.size() < 2) {
    notes.push_back(name + ": skipped (fewer than two classes with " + std::to_string(o.min_samples) + " samples)");
    plan.top.clear();
    return false;
  }
  // A target with regular rows takes supplementary rows (of its own label or of leaves under it)
  // up to TrainingOptions::supplement_mix of its rows, evenly across them; one with none takes
  // them all. Synthetic wall materials beside real walls would otherwise make "looks synthetic"
  // evidence for `wall` against foliage and vehicles with a few synthetic rows or none.
  std::vector<std::vector<std::uint32_t>> rows_of_top(plan.top.size());
  std::map<ClassId, std::vector<std::uint32_t>> rows_of_leaf;
  for (std::size_t t = 0; t < plan.top.size(); ++t)
    rows_of_top[t] = targetRows(d, [&](ClassId l) { return classes.covers(plan.top[t], l); }, o.supplement_mix);
  for (std::size_t i = 0; i < d.label.size(); ++i)
    if (classes.info(d.label[i]).is_leaf) rows_of_leaf[d.label[i]].push_back(static_cast<std::uint32_t>(i));
  std::vector<TargetRows> tops;
  for (std::size_t t = 0; t < plan.top.size(); ++t) {
    tops.push_back(splitRows(plan.top[t], rows_of_top[t], o, rng));
    for (ClassId leaf : classes.leaves())
      if (classes.covers(plan.top[t], leaf) && nodeInBranch(classes, leaf, d.config.branch)) plan.covered_leaves.insert(leaf);
  }
  addOneVsAll(expert_index, tops, std::nullopt, classes, jobs);
  // Refinements of inner targets among their labelled leaves.
  for (ClassId t : plan.top) {
    if (classes.info(t).is_leaf) continue;
    std::vector<TargetRows> leaves;
    for (ClassId leaf : classes.leaves())
      if (leaf != t && classes.covers(t, leaf) && valid(leaf)) leaves.push_back(splitRows(leaf, rows_of_leaf[leaf], o, rng));
    if (leaves.size() >= 2) addOneVsAll(expert_index, leaves, t, classes, jobs);
  }
  return true;
}

SampleMatrix selectRows(const SampleMatrix& x, const std::vector<std::uint32_t>& a, const std::vector<std::uint32_t>& b) {
  SampleMatrix out(static_cast<Eigen::Index>(a.size() + b.size()), x.cols());
  Eigen::Index r = 0;
  for (auto i : a) out.row(r++) = x.row(i);
  for (auto i : b) out.row(r++) = x.row(i);
  return out;
}

/// Grid search, retraining on all training data, and Platt calibration on the hold-out.
void runJob(Job& job, const ExpertData& d, const TrainingOptions& o) {
  if (job.train_pos.empty() || job.train_neg.empty()) return;
  const SampleMatrix train = selectRows(d.x, job.train_pos, job.train_neg);
  std::vector<std::uint8_t> y(job.train_pos.size(), 1);
  y.resize(job.train_pos.size() + job.train_neg.size(), 0);
  const GridSearchResult grid = gridSearchSvm(train, y, o.gridOptions());
  TrainedSvm svm = trainRbfSvm(train, y, grid.best, o.svm);

  const SampleMatrix calib = selectRows(d.x, job.calib_pos, job.calib_neg);
  std::vector<std::uint8_t> calib_y(job.calib_pos.size(), 1);
  calib_y.resize(job.calib_pos.size() + job.calib_neg.size(), 0);
  std::vector<double> f(calib_y.size());
  if (!f.empty()) {
    const Eigen::MatrixXd values = makeExactBank(train, {svm}).evaluateExact(calib);
    std::size_t correct = 0;
    for (std::size_t i = 0; i < f.size(); ++i) {
      f[i] = values(static_cast<Eigen::Index>(i), 0);
      correct += (f[i] > 0) == (calib_y[i] != 0);
    }
    job.head.platt = fitPlatt(f, calib_y).sigmoid;
    job.head.calib_accuracy = static_cast<double>(correct) / static_cast<double>(f.size());
  }
  job.head.params = grid.best;
  job.head.cv_accuracy = grid.best_accuracy;
  job.head.train_positives = static_cast<std::uint32_t>(job.train_pos.size());
  job.head.train_negatives = static_cast<std::uint32_t>(job.train_neg.size());
  job.head.calib_positives = static_cast<std::uint32_t>(job.calib_pos.size());
  job.head.calib_negatives = static_cast<std::uint32_t>(job.calib_neg.size());
  // Support vectors as rows of the expert's matrix, so the bank can share them.
  for (auto& r : svm.sv_rows) r = r < job.train_pos.size() ? job.train_pos[r] : job.train_neg[r - job.train_pos.size()];
  std::vector<std::size_t> order(svm.sv_rows.size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return svm.sv_rows[a] < svm.sv_rows[b]; });
  TrainedSvm sorted = svm;
  for (std::size_t i = 0; i < order.size(); ++i) {
    sorted.sv_rows[i] = svm.sv_rows[order[i]];
    sorted.coef[i] = svm.coef[order[i]];
  }
  job.svm = std::move(sorted);
  job.trained = true;
}

/// Fallback ground-split data: every reservoir row with geometry.
GroundSamples groundFromReservoirs(const TrainingSet& data) {
  GroundSamples g;
  for (const auto& [key, r] : data.reservoirs()) {
    if (key.kind == SampleKind::kImageOnly) continue;
    const std::uint8_t is_ground = data.classes().info(key.label).is_ground ? 1 : 0;
    for (std::size_t i = 0; i < r.count(); ++i) {
      g.height_m.push_back(r.row(i)[feature_col::kHeight]);
      g.normal_cos.push_back(r.row(i)[feature_col::kNormalCos]);
      g.is_ground.push_back(is_ground);
    }
  }
  return g;
}

std::vector<int> columnsWhere(const FeatureSpec& spec, bool appearance) {
  std::vector<int> out;
  for (int c : spec.columns())
    if (FeatureSpec::isAppearanceColumn(c) == appearance) out.push_back(c);
  return out;
}

}  // namespace

Model trainModel(const TrainingSet& data, const TrainingOptions& options,
                 const std::function<void(const TrainingProgress&)>& progress, TrainingReport* report) {
  std::string why;
  if (!options.isValid(&why)) throw Error(ErrorKind::kInvalidArgument, "training options", why);
  const ClassSet& classes = data.classes();
  TrainingReport local_report;
  TrainingReport& rep = report ? *report : local_report;
  auto tell = [&](const std::string& stage, std::size_t done, std::size_t total) {
    if (progress) progress(TrainingProgress{stage, done, total});
  };

  ModelContents contents;
  contents.classes = classes;
  contents.features = options.features;
  contents.provenance = options.provenance;
  contents.provenance.data_summary += data.summary();

  tell("ground split", 0, 0);
  GroundSamples g = data.groundData();
  if (g.size() == 0) g = groundFromReservoirs(data);
  rep.ground = fitGroundSplit(g.height_m, g.normal_cos, g.is_ground, options.ground);
  contents.ground = rep.ground.split;

  const std::vector<int> geometry = columnsWhere(options.features, false);
  const std::vector<int> appearance = columnsWhere(options.features, true);
  const std::vector<int> all = options.features.columns();
  const SampleKind A = SampleKind::kFrame, B = SampleKind::kImageOnly, C = SampleKind::kScanOnly;
  std::vector<std::pair<ExpertConfig, std::vector<int>>> configs;
  for (Branch b : {Branch::kGround, Branch::kNonGround}) {
    if (!geometry.empty()) configs.push_back({{ExpertKind::kGeometry, b, {A, C}, SupplementUse::kRefinementsOnly}, geometry});
    if (!appearance.empty()) configs.push_back({{ExpertKind::kAppearance, b, {A, B}, SupplementUse::kAny}, appearance});
    if (options.full_expert) configs.push_back({{ExpertKind::kFull, b, {A}, SupplementUse::kNone}, all});
  }
  std::vector<int> splitter = appearance;
  if (!options.splitter_texture)
    std::erase_if(splitter, [](int c) { return c >= feature_col::kDescriptor && c < feature_col::kDescriptor + feature_col::kDescriptorDims; });
  if (!splitter.empty()) configs.push_back({{ExpertKind::kSplitter, Branch::kAll, {A, B}, SupplementUse::kAny}, splitter});

  std::vector<ExpertPlanT> plans;
  std::vector<Job> jobs;
  std::vector<FeatureScaling> scalings;
  for (const auto& [config, columns] : configs) {
    ExpertPlanT plan{gatherExpertData(data, config, columns, options.supplement_mix), {}, {}};
    // Scale before planning: the rows are then final and shared by every classifier.
    FeatureScaling scaling = FeatureScaling::fit(plan.data.x);
    scaling.apply(plan.data.x);
    std::vector<Job> expert_jobs;
    const std::size_t index = plans.size();
    if (!planTargets(plan, index, options, classes, expert_jobs, rep.notes)) continue;
    if (config.kind == ExpertKind::kFull) {
      // The full expert replaces geometry × appearance, so it must know every class they know.
      std::set<ClassId> others;
      for (const auto& p : plans)
        if (p.data.config.branch == config.branch) others.insert(p.covered_leaves.begin(), p.covered_leaves.end());
      if (!std::includes(plan.covered_leaves.begin(), plan.covered_leaves.end(), others.begin(), others.end())) {
        rep.notes.push_back(std::string("full/") + toString(config.branch) +
                            ": skipped (frames with image and scan do not cover every class of the other experts)");
        continue;
      }
    }
    plans.push_back(std::move(plan));
    scalings.push_back(std::move(scaling));
    jobs.insert(jobs.end(), std::make_move_iterator(expert_jobs.begin()), std::make_move_iterator(expert_jobs.end()));
  }
  if (plans.empty()) throw Error(ErrorKind::kInvalidArgument, "training data", "no expert has two classes with enough samples");

  // Train every classifier; jobs are independent, so they run on a small pool.
  std::atomic<std::size_t> next{0}, done{0};
  std::mutex progress_mutex;
  tell("classifiers", 0, jobs.size());
  auto worker = [&] {
    for (std::size_t i = next++; i < jobs.size(); i = next++) {
      runJob(jobs[i], plans[jobs[i].expert].data, options);
      const std::size_t d = ++done;
      std::lock_guard<std::mutex> lock(progress_mutex);
      const auto& cfg = plans[jobs[i].expert].data.config;
      tell(std::string(toString(cfg.kind)) + "/" + toString(cfg.branch) + ": " + jobs[i].name, d, jobs.size());
    }
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < std::min<int>(options.threads, static_cast<int>(jobs.size())); ++t) pool.emplace_back(worker);
  worker();
  for (auto& t : pool) t.join();

  tell("banks", jobs.size(), jobs.size());
  std::vector<std::size_t> expert_plan;  // contents.experts[i] was trained on plans[expert_plan[i]]
  for (std::size_t e = 0; e < plans.size(); ++e) {
    Expert expert;
    expert.kind = plans[e].data.config.kind;
    expert.branch = plans[e].data.config.branch;
    expert.columns = plans[e].data.columns;
    expert.scaling = scalings[e];
    std::vector<TrainedSvm> svms;
    for (const Job& job : jobs) {
      if (job.expert != e || !job.trained) continue;
      if (job.is_refinement && job.head.cv_accuracy < options.min_refinement_accuracy) {
        rep.notes.push_back(std::string(toString(expert.kind)) + "/" + toString(expert.branch) + ": dropped refinement " + job.name +
                            " (cv accuracy " + std::to_string(job.head.cv_accuracy) + ")");
        continue;
      }
      expert.classifiers.push_back(job.head);
      svms.push_back(job.svm);
      rep.classifiers.push_back({expert.kind, expert.branch, job.name, job.head, job.svm.sv_rows.size()});
    }
    // A refinement needs at least two surviving leaves.
    std::map<ClassId, int> refined;
    for (const auto& c : expert.classifiers)
      if (c.refines) ++refined[*c.refines];
    for (std::size_t k = expert.classifiers.size(); k-- > 0;) {
      const auto& c = expert.classifiers[k];
      if (c.refines && refined[*c.refines] < 2) {
        expert.classifiers.erase(expert.classifiers.begin() + static_cast<std::ptrdiff_t>(k));
        svms.erase(svms.begin() + static_cast<std::ptrdiff_t>(k));
      }
    }
    std::size_t n_top = 0;
    for (const auto& c : expert.classifiers) n_top += !c.refines;
    if (n_top < (expert.kind == ExpertKind::kSplitter ? 1u : 2u)) {
      rep.notes.push_back(std::string(toString(expert.kind)) + "/" + toString(expert.branch) + ": skipped (classifiers failed to train)");
      continue;
    }
    expert.exact = makeExactBank(plans[e].data.x, svms);
    contents.experts.push_back(std::move(expert));
    expert_plan.push_back(e);
  }
  // The reduced sets (fast kernel) are independent per expert: the same small pool.
  std::atomic<std::size_t> next_bank{0}, banks_done{0};
  tell("reduced sets", 0, contents.experts.size());
  auto reducer = [&] {
    for (std::size_t i = next_bank++; i < contents.experts.size(); i = next_bank++) {
      Expert& expert = contents.experts[i];
      expert.fast = reduceBank(expert.exact, options.fast, &plans[expert_plan[i]].data.x);
      const std::size_t d = ++banks_done;
      std::lock_guard<std::mutex> lock(progress_mutex);
      tell(std::string("reduced set ") + toString(expert.kind) + "/" + toString(expert.branch), d, contents.experts.size());
    }
  };
  pool.clear();
  for (int t = 1; t < std::min<int>(options.threads, static_cast<int>(contents.experts.size())); ++t) pool.emplace_back(reducer);
  reducer();
  for (auto& t : pool) t.join();
  return Model::fromContents(std::move(contents));
}

}  // namespace semmap

#include "pipeline/labeller.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <future>
#include <numeric>
#include <string>
#include <type_traits>

#include "pipeline/appearance.hpp"
#include "pipeline/error.hpp"
#include "pipeline/labeller_options.hpp"
#include "pipeline/planes.hpp"
#include "pipeline/projection.hpp"
#include "pipeline/segmentation.hpp"
#include "pipeline/vote.hpp"

namespace semmap {
namespace {

using Clock = std::chrono::steady_clock;

double msSince(Clock::time_point start) {
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

/// Accumulates time per stage (a stage may run in several pieces) and reports in Table 8 order.
class StageClock {
 public:
  void add(const char* stage, double ms) {
    for (auto& [name, t] : ms_)
      if (name == stage) {
        t += ms;
        return;
      }
    ms_.emplace_back(stage, ms);
  }
  template <typename F>
  auto time(const char* stage, F&& f) {
    const auto start = Clock::now();
    if constexpr (std::is_void_v<decltype(f())>) {
      f();
      add(stage, msSince(start));
    } else {
      auto result = f();
      add(stage, msSince(start));
      return result;
    }
  }
  StageTimings timings() const {
    StageTimings t;
    for (const char* stage : {"plane_segmentation", "feature_extraction", "image_segmentation", "classification", "vote"})
      for (const auto& [name, ms] : ms_)
        if (name == stage) t.add(name, ms);
    return t;
  }

 private:
  std::vector<std::pair<std::string, double>> ms_;
};

void validateFrame(const Frame& frame) {
  const std::string where = "frame " + (frame.id.empty() ? std::to_string(frame.stamp_ns) : frame.id);
  if (!frame.T_camera_lidar.matrix().allFinite())
    throw Error(ErrorKind::kInvalidArgument, where, "T_camera_lidar is not finite");
  if (!frame.hasImage()) return;
  std::string why;
  if (!frame.camera.isValid(&why)) throw Error(ErrorKind::kInvalidArgument, where, "camera: " + why);
  if (frame.image_bgr.type() != CV_8UC3)
    throw Error(ErrorKind::kInvalidArgument, where, "image_bgr must be 8-bit 3-channel BGR");
  if (frame.image_bgr.cols != frame.camera.width || frame.image_bgr.rows != frame.camera.height)
    throw Error(ErrorKind::kInvalidArgument, where,
                "image is " + std::to_string(frame.image_bgr.cols) + "x" + std::to_string(frame.image_bgr.rows) +
                    " but the camera model is " + std::to_string(frame.camera.width) + "x" +
                    std::to_string(frame.camera.height));
}

PointMatrix gatherRows(const PointMatrix& points, const std::vector<std::uint32_t>& rows) {
  PointMatrix out(static_cast<Eigen::Index>(rows.size()), 4);
  for (std::size_t k = 0; k < rows.size(); ++k) out.row(static_cast<Eigen::Index>(k)) = points.row(rows[k]);
  return out;
}

std::vector<std::uint8_t> groundSplit(const Model& model, const FeatureMatrix& full) {
  std::vector<std::uint8_t> is_ground(static_cast<std::size_t>(full.rows()));
  for (Eigen::Index i = 0; i < full.rows(); ++i)
    is_ground[static_cast<std::size_t>(i)] =
        model.ground().isGround(full(i, feature_col::kHeight), full(i, feature_col::kNormalCos)) ? 1 : 0;
  return is_ground;
}

ClassId leafOfColumn(int column) { return ClassId(static_cast<std::uint8_t>(column)); }

LabelledScan emptyScan(const Frame& frame, std::size_t n, std::size_t classes) {
  LabelledScan scan;
  scan.stamp_ns = frame.stamp_ns;
  scan.frame_id = frame.id;
  scan.points_lidar.resize(static_cast<Eigen::Index>(n), 4);
  scan.source_index.resize(n);
  scan.class_id.resize(n);
  scan.posterior.resize(static_cast<Eigen::Index>(n), static_cast<Eigen::Index>(classes));
  scan.segment_id.assign(n, -1);
  return scan;
}

/// The points plane segmentation sees, with their rows in the frame.
struct Cloud {
  PointMatrix points;
  std::vector<std::uint32_t> frame_rows;
};

Cloud cloudForPlanes(const Frame& frame, const LabellerOptions& o) {
  Cloud c;
  if (!o.cull_before_planes) {
    c.points = frame.points_lidar;
    c.frame_rows.resize(static_cast<std::size_t>(frame.points_lidar.rows()));
    std::iota(c.frame_rows.begin(), c.frame_rows.end(), 0u);
    return c;
  }
  c.frame_rows = cullToFrustum(frame.points_lidar, frame.camera, frame.T_camera_lidar, o.projection, o.cull_margin_m);
  c.points = gatherRows(frame.points_lidar, c.frame_rows);
  return c;
}

/// What only needs the image: segments for the vote and the HSV planes for appearance.
struct ImageWork {
  ImageSegmentation segments;
  AppearanceImage appearance;
  double segmentation_ms = 0, appearance_ms = 0;
};

/// The image region the POIs reach, with a margin so that the segments they fall in are whole
/// near the region's edge; empty when there is no POI.
cv::Rect poiRegion(const ProjectedPoints& poi, const cv::Size& image) {
  if (poi.size() == 0) return {};
  Eigen::Vector2f lo = poi.uv_px.front(), hi = lo;
  for (const auto& uv : poi.uv_px) lo = lo.cwiseMin(uv), hi = hi.cwiseMax(uv);
  constexpr int kMarginPx = 16;
  const cv::Point tl(static_cast<int>(std::floor(lo.x())) - kMarginPx, static_cast<int>(std::floor(lo.y())) - kMarginPx);
  const cv::Point br(static_cast<int>(std::ceil(hi.x())) + kMarginPx + 1, static_cast<int>(std::ceil(hi.y())) + kMarginPx + 1);
  return cv::Rect(tl, br) & cv::Rect(cv::Point(0, 0), image);
}

ImageWork imageWork(const Frame& frame, const cv::Rect& region, const LabellerOptions& o) {
  ImageWork w;
  auto start = Clock::now();
  if (o.vote && !region.empty()) w.segments = segmentImage(frame.image_bgr, o.segmentation, region);
  w.segmentation_ms = msSince(start);
  start = Clock::now();
  w.appearance = prepareAppearanceImage(frame.image_bgr);
  w.appearance_ms = msSince(start);
  return w;
}

/// Columns 0..3 for every POI: cheap (the segmentation did the work) and enough for the
/// ground split, which decides the vote groups before anything is classified.
FeatureMatrix geometryOfPoi(const Cloud& cloud, const PlaneSegmentation& planes, const ProjectedPoints& poi,
                            const PlaneOptions& o) {
  FeatureMatrix geometry(static_cast<Eigen::Index>(poi.size()), feature_col::kHeight + 1);
  geometricFeatures(cloud.points, planes, o, poi.index, geometry);
  return geometry;
}

/// Vote neighbourhoods: image segments, each split by the Bayes ground branch when asked
/// (group = 2·segment + is_ground); -1 when not voting.
struct VoteGroups {
  std::vector<std::int32_t> segment_of_poi;
  std::vector<std::int32_t> group_of_poi;
  int num_groups = 0;
};

VoteGroups voteGroups(const ProjectedPoints& poi, const ImageSegmentation& segments,
                      const std::vector<std::uint8_t>& is_ground, const LabellerOptions& o) {
  VoteGroups g;
  g.segment_of_poi.assign(poi.size(), -1);
  g.group_of_poi.assign(poi.size(), -1);
  if (!o.vote) return g;
  g.num_groups = 2 * segments.num_segments;
  for (std::size_t k = 0; k < poi.size(); ++k) {
    const std::int32_t s = segments.segmentAt(poi.uv_px[k]);
    g.segment_of_poi[k] = s;
    g.group_of_poi[k] = 2 * s + (o.vote_within_ground_branch && is_ground[k] ? 1 : 0);
  }
  return g;
}

std::vector<std::uint32_t> chooseVoters(const Cloud& cloud, const ProjectedPoints& poi, const VoteGroups& groups,
                                        const LabellerOptions& o) {
  std::vector<Eigen::Vector3f> positions(poi.size());
  for (std::size_t k = 0; k < poi.size(); ++k) positions[k] = cloud.points.row(poi.index[k]).head<3>().transpose();
  // Without a vote nothing spreads labels, so every point must be classified.
  const int per_group = o.vote ? o.max_classified_per_segment : 0;
  return sampleVoters(groups.group_of_poi, positions, groups.num_groups, per_group);
}

FeatureMatrix featuresOfVoters(const Frame& frame, const Cloud& cloud, const AppearanceImage& image,
                               const ProjectedPoints& poi, const FeatureMatrix& poi_geometry,
                               const std::vector<std::uint32_t>& voters, const Model& model, const LabellerOptions& o) {
  FeatureMatrix full = FeatureMatrix::Zero(static_cast<Eigen::Index>(voters.size()), feature_col::kFullDims);
  std::vector<Eigen::Vector2f> uv(voters.size());
  std::vector<float> depth(voters.size());
  for (std::size_t k = 0; k < voters.size(); ++k) {
    full.row(static_cast<Eigen::Index>(k)).head(poi_geometry.cols()) = poi_geometry.row(voters[k]);
    full(static_cast<Eigen::Index>(k), feature_col::kRemission) =
        remissionFeature(cloud.points(static_cast<Eigen::Index>(poi.index[voters[k]]), 3));
    uv[k] = poi.uv_px[voters[k]];
    depth[k] = poi.depth_m[voters[k]];
  }
  AppearanceOptions appearance = o.appearance;
  appearance.focal_px = frame.camera.K(0, 0);
  appearance.descriptor = model.features().descriptor();  // the model defines what its columns mean
  computeAppearanceFeatures(image, uv, depth, appearance, full);
  return full;
}

/// Eq. 5 per vote group; every point takes its group's winner. A classified point keeps its
/// own posterior, an unclassified one carries its group's mean posterior.
LabelledScan votedScan(const Frame& frame, const Cloud& cloud, const ProjectedPoints& poi, const VoteGroups& groups,
                       const std::vector<std::uint32_t>& voters, const Eigen::MatrixXf& posterior) {
  std::vector<std::int32_t> group_of_voter(voters.size());
  for (std::size_t k = 0; k < voters.size(); ++k) group_of_voter[k] = groups.group_of_poi[voters[k]];
  const SegmentVote vote = voteBySegment(posterior, group_of_voter, groups.num_groups);
  std::vector<Eigen::Index> voter_row(poi.size(), -1);
  for (std::size_t k = 0; k < voters.size(); ++k) voter_row[voters[k]] = static_cast<Eigen::Index>(k);

  LabelledScan scan = emptyScan(frame, poi.size(), static_cast<std::size_t>(posterior.cols()));
  for (std::size_t k = 0; k < poi.size(); ++k) {
    const auto out = static_cast<Eigen::Index>(k);
    const std::int32_t group = groups.group_of_poi[k];
    scan.source_index[k] = cloud.frame_rows[poi.index[k]];
    scan.points_lidar.row(out) = cloud.points.row(poi.index[k]);
    scan.segment_id[k] = groups.segment_of_poi[k];
    scan.posterior.row(out) = voter_row[k] >= 0 ? posterior.row(voter_row[k]) : vote.mean_posterior.row(group);
    const int winner = group >= 0 ? vote.winner[static_cast<std::size_t>(group)] : -1;
    Eigen::Index own = 0;
    scan.posterior.row(out).maxCoeff(&own);
    scan.class_id[k] = leafOfColumn(winner >= 0 ? winner : static_cast<int>(own));
  }
  return scan;
}

std::vector<std::uint8_t> subset(const std::vector<std::uint8_t>& values, const std::vector<std::uint32_t>& rows) {
  std::vector<std::uint8_t> out(rows.size());
  for (std::size_t k = 0; k < rows.size(); ++k) out[k] = values[rows[k]];
  return out;
}

}  // namespace

LabellerOptions LabellerOptions::paperExact() {
  LabellerOptions o;
  o.cull_before_planes = false;
  o.max_classified_per_segment = 0;
  o.classify.kernel = ClassifyOptions::Kernel::kExact;
  o.vote = true;
  o.vote_within_ground_branch = false;
  o.segment_poi_region = false;
  o.segmentation.implementation = SegmentationOptions::Implementation::kOpenCV;
  return o;
}

void LabellerOptions::overrideSegmentation(const VoteSegmentation& model, std::optional<double> k, std::optional<int> min_size_px) {
  if (!k && !min_size_px) return;
  segmentation_from_model = false;
  segmentation.k = k.value_or(model.k);
  segmentation.min_size_px = min_size_px.value_or(model.min_size_px);
}

bool LabellerOptions::isValid(std::string* why) const {
  auto fail = [&](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  std::string inner;
  if (!planes.isValid(&inner)) return fail("planes." + inner);
  if (!projection.isValid(&inner)) return fail("projection." + inner);
  if (!appearance.isValid(&inner)) return fail("appearance." + inner);
  if (!segmentation.isValid(&inner)) return fail("segmentation." + inner);
  if (!(std::isfinite(cull_margin_m) && cull_margin_m >= 0)) return fail("cull_margin_m must be >= 0");
  if (threads < 1) return fail("threads must be at least 1");
  return true;
}

struct Labeller::Impl {
  std::shared_ptr<const Model> model;
  LabellerOptions options;

  LabelledScan labelWithImage(const Frame& frame) const;
  LabelledScan labelScanOnly(const Frame& frame) const;
};

Labeller::Labeller(std::shared_ptr<const Model> model) : Labeller(std::move(model), LabellerOptions{}) {}

Labeller::Labeller(std::shared_ptr<const Model> model, const LabellerOptions& options)
    : impl_(std::make_unique<Impl>()) {
  if (!model) throw Error(ErrorKind::kInvalidArgument, "model", "a Labeller needs a model");
  std::string why;
  if (!options.isValid(&why)) throw Error(ErrorKind::kInvalidArgument, "labeller options", why);
  impl_->model = std::move(model);
  impl_->options = options;
  if (options.segmentation_from_model) {
    impl_->options.segmentation.k = impl_->model->segmentation().k;
    impl_->options.segmentation.min_size_px = static_cast<int>(impl_->model->segmentation().min_size_px);
  }
}

Labeller::~Labeller() = default;

const LabellerOptions& Labeller::options() const { return impl_->options; }

LabelledScan Labeller::label(const Frame& frame) const {
  validateFrame(frame);
  return frame.hasImage() ? impl_->labelWithImage(frame) : impl_->labelScanOnly(frame);
}

// Sec. 5-6 on a frame with an image: segment planes, cull, project, extract features, split
// ground, classify, vote.
LabelledScan Labeller::Impl::labelWithImage(const Frame& frame) const {
  const LabellerOptions& o = options;
  StageClock clock;

  const Cloud cloud = clock.time("feature_extraction", [&] { return cloudForPlanes(frame, o); });
  const ProjectedPoints poi = clock.time("feature_extraction", [&] {
    return projectToImage(cloud.points, frame.camera, frame.T_camera_lidar, o.projection);
  });

  // Image segmentation (of the region the POIs reach) and the HSV planes need only the image:
  // with two threads they run while the planes are segmented (the two most expensive stages,
  // cf. Table 8).
  const cv::Rect region = o.segment_poi_region ? poiRegion(poi, frame.image_bgr.size())
                                               : cv::Rect(cv::Point(0, 0), frame.image_bgr.size());
  std::future<ImageWork> image_future;
  if (o.threads >= 2)
    image_future = std::async(std::launch::async, [&frame, &o, region] { return imageWork(frame, region, o); });

  const PlaneSegmentation planes =
      clock.time("plane_segmentation", [&] { return segmentPlanes(cloud.points, o.planes); });
  const FeatureMatrix poi_geometry =
      clock.time("feature_extraction", [&] { return geometryOfPoi(cloud, planes, poi, o.planes); });
  const std::vector<std::uint8_t> poi_ground =
      clock.time("classification", [&] { return groundSplit(*model, poi_geometry); });

  const ImageWork image = o.threads >= 2 ? image_future.get() : imageWork(frame, region, o);
  clock.add("image_segmentation", image.segmentation_ms);
  clock.add("feature_extraction", image.appearance_ms);

  const VoteGroups groups = clock.time("vote", [&] { return voteGroups(poi, image.segments, poi_ground, o); });
  const std::vector<std::uint32_t> voters = clock.time("vote", [&] { return chooseVoters(cloud, poi, groups, o); });
  const FeatureMatrix full = clock.time("feature_extraction", [&] {
    return featuresOfVoters(frame, cloud, image.appearance, poi, poi_geometry, voters, *model, o);
  });
  const auto num_classes = static_cast<Eigen::Index>(model->classes().numLeaves());
  const Eigen::MatrixXf posterior = clock.time("classification", [&] {
    if (full.rows() == 0) return Eigen::MatrixXf(0, num_classes);
    return model->posteriors(full, /*has_appearance=*/true, subset(poi_ground, voters), o.classify);
  });
  LabelledScan scan = clock.time("vote", [&] { return votedScan(frame, cloud, poi, groups, voters, posterior); });
  scan.timings = clock.timings();
  return scan;
}

// A scan without an image: every point, geometry only, no vote.
LabelledScan Labeller::Impl::labelScanOnly(const Frame& frame) const {
  const LabellerOptions& o = options;
  StageClock clock;
  const PointMatrix& cloud = frame.points_lidar;
  const PlaneSegmentation planes = clock.time("plane_segmentation", [&] { return segmentPlanes(cloud, o.planes); });
  const std::size_t n = static_cast<std::size_t>(cloud.rows());
  LabelledScan scan = emptyScan(frame, n, model->classes().numLeaves());
  scan.points_lidar = cloud;
  std::iota(scan.source_index.begin(), scan.source_index.end(), 0u);

  // In chunks, so the full-width feature matrix of a 120k-point scan never exists at once.
  constexpr std::size_t kChunk = 8192;
  for (std::size_t begin = 0; begin < n; begin += kChunk) {
    const std::size_t end = std::min(n, begin + kChunk);
    std::vector<std::uint32_t> rows(end - begin);
    std::iota(rows.begin(), rows.end(), static_cast<std::uint32_t>(begin));
    FeatureMatrix full;
    clock.time("feature_extraction", [&] {
      full.setZero(static_cast<Eigen::Index>(rows.size()), feature_col::kFullDims);
      geometricFeatures(cloud, planes, o.planes, rows, full);
    });
    clock.time("classification", [&] {
      const Eigen::MatrixXf p = model->posteriors(full, /*has_appearance=*/false, groundSplit(*model, full), o.classify);
      scan.posterior.middleRows(static_cast<Eigen::Index>(begin), p.rows()) = p;
    });
  }
  const std::vector<int> best = argmaxRows(scan.posterior);
  for (std::size_t k = 0; k < n; ++k) scan.class_id[k] = leafOfColumn(best[k]);
  scan.timings = clock.timings();
  return scan;
}

}  // namespace semmap

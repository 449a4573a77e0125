// Scoring of one labelled frame for evaluation and training-time tuning (frame_scoring.hpp).
#include "pipeline/frame_scoring.hpp"

#include <chrono>
#include <cmath>

#include "pipeline/appearance.hpp"
#include "pipeline/segmentation.hpp"
#include "pipeline/vote.hpp"

namespace semmap {
namespace {

using Clock = std::chrono::steady_clock;
double msSince(Clock::time_point t) { return std::chrono::duration<double, std::milli>(Clock::now() - t).count(); }

}  // namespace

std::vector<ClassId> truthOfScan(const Frame& frame, const LabelledScan& scan) {
  std::vector<ClassId> truth(scan.size(), kIgnored);
  for (std::size_t i = 0; i < scan.size(); ++i) {
    const std::uint32_t row = scan.source_index[i];
    if (!frame.point_labels.empty()) {
      truth[i] = frame.point_labels.at(row);
    } else if (!frame.pixel_labels.empty() && frame.hasImage()) {
      const Eigen::Vector3d p = frame.T_camera_lidar * frame.points_lidar.row(row).head<3>().cast<double>().transpose();
      Eigen::Vector2d uv;
      if (!frame.camera.project(p, &uv)) continue;
      const int u = static_cast<int>(std::lround(uv.x())), v = static_cast<int>(std::lround(uv.y()));
      if (u >= 0 && v >= 0 && u < frame.pixel_labels.cols && v < frame.pixel_labels.rows)
        truth[i] = ClassId(frame.pixel_labels.at<std::uint8_t>(v, u));
    }
  }
  return truth;
}

ScoredFrame scoreScan(const Frame& frame, const Labeller& labeller) {
  LabelledScan scan = labeller.label(frame);
  return ScoredFrame{truthOfScan(frame, scan), std::move(scan.posterior), std::move(scan.class_id), std::move(scan.timings)};
}

ScoredImage scoreImagePointwise(const Frame& frame, const Model& model, const LabellerOptions& o, const PixelSampleOptions& pixels,
                                std::uint32_t seed) {
  ScoredImage s;
  samplePixels(frame.pixel_labels, pixels, seed, &s.uv, &s.truth);
  auto t = Clock::now();
  FeatureMatrix full = FeatureMatrix::Zero(static_cast<Eigen::Index>(s.uv.size()), feature_col::kFullDims);
  AppearanceOptions appearance = o.appearance;
  appearance.descriptor = model.features().descriptor();
  if (frame.camera.isValid() && frame.camera.K(0, 0) > 0) appearance.focal_px = frame.camera.K(0, 0);
  computeAppearanceFeatures(frame.image_bgr, s.uv, {}, appearance, full);
  s.timings.add("feature_extraction", msSince(t));
  t = Clock::now();
  s.posterior = model.posteriors(full, Evidence::kAppearanceOnly, {}, o.classify);
  s.timings.add("classification", msSince(t));
  s.voted.resize(s.uv.size());
  const std::vector<int> pointwise = argmaxRows(s.posterior);
  for (std::size_t i = 0; i < s.uv.size(); ++i) s.voted[i] = ClassId(static_cast<std::uint8_t>(pointwise[i]));
  return s;
}

void voteImage(const Frame& frame, const SegmentationOptions& segmentation, ScoredImage& s) {
  auto t = Clock::now();
  const ImageSegmentation seg = segmentImage(frame.image_bgr, segmentation);
  s.timings.add("image_segmentation", msSince(t));
  t = Clock::now();
  std::vector<std::int32_t> segment(s.uv.size());
  for (std::size_t i = 0; i < s.uv.size(); ++i) segment[i] = seg.segmentAt(s.uv[i]);
  const std::vector<int> pointwise = argmaxRows(s.posterior);
  const SegmentVote vote = voteBySegment(s.posterior, segment, seg.num_segments);
  for (std::size_t i = 0; i < s.uv.size(); ++i) {
    const int w = segment[i] >= 0 ? vote.winner[static_cast<std::size_t>(segment[i])] : -1;
    s.voted[i] = ClassId(static_cast<std::uint8_t>(w >= 0 ? w : pointwise[i]));
  }
  s.timings.add("vote", msSince(t));
}

ScoredFrame scoreImage(const Frame& frame, const Model& model, const LabellerOptions& o, const PixelSampleOptions& pixels,
                       std::uint32_t seed) {
  ScoredImage s = scoreImagePointwise(frame, model, o, pixels, seed);
  if (o.vote) voteImage(frame, o.segmentation, s);
  return s;
}

}  // namespace semmap

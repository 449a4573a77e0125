#pragma once
// One labelled frame scored the way `semmap eval` scores it: the truth, point-wise posterior
// and voted label of every scored point. Laser frames go through the Labeller (truth = the
// point label, or the label of the pixel the point projects to); labelled images without a
// scan score a grid of labelled pixels with the appearance experts and vote them over the
// image segmentation like the Labeller votes laser points.
#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "pipeline/frame.hpp"
#include "pipeline/labeller.hpp"
#include "pipeline/segmentation.hpp"
#include "pipeline/training.hpp"

namespace semmap {

struct ScoredFrame {
  std::vector<ClassId> truth;  // kIgnored = not scored
  Eigen::MatrixXf posterior;   // point-wise, rows × the model's leaves
  std::vector<ClassId> voted;
  StageTimings timings;
};

/// Truth of each labelled point of `scan` (the frame's point label, or the label of the pixel
/// it projects to; kIgnored where neither).
std::vector<ClassId> truthOfScan(const Frame& frame, const LabelledScan& scan);

/// A frame with a scan, labelled by `labeller`.
ScoredFrame scoreScan(const Frame& frame, const Labeller& labeller);

/// A labelled image without a scan, point-wise: the pixels `pixels` samples (seeded) are the
/// points (`uv`), with appearance evidence only; voted = point-wise.
struct ScoredImage : ScoredFrame {
  std::vector<Eigen::Vector2f> uv;
};
ScoredImage scoreImagePointwise(const Frame& frame, const Model& model, const LabellerOptions& o, const PixelSampleOptions& pixels,
                                std::uint32_t seed);

/// The segment vote of a point-wise scored image over segmentImage(frame.image_bgr, segmentation).
void voteImage(const Frame& frame, const SegmentationOptions& segmentation, ScoredImage& scored);

/// scoreImagePointwise, then voteImage(o.segmentation) when o.vote.
ScoredFrame scoreImage(const Frame& frame, const Model& model, const LabellerOptions& o, const PixelSampleOptions& pixels,
                       std::uint32_t seed);

}  // namespace semmap

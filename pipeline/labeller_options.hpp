#pragma once
// Every parameter of Labeller, with the paper's values where it gives them. The defaults are
// the fast configuration (≤ 100 ms per KITTI frame on two cores); LabellerOptions::paperExact()
// is the paper's method: every point classified with the exact kernel, planes segmented on the
// whole cloud before culling. docs/pipeline.md measures what each shortcut costs.
#include <optional>
#include <string>

#include "pipeline/appearance.hpp"
#include "pipeline/model.hpp"
#include "pipeline/planes.hpp"
#include "pipeline/projection.hpp"
#include "pipeline/segmentation.hpp"

namespace semmap {

struct LabellerOptions {
  PlaneOptions planes;
  ProjectionOptions projection;
  AppearanceOptions appearance;  // focal_px is taken from each frame's camera
  SegmentationOptions segmentation;
  /// Take segmentation.k and .min_size_px from the model (Model::segmentation(), chosen by
  /// training on its frames with images); false keeps `segmentation` as given.
  bool segmentation_from_model = true;
  ClassifyOptions classify;

  /// Cull to the frustum (plus cull_margin_m) *before* plane segmentation, so planes are
  /// fitted to less than half of a 360° scan. The paper culls after (Fig. 7); patches at the
  /// image border keep their neighbours through the margin (docs/pipeline.md measures it).
  bool cull_before_planes = true;
  /// 3D margin around the frustum kept for plane segmentation [m]; two cells by default.
  double cull_margin_m = 2.0;
  /// Classify at most this many points per vote group (image segment × ground branch;
  /// farthest-point sample in 3D) and let the vote label the rest; ≤ 0 classifies every point
  /// (the paper). Unclassified points carry their group's mean posterior. Ignored without vote.
  int max_classified_per_segment = 12;
  /// Majority vote over image segments (Sec. 6.4). Off: point-wise labels, segment_id -1.
  bool vote = true;
  /// Vote separately among a segment's ground and non-ground points (the Bayes split of
  /// Sec. 6.1 has already put them in different branches of Fig. 8's hierarchy), so a segment
  /// that bleeds from a car's bumper into the road cannot relabel either. Off: eq. 5 over the
  /// whole segment, as the paper.
  bool vote_within_ground_branch = true;
  /// Segment only the image region the laser points reach (their bounding box + 16 px; on
  /// KITTI the lidar misses the top of the image), not the whole image.
  bool segment_poi_region = true;
  /// Worker threads: 2 runs image segmentation (of the image region the laser points reach)
  /// and the HSV conversion concurrently with plane segmentation; 1 runs every stage in the
  /// calling thread. Results do not depend on it.
  int threads = 2;

  /// The paper's method: no pre-cull, every point classified, exact kernel, eq. 5 over whole
  /// segments of the whole image.
  static LabellerOptions paperExact();

  /// Overrides the model's vote segmentation where `k` / `min_size_px` are given, the other one
  /// staying the model's (`model`); neither given: unchanged (segmentation_from_model). What
  /// `semmap eval` / `semmap label --segment-k/--segment-min` and semmapd's ingest.segment_*
  /// do.
  void overrideSegmentation(const VoteSegmentation& model, std::optional<double> k, std::optional<int> min_size_px);

  /// True when every field (and every nested options struct) is valid; `why` names the field.
  bool isValid(std::string* why = nullptr) const;
};

}  // namespace semmap

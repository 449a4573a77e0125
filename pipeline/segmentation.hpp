#pragma once
// Image segmentation for the voted classification of Sec. 6.4: regions of contiguous
// appearance form the neighbourhoods whose points vote. Felzenszwalb & Huttenlocher's graph
// segmentation (the paper's [14]), semmap's implementation (pipeline/fh_segmentation.hpp) or
// OpenCV ximgproc's, optionally on a downscaled image.
#include <Eigen/Core>
#include <cstdint>
#include <opencv2/core.hpp>
#include <string>

namespace semmap {

struct SegmentationOptions {
  /// Gaussian pre-smoothing (FH's sigma) [px of the segmented image]; FH recommend 0.5-0.8.
  double sigma = 0.5;
  /// FH's k: larger k prefers larger segments (threshold k / |C|). Value for the downscaled image.
  double k = 300.0;
  /// Segments smaller than this are merged into a neighbour [px of the segmented image].
  int min_size_px = 50;
  /// Image scale at which segmentation runs (0 < scale ≤ 1). 0.5 quarters the cost; segment
  /// boundaries move by at most a pixel of the full image (see docs/pipeline.md).
  double scale = 0.5;
  /// kSemmap: segmentFh (same algorithm and labels as OpenCV's on every real image tested,
  /// ~7× faster: its edges are radix-sorted). kOpenCV: ximgproc's GraphSegmentation, the
  /// reference (LabellerOptions::paperExact uses it).
  enum class Implementation { kSemmap, kOpenCV } implementation = Implementation::kSemmap;

  bool isValid(std::string* why = nullptr) const;
};

struct ImageSegmentation {
  /// CV_32S label image at `scale` × the segmented region's size; labels 0..num_segments-1.
  cv::Mat labels;
  int num_segments = 0;
  double scale = 1.0;
  /// Top-left corner of the segmented region in the full image [px].
  cv::Point origin_px{0, 0};
  /// Segment of the full-resolution pixel uv (nearest label pixel; clamped to the region).
  /// Precondition: !labels.empty().
  std::int32_t segmentAt(const Eigen::Vector2f& uv_px) const;
};

/// Segments an 8-bit BGR image, or only its region `roi_px` when that is non-empty (the
/// labeller segments just the rows and columns its laser points reach: on KITTI the lidar sees
/// the lower ~¾ of the image). Throws Error(kInvalidArgument, "image_bgr") when the image is
/// empty or not CV_8UC3. Preconditions: options.isValid(); roi_px inside the image.
ImageSegmentation segmentImage(const cv::Mat& image_bgr, const SegmentationOptions& options,
                               const cv::Rect& roi_px = cv::Rect());

}  // namespace semmap

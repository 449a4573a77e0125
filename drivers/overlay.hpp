#pragma once
// Pictures of a frame for people checking a dataset or a calibration (`semmap render`): the scan
// projected onto the image, a bird's-eye view for scans without images, pixel labels blended
// over their image. Pure functions of the frame; they never write files.
#include <cstddef>
#include <string>

#include <opencv2/core.hpp>

#include "pipeline/class_set.hpp"
#include "pipeline/frame.hpp"

namespace semmap {

enum class DotColor {
  kDepth,      // distance along the camera axis (projection) / range (bird's-eye), jet colour map
  kLabel,      // Frame::point_labels with the ClassSet's colours; unlabelled points grey
  kIntensity,  // reflectance 0..1, jet colour map
};

/// Parses "depth" | "label" | "intensity" (kInvalidArgument naming `where` otherwise).
DotColor parseDotColor(const std::string& name, const std::string& where);

struct OverlayOptions {
  DotColor color = DotColor::kDepth;
  /// Dot radius [px]; 1 keeps dense KITTI scans readable at 1242×375.
  int dot_radius_px = 1;
  /// Depth that maps to the far end of the colour map [m] (KITTI's useful range is ~50 m).
  double max_depth_m = 50.0;
  /// Points closer to the camera than this are not drawn [m].
  double min_depth_m = 0.5;
  /// Bird's-eye view: half-width of the square shown around the lidar [m], and its scale [m/px].
  double birdseye_range_m = 40.0;
  double birdseye_m_per_px = 0.1;
};

struct Rendering {
  cv::Mat image_bgr;
  std::size_t points_drawn = 0;  // dots inside the picture (pixel-labels: labelled pixels)
  std::string kind;              // "projection", "birdseye", "pixel-labels"
};

/// The scan projected into the image with K·T_camera_lidar (distortion applied as the camera
/// model does). Preconditions: frame.hasImage() and frame.hasScan(); for kLabel, point_labels
/// non-empty (kInvalidArgument otherwise).
Rendering renderProjection(const Frame& frame, const OverlayOptions& options, const ClassSet& classes);

/// Top-down view of the scan in the lidar frame: x (forward) up, y (left) to the left,
/// a 10 m grid. Precondition: frame.hasScan().
Rendering renderBirdsEye(const Frame& frame, const OverlayOptions& options, const ClassSet& classes);

/// Pixel labels (colours of the ClassSet, ignored pixels transparent) blended 50 % over the image.
/// Precondition: image and pixel_labels of the same size.
Rendering renderPixelLabels(const Frame& frame, const ClassSet& classes);

/// The best picture for what the frame holds: projection (image + scan), bird's-eye (scan only),
/// pixel labels (image + pixel labels), else the image itself.
Rendering renderFrame(const Frame& frame, const OverlayOptions& options, const ClassSet& classes);

}  // namespace semmap

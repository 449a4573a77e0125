#pragma once
// Appearance and 2D geometric features of points of interest (Sec. 5.3, Table 2).
//
// Per POI, over a fixed 15×15 px window (clipped at the image border):
//  - hue histogram, 15 bins. Hue is circular (bin 0 starts at red, 0°) and meaningless for
//    achromatic pixels, so only pixels with saturation ≥ min_saturation and value ≥ min_value
//    vote, and the histogram is divided by the number of pixels in the window: it sums to the
//    window's chromatic fraction (1 for a fully coloured patch, 0 for grey tarmac or white
//    render). The sum itself is then a feature, and a few faint pixels in a grey window cannot
//    fake a confident hue.
//  - saturation histogram, 15 bins over [0,1], every pixel, sums to 1.
//  - hue standard deviation: circular, over the chromatic pixels, in turns (fraction of the hue
//    circle): sqrt(-2 ln R) / 2π with R the mean resultant length (R floored at 1e-6); 0 when no
//    pixel is chromatic.
//  - saturation standard deviation, [0,1] scale.
//  - texture: a SIFT descriptor (features2d; SURF is non-free) at the POI with keypoint size
//    inversely proportional to the point's depth (the descriptor window covers a fixed
//    physical patch, descriptor_patch_m wide), reduced from 128 to kDescriptorDims = 32 by
//    pooling its 4×4 spatial cells into 2×2 (keeping all 8 orientation bins) and L2-normalising. Pooling keeps the
//    descriptor's meaning without a learnt projection that the model would have to carry.
//  - normalised image position (u + ½) / width, (v + ½) / height ∈ [0,1].
//
// Image-only data (no depth): pass an empty depth vector; default_depth_m sets the scale.
#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "pipeline/features.hpp"

namespace semmap {

struct AppearanceOptions {
  /// Window edge for histograms and standard deviations [px] (paper: 15×15). Odd.
  int window_px = 15;
  /// Pixels below this saturation ([0,1]) have no meaningful hue and do not vote for hue.
  float min_saturation = 0.15f;
  /// Pixels below this value (brightness, [0,1]) have no meaningful hue either.
  float min_value = 0.1f;
  /// Compute the SIFT texture descriptor (feature_col::kDescriptor..). Only the
  /// extgeom-texture feature set uses it; it costs a scale-space pass per image.
  bool compute_descriptor = false;
  /// Physical width of the surface patch the descriptor describes [m].
  double descriptor_patch_m = 0.5;
  /// Focal length used to turn descriptor_patch_m into pixels [px]; set from K(0,0).
  double focal_px = 721.5;
  /// Depth assumed when none is given (image-only data) [m].
  double default_depth_m = 10.0;
  /// SIFT keypoint size is clamped to [min, max] [px]; the descriptor window is 6 × size, so
  /// the defaults span 12..96 px (near points would otherwise cost a third of the image each).
  double min_descriptor_size_px = 2.0;
  double max_descriptor_size_px = 16.0;

  bool isValid(std::string* why = nullptr) const;
};

/// The HSV planes and grey image of one frame, computed once and shared by all its POIs.
struct AppearanceImage {
  cv::Mat hue;         // CV_8U, 0..255 ↔ 0..360° (OpenCV's *_FULL hue)
  cv::Mat saturation;  // CV_8U, 0..255
  cv::Mat value;       // CV_8U, 0..255
  cv::Mat gray;        // CV_8U
  int width() const { return hue.cols; }
  int height() const { return hue.rows; }
};

/// Converts an 8-bit BGR image. Throws Error(kInvalidArgument, "image_bgr") when it is empty
/// or not CV_8UC3.
AppearanceImage prepareAppearanceImage(const cv::Mat& image_bgr);

/// SIFT keypoint size [px] for a point at depth_m (≤ 0: default_depth_m), clamped.
float descriptorSizePx(float depth_m, const AppearanceOptions& options);

/// Fills columns kImageX .. kFullDims-1 of `full` (row i ↔ uv_px[i]); descriptor columns are
/// zero unless options.compute_descriptor. Preconditions: full.rows() == uv_px.size(),
/// full.cols() == kFullDims, depth_m empty or of the same size, options.isValid().
/// Pixels outside the image are clamped to its border.
void computeAppearanceFeatures(const AppearanceImage& image, const std::vector<Eigen::Vector2f>& uv_px,
                               const std::vector<float>& depth_m, const AppearanceOptions& options,
                               FeatureMatrix& full);

/// Convenience for the trainer: prepareAppearanceImage + the above.
void computeAppearanceFeatures(const cv::Mat& image_bgr, const std::vector<Eigen::Vector2f>& uv_px,
                               const std::vector<float>& depth_m, const AppearanceOptions& options,
                               FeatureMatrix& full);

}  // namespace semmap

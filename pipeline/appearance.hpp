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
//  - texture (feature sets with a descriptor, FeatureSpec::descriptor()), at the POI, over a
//    window whose width is inversely proportional to the point's depth (it covers a fixed
//    physical patch, descriptor_patch_m wide; 6 × descriptorSizePx px), 2×2 spatial cells × 8
//    gradient orientations = kDescriptorDims = 32, L2-normalised (a flat patch stays zero):
//    * kSift: OpenCV's SIFT (features2d; the paper's SURF is non-free), its 4×4 cells pooled
//      into 2×2 (keeping all 8 orientation bins). Pooling keeps the descriptor's meaning
//      without a learnt projection that the model would have to carry. Costs a scale-space
//      pass per image and ~25 µs a point.
//    * kGradientHistogram (semmap's): central-difference gradients of the grey image, each
//      pixel's magnitude split linearly between its two nearest of 8 signed orientation bins
//      (45° apart, bin 0 = gradient along +u), summed per cell from 8 integral images of the
//      region the points reach — the cost per point is 128 look-ups whatever the window —
//      then L2-normalised, clipped at 0.2 and renormalised (as SIFT). No Gaussian weighting and
//      no spatial interpolation: a texture statistic, not a matching descriptor.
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
  /// Texture descriptor written to feature_col::kDescriptor.. (kNone: zeros). Callers set it
  /// from the model's FeatureSpec::descriptor().
  TextureDescriptor descriptor = TextureDescriptor::kNone;
  /// Physical width of the surface patch the descriptor describes [m].
  double descriptor_patch_m = 0.5;
  /// Focal length used to turn descriptor_patch_m into pixels [px]; set from K(0,0).
  double focal_px = 721.5;
  /// Depth assumed when none is given (image-only data) [m].
  double default_depth_m = 10.0;
  /// Descriptor size is clamped to [min, max] [px]; the descriptor window is 6 × size, so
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

/// Descriptor (SIFT keypoint) size [px] for a point at depth_m (≤ 0: default_depth_m), clamped;
/// the window is 6 × this wide.
float descriptorSizePx(float depth_m, const AppearanceOptions& options);

/// Fills columns kImageX .. kRemission-1 of `full` (row i ↔ uv_px[i]); descriptor columns are
/// zero when options.descriptor is kNone. Preconditions: full.rows() == uv_px.size(),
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

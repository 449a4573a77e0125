#pragma once
// Per-point feature vectors (Sec. 5, Table 2) and the feature sets of Table 3.
//
// Every point gets the *full* feature record below; a feature set is a choice of columns.
// Keeping one layout lets one extraction serve every feature set, and lets the model file
// name its feature set instead of storing column lists.
#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace semmap {

/// Columns of the full feature record.
namespace feature_col {
inline constexpr int kNormalCos = 0;    // |n · z| of the point's plane patch (Sec. 5.2)
inline constexpr int kPlaneFit = 1;     // smallest / largest singular value² of the patch fit
inline constexpr int kPatchSize = 2;    // largest × 2nd singular value / points, thresholded
inline constexpr int kHeight = 3;       // height above the ground plane [m], thresholded
inline constexpr int kImageX = 4;       // u / width  ∈ [0,1]
inline constexpr int kImageY = 5;       // v / height ∈ [0,1]
inline constexpr int kHueHist = 6;      // 15 bins (15×15 px window), sum = chromatic fraction ≤ 1 (appearance.hpp)
inline constexpr int kSatHist = 21;     // 15 bins, normalised to sum 1
inline constexpr int kHueStd = 36;      // standard deviation of hue in the window, [0,1] scale
inline constexpr int kSatStd = 37;      // standard deviation of saturation, [0,1] scale
inline constexpr int kDescriptor = 38;  // texture descriptor, 2×2 cells × 8 orientations, L2-normalised (appearance.hpp)
inline constexpr int kDescriptorDims = 32;
/// Lidar remission (intensity) of the point, [0,1] (not in the paper: Table 3 has no laser
/// intensity; `extgeom-remission` adds it to the geometry the scan alone gives).
inline constexpr int kRemission = kDescriptor + kDescriptorDims;
inline constexpr int kFullDims = kRemission + 1;
inline constexpr int kBins = 15;
}  // namespace feature_col

enum class FeatureSetKind { kMinimal, kIcra07, kExtGeom, kExtGeomTexture, kExtGeomRemission, kExtGeomHog, kExtGeomHogRemission };

/// The texture descriptor a feature set uses (appearance.hpp): SIFT (features2d), or semmap's
/// gradient-orientation histogram in the same 2×2×8 layout from integral images, whose cost
/// does not grow with the window.
enum class TextureDescriptor : std::uint8_t { kNone, kSift, kGradientHistogram };

/// A feature set of Table 3: minimal (33 dims), icra07 (35), extgeom (36),
/// extgeom-texture (36 + 32 SIFT descriptor dims); and semmap's, not the paper's:
/// extgeom-remission (37: extgeom + lidar remission), extgeom-hog (36 + 32 gradient-histogram
/// dims) and extgeom-hog-remission (69: both).
struct FeatureSpec {
  FeatureSetKind kind = FeatureSetKind::kExtGeom;

  static std::optional<FeatureSpec> fromName(const std::string& name);
  std::string name() const;
  /// Columns of the full record that this set uses, in order.
  std::vector<int> columns() const;
  int dims() const { return static_cast<int>(columns().size()); }
  TextureDescriptor descriptor() const;
  /// Columns that need the image (appearance + image position).
  static bool isAppearanceColumn(int col) { return col >= feature_col::kImageX && col != feature_col::kRemission; }
};

/// The remission column's value for a lidar intensity: clamped to [0,1], 0 when not finite.
inline float remissionFeature(float intensity) {
  return intensity >= 0.0f ? (intensity <= 1.0f ? intensity : 1.0f) : 0.0f;  // NaN → 0
}

/// Row-major N × kFullDims.
using FeatureMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

}  // namespace semmap

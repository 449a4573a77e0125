#pragma once
// Plane segmentation of a laser cloud and the 3D geometric features of Sec. 5.2.
//
// The cloud is cut into cubic cells; each cell gets a plane fitted by MLESAC (Torr & Zisserman
// 2000: the hypothesis maximising the likelihood of a Gaussian-inlier + uniform-outlier mixture
// wins, not the one with most inliers), refined by PCA of its inliers. Patches of neighbouring
// cells (26-neighbourhood) are merged when
//     |n_i · n_j| > cos(alpha_max)   and   ½ (d_ij + d_ji) < d_max
// (d_ij = distance of patch i's centroid to patch j's plane), with union-find; merged patches
// with more than N_min points are kept. A ground plane is fitted robustly to the low,
// near-horizontal patches (fallback: the nominal sensor height).
//
// Frames: everything is in the lidar frame (x forward, y left, z up), metres.
#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "pipeline/features.hpp"
#include "pipeline/frame.hpp"

namespace semmap {

struct PlaneOptions {
  /// Edge of the cubic cells [m]. Large enough that a cell holds a few scan rings at mid range,
  /// small enough that a cell rarely straddles two surfaces.
  double cell_size_m = 1.0;
  /// Cells with fewer points are not fitted (their points get the fallback features).
  int min_cell_points = 6;
  /// MLESAC inlier noise: standard deviation of point-to-plane residuals [m] (HDL-64E range
  /// noise is ~2 cm; a little more absorbs surface roughness such as kerbs and cobbles).
  double mlesac_sigma_m = 0.03;
  /// Hypotheses per cell at most; the loop exits early once `mlesac_confidence` is reached.
  int mlesac_max_iterations = 200;
  /// Probability that at least one all-inlier sample was drawn (adaptive stopping).
  double mlesac_confidence = 0.99;
  /// EM steps estimating the inlier fraction of one hypothesis (Torr & Zisserman use a few).
  int mlesac_em_iterations = 3;
  /// Hypotheses are scored on at most this many points of the cell (random subset); the final
  /// inlier set always uses every point. Bounds the cost of dense cells near the sensor.
  int mlesac_max_score_points = 128;
  /// A cell fit is rejected when its plane explains less than this fraction of the cell's
  /// points: a slice through foliage is not a surface (the points get the fallback features).
  double min_inlier_fraction = 0.4;
  /// A cell fit is rejected as degenerate (points on one scan line) when the standard deviation
  /// of its inliers along the second principal axis is below this [m].
  double min_plane_spread_m = 0.05;
  /// alpha_max: largest angle between the normals of merged neighbours [deg].
  double merge_max_angle_deg = 10.0;
  /// d_max: largest mean centroid-to-plane distance of merged neighbours [m].
  double merge_max_distance_m = 0.1;
  /// N_min: merged patches with at most this many points are discarded. Distinct from the
  /// MLESAC inlier threshold (3 sigma).
  int min_patch_points = 20;
  /// Normal of a point in no kept patch (foliage, kerbs, the foot of walls and cars, sparse
  /// range): PCA of the points in its fine cell of this edge and the 26 neighbouring fine cells
  /// (a cube of 3 × this edge) [m]. The coarse 27-cell neighbourhood (3 m) that gives such a
  /// point its plane_fit and patch_size mixes the road with the kerb, the wall and the bush
  /// beside it, so its normal says little about the surface under the point.
  double fine_normal_cell_m = 0.5;
  /// The fine neighbourhood gives the normal only when it holds at least this many points ...
  int fine_normal_min_points = 8;
  /// ... and spreads at least this far along its second principal axis [m] (standard deviation;
  /// 1.5 × the HDL-64E range noise, so that one noisy scan ring does not pass as a plane).
  /// Otherwise the coarse neighbourhood's normal (and its line rule) is used.
  double fine_normal_min_spread_m = 0.03;
  /// Patch-size feature cap: sqrt(λ1 λ2) of the patch (= s1·s2 / N) is clipped here [m²].
  double patch_size_cap_m2 = 10.0;
  /// Height feature is clipped to [height_min_m, height_max_m] above the ground plane.
  double height_min_m = -1.0;
  double height_max_m = 5.0;
  /// Nominal height of the lidar above the road [m]; the ground plane falls back to
  /// z = -nominal_sensor_height_m when no ground fit succeeds (KITTI HDL-64E: 1.73 m).
  double nominal_sensor_height_m = 1.73;
  /// Ground candidates: patches whose centroid lies within this of the nominal ground [m] ...
  double ground_search_band_m = 1.0;
  /// ... and whose normal is within this of the lidar z-axis [deg]. The fitted plane must also be.
  double ground_max_tilt_deg = 15.0;
  /// Seed of the MLESAC sampler (results are deterministic for a given seed and input).
  std::uint32_t seed = 42;

  /// True when every field is finite and in range; `why` names the first bad field.
  bool isValid(std::string* why = nullptr) const;
};

/// A planar patch: PCA of its points. `singular_values` are those of the centred N×3 point
/// matrix, descending (s1 ≥ s2 ≥ s3); `normal` is the right singular vector of s3, unit length.
struct PlanePatch {
  Eigen::Vector3f normal = Eigen::Vector3f::UnitZ();
  Eigen::Vector3f centroid = Eigen::Vector3f::Zero();
  Eigen::Vector3f singular_values = Eigen::Vector3f::Zero();
  /// Rows of the input cloud that belong to the patch.
  std::vector<std::uint32_t> indices;
};

/// Ground plane n·p + offset = 0 with n pointing up; height of p = n·p + offset [m].
struct GroundPlane {
  Eigen::Vector3f normal = Eigen::Vector3f::UnitZ();
  float offset_m = 1.73f;
  /// False when the nominal fallback was used.
  bool fitted = false;
  float height(const Eigen::Vector3f& p) const { return normal.dot(p) + offset_m; }
};

/// The geometric feature values a patch (or a point's neighbourhood) gives its points.
struct LocalShape {
  float normal_cos = 0.0f;  // |n · n_ground|
  float plane_fit = 1.0f;   // s3² / s1²
  float patch_size = 0.0f;  // min(s1·s2 / N, cap) [m²]
};

struct PlaneSegmentation {
  /// Kept (merged) patches, more than N_min points each.
  std::vector<PlanePatch> patches;
  /// Per input point: index into `patches`, or -1 when the point is in no kept patch.
  std::vector<std::int32_t> patch_of_point;
  GroundPlane ground;
  /// Shape of each kept patch, relative to `ground`.
  std::vector<LocalShape> patch_shape;
  /// Per input point: its cell, or -1 for a non-finite point.
  std::vector<std::int32_t> cell_of_point;
  /// Per cell: the fallback shape of its points that are in no kept patch (see
  /// geometricFeatures); only computed for cells that hold such points.
  std::vector<LocalShape> cell_shape;
  /// Per input point: |n · n_ground| of its fine neighbourhood (fine_normal_* options) for
  /// points in no kept patch whose fine neighbourhood defines a plane; NaN for every other point.
  std::vector<float> fine_normal_cos;
  /// Cells that held at least min_cell_points points / that produced a non-degenerate plane.
  std::size_t cells_fitted = 0;
  std::size_t cells_planar = 0;
};

/// MLESAC plane fit to `points` (rows of `cloud` listed in `rows`), refined by PCA of the
/// inliers (|residual| < 3 sigma). Returns false when fewer than 3 points or every sample was
/// degenerate. `inliers` receives the inlier rows. Exposed for tests and other plane fits.
bool fitPlaneMlesac(const PointMatrix& cloud, const std::vector<std::uint32_t>& rows,
                    double sigma_m, double outlier_range_m, const PlaneOptions& options,
                    std::uint32_t seed, PlanePatch* plane, std::vector<std::uint32_t>* inliers);

/// Segments `points` into plane patches and fits the ground plane (see file comment).
/// Precondition: options.isValid(). Non-finite points are ignored (patch_of_point = -1).
PlaneSegmentation segmentPlanes(const PointMatrix& points, const PlaneOptions& options);

/// Writes the 3D geometric columns (feature_col::kNormalCos .. kHeight) of `full` for the
/// points `rows` of `points` (row i of `full` ↔ point rows[i]), from `segmentation` as returned
/// by segmentPlanes on the same points. `full` must have rows.size() rows and at least
/// feature_col::kHeight + 1 columns; other columns are left untouched. Computing only the rows
/// that will be classified is what keeps the labeller's feature matrix small.
///
/// For a point in a kept patch: |n · n_ground|, s3² / s1², min(s1·s2 / N, cap), clipped height.
/// Fallback for a point in no kept patch (foliage, vehicles, sparse range): the same quantities
/// from a PCA of the points of its cell and the 26 neighbouring cells, except that normal_cos
/// comes from the smaller fine neighbourhood (PlaneOptions::fine_normal_cell_m) when that one
/// defines a plane (segmentation.fine_normal_cos is finite). If the coarse neighbourhood is
/// line-like (one scan ring, a pole), the normal is undetermined: normal_cos becomes the largest
/// cosine of any plane containing the line, sqrt(1 - (l · n_ground)²) (a ring on the road reads
/// as level, a pole as vertical), plane_fit 1 and patch_size 0. A point with fewer than 3
/// neighbours gets normal_cos 0, plane_fit 1, patch_size 0. Height never needs a patch.
void geometricFeatures(const PointMatrix& points, const PlaneSegmentation& segmentation,
                       const PlaneOptions& options, const std::vector<std::uint32_t>& rows,
                       FeatureMatrix& full);

/// The trainer's entry point: segmentPlanes + geometricFeatures. Resizes `full` to
/// points.rows() × kFullDims (zero-filled) and fills columns 0..3. Returns the segmentation.
PlaneSegmentation computeGeometricFeatures(const PointMatrix& points, const PlaneOptions& options,
                                           FeatureMatrix& full);

}  // namespace semmap

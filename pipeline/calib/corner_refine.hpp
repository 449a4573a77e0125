#pragma once
// Constrained non-linear refinement of the eight target corners (Sec. 5.1, last step of both the
// laser and the image branch): the corners move to agree with a sensor's measurements while
// complying with the target's geometry — side lengths, right angles, a flat parallelogram per
// rectangle, and the foreground's stand-off, offset and parallelism relative to the background.
//
// The geometry enters as soft constraints (residuals divided by a tolerance σ), so a target
// built slightly off its nominal sizes is not forced onto them: σ is the manufacturing
// tolerance. The sensor-specific measurement residuals are supplied by the caller, already
// divided by their own σ.
#include <Eigen/Core>
#include <array>
#include <functional>
#include <string>
#include <vector>

#include "pipeline/calib/least_squares.hpp"
#include "pipeline/calib/target.hpp"

namespace semmap::calib {

struct GeometryTolerances {
  /// Side lengths, parallelogram closure and the foreground's offset / stand-off [m].
  double length_m = 0.002;
  /// Right angles and parallelism of the two rectangles, as a cosine (≈ angle in rad).
  double angle_rad = 0.003;

  bool isValid(std::string* why = nullptr) const;
};

struct CornerRefineOptions {
  GeometryTolerances geometry;
  LmOptions lm;
};

/// Appends the caller's whitened measurement residuals for the given corners. The number of
/// residuals must not depend on the corner positions.
using CornerMeasurements = std::function<void(const TargetCorners& corners, std::vector<double>& residuals)>;

/// How far a set of corners is from the ideal target.
struct GeometryDeviation {
  double max_side_error_m = 0.0;     // largest |side length − nominal|
  double max_angle_error_deg = 0.0;  // largest deviation of a corner angle from 90°
  double standoff_error_m = 0.0;     // |measured stand-off − nominal|
};

struct CornerRefineResult {
  TargetCorners corners{};
  /// 3×3 covariance of each refined corner [m²]: the inverse Gauss–Newton Hessian of the
  /// whitened problem at the solution, scaled up by the reduced χ² when the residuals are larger
  /// than their σ claimed.
  std::array<Eigen::Matrix3d, kNumCorners> covariance{};
  LmSummary summary;
  GeometryDeviation before, after;
};

/// Appends the geometry residuals (whitened by `tol`) of `corners` for `spec`: per rectangle 4
/// side lengths, 3 parallelogram-closure components and 2 right angles; between the rectangles
/// 3 components of the foreground centre in the background frame and 3 parallelism cosines.
void appendGeometryResiduals(const TargetCorners& corners, const TargetSpec& spec, const GeometryTolerances& tol,
                             std::vector<double>& residuals);

GeometryDeviation geometryDeviation(const TargetCorners& corners, const TargetSpec& spec);

/// Frame of a rectangle measured by its four corners (0 background, 1 foreground): x along the
/// top/bottom edges (left → right), y along the sides (bottom → top), z = x × y (towards the
/// viewer), origin at the centroid. Columns of the returned rotation are x, y, z.
Eigen::Isometry3d rectangleFrame(const TargetCorners& corners, int rect);

/// Refines `initial` under the measurements and the geometry. Precondition: spec.isValid().
CornerRefineResult refineCorners(const TargetCorners& initial, const TargetSpec& spec,
                                 const CornerMeasurements& measurements, const CornerRefineOptions& options = {});

}  // namespace semmap::calib

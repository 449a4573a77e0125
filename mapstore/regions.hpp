#pragma once
// Merges a set of square grid cells into polygons (outer rings counter-clockwise, holes
// clockwise, as RFC 7946 asks), for GeoJSON class regions.
#include <Eigen/Core>
#include <cstdint>
#include <vector>

namespace semmap {

struct CellPolygon {
  /// Rings in cell-corner coordinates (integers): ring 0 is the outer boundary, the others
  /// holes. Each ring is closed (first vertex repeated at the end).
  std::vector<std::vector<Eigen::Vector2i>> rings;
};

/// Traces the boundary of the union of `cells` (cell (i, j) spans [i, i+1] × [j, j+1]).
/// Cells touching only at a corner become separate polygons. Duplicates are ignored.
std::vector<CellPolygon> traceRegions(const std::vector<Eigen::Vector2i>& cells);

/// Signed area of a closed ring (positive when counter-clockwise).
double signedArea(const std::vector<Eigen::Vector2i>& ring);

}  // namespace semmap

#pragma once
// A ray-castable set of primitives with uniform 2D grids over the ground plane as spatial index.
//
// Street scenes are long and flat (a 1 km street is 1 km × ~80 m × ~20 m), so 2D grids over
// x, y are both simple and fast: a ray walks the cells it crosses (Amanatides & Woo, "A fast
// voxel traversal algorithm", Eurographics 1987) and stops at the first cell that holds a hit
// nearer than the cell's exit. Two grids, because most primitives are flat ground strips:
//  - the ground layer: primitives within a thin height band (road, pavement, kerbs) — a ray
//    can only hit them while it is inside that band, so only those few cells are visited;
//  - objects: everything else (buildings, vehicles, plants), with a per-cell height bound so
//    rays passing above a cell's contents skip it.
// An infinite background plane (`Material::kField`) lies just below everything so that no
// downward ray escapes.
#include <cstdint>
#include <optional>
#include <vector>

#include "drivers/sim/primitives.hpp"

namespace semmap::sim {

struct SceneIndexParams {
  double cell_m = 4.0;                 // object grid cell edge; ~ a car, a bush
  /// Ground-layer cell edge: ground strips are long but narrow bands side by side, so small
  /// cells keep the strips per cell (and quad tests per ground ray) few.
  double ground_cell_m = 1.5;
  std::size_t max_cells = 4'000'000;   // cells grow when the scene is larger than this allows
  double field_z_m = -0.02;            // background plane height, just under the road (z = 0)
  /// Primitives no taller than this and entirely below ground_layer_top_m form the ground layer.
  double ground_layer_thickness_m = 0.5;
  double ground_layer_top_m = 1.0;
};

/// Per-thread scratch for ray casting (mailboxes: each primitive is tested once per ray even
/// when it spans many cells). Create one per thread and reuse it for all its rays.
class RayScratch {
 public:
  RayScratch() = default;

 private:
  friend class Scene;
  std::vector<std::uint32_t> stamp_;
  std::uint32_t ray_ = 0;
};

class Scene {
 public:
  /// Takes the primitives and builds the index. The background plane is appended as the last
  /// primitive (index size() - 1).
  explicit Scene(std::vector<Primitive> primitives, const SceneIndexParams& params = {});

  /// Nearest hit along `ray` with t in (t_min, t_max), including the background plane.
  /// Thread-safe; `scratch` must not be shared between threads.
  std::optional<Hit> intersect(const Ray& ray, double t_min, double t_max, RayScratch& scratch) const;
  /// The same without the index: tests every primitive (the reference for tests).
  std::optional<Hit> intersectBruteForce(const Ray& ray, double t_min, double t_max) const;

  std::size_t size() const { return primitives_.size(); }
  const Primitive& primitive(std::size_t i) const { return primitives_[i]; }
  const std::vector<Primitive>& primitives() const { return primitives_; }
  /// Index of the background plane.
  std::uint32_t fieldIndex() const { return field_index_; }
  /// Highest point of any primitive [m].
  double topZ() const { return top_z_; }
  /// How many primitives went into the ground layer (the rest are objects).
  std::size_t groundLayerSize() const { return ground_.members; }

  /// A uniform 2D grid of primitive indices (compressed rows).
  struct Grid {
    double x0 = 0.0, y0 = 0.0, cell_m = 1.0;
    int nx = 0, ny = 0;
    std::size_t members = 0;
    std::vector<std::uint32_t> begin;   // nx·ny + 1 offsets into items
    std::vector<std::uint32_t> items;
    std::vector<float> top_z;           // highest z of anything in the cell
  };

 private:
  void traverse(const Grid& grid, const Ray& ray, double t_min, double t_from, double t_to, RayScratch& scratch,
                std::optional<Hit>& best) const;

  std::vector<Primitive> primitives_;
  std::uint32_t field_index_ = 0;
  Grid ground_, objects_;
  double ground_z_min_ = 0.0, ground_z_max_ = 0.0;  // height band of the ground layer
  double top_z_ = 0.0;
};

}  // namespace semmap::sim

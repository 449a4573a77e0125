#include "drivers/sim/scene.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace semmap::sim {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

/// A quad of ±half_extent metres at height z: the background plane.
Primitive makeField(double z, double half_extent) {
  const std::array<Eigen::Vector3d, 4> v{Eigen::Vector3d(-half_extent, -half_extent, z),
                                         Eigen::Vector3d(half_extent, -half_extent, z),
                                         Eigen::Vector3d(half_extent, half_extent, z),
                                         Eigen::Vector3d(-half_extent, half_extent, z)};
  Primitive field =
      makeQuad(v, Material::kField, Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY(), Eigen::Vector2d::Zero());
  field.tint = Eigen::Vector3f(0.30f, 0.42f, 0.17f);  // meadow green
  return field;
}

/// Narrows [t0, t1] to where the ray's coordinate lies in [lo, hi]; false if that is empty.
bool clipSlab(double origin, double dir, double lo, double hi, double& t0, double& t1) {
  if (std::abs(dir) < 1e-15) return origin >= lo && origin <= hi && t0 <= t1;
  double a = (lo - origin) / dir, b = (hi - origin) / dir;
  if (a > b) std::swap(a, b);
  t0 = std::max(t0, a);
  t1 = std::min(t1, b);
  return t0 <= t1;
}

/// Cells a primitive may touch. Quads use their exact footprint row by row (ground strips of a
/// diagonal street cover far fewer cells than their bounding box); others their bounding box.
template <typename Visit>
void forEachCell(const Scene::Grid& g, const Primitive& p, Visit visit) {
  const Eigen::Vector3d lo = p.boundsMin(), hi = p.boundsMax();
  auto cx = [&](double x) { return std::clamp(static_cast<int>(std::floor((x - g.x0) / g.cell_m)), 0, g.nx - 1); };
  auto cy = [&](double y) { return std::clamp(static_cast<int>(std::floor((y - g.y0) / g.cell_m)), 0, g.ny - 1); };
  const int iy0 = cy(lo.y()), iy1 = cy(hi.y());
  for (int iy = iy0; iy <= iy1; ++iy) {
    int ix0 = cx(lo.x()), ix1 = cx(hi.x());
    if (p.shape == Shape::kQuad) {
      // x-extent of the polygon's edges clipped to this row of cells.
      const double ya = g.y0 + iy * g.cell_m, yb = ya + g.cell_m;
      double xmin = kInf, xmax = -kInf;
      for (int k = 0; k < 4; ++k) {
        const Eigen::Vector3d& a = p.vertex[k];
        const Eigen::Vector3d& b = p.vertex[(k + 1) % 4];
        double t0 = 0.0, t1 = 1.0;
        if (!clipSlab(a.y(), b.y() - a.y(), ya, yb, t0, t1)) continue;
        for (double t : {t0, t1}) {
          const double x = a.x() + t * (b.x() - a.x());
          xmin = std::min(xmin, x);
          xmax = std::max(xmax, x);
        }
      }
      if (xmin > xmax) continue;
      ix0 = cx(xmin);
      ix1 = cx(xmax);
    }
    for (int ix = ix0; ix <= ix1; ++ix) visit(static_cast<std::size_t>(iy) * g.nx + ix);
  }
}

Scene::Grid buildGrid(const std::vector<Primitive>& prims, const std::vector<std::uint32_t>& members,
                      double cell_m, std::size_t max_cells) {
  Scene::Grid g;
  g.members = members.size();
  if (members.empty()) return g;
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(kInf), hi = Eigen::Vector3d::Constant(-kInf);
  for (std::uint32_t i : members) {
    lo = lo.cwiseMin(prims[i].boundsMin());
    hi = hi.cwiseMax(prims[i].boundsMax());
  }
  const double width = std::max(hi.x() - lo.x(), 1e-3), depth = std::max(hi.y() - lo.y(), 1e-3);
  g.cell_m = std::max(cell_m, std::sqrt(width * depth / static_cast<double>(max_cells)));
  g.x0 = lo.x();
  g.y0 = lo.y();
  g.nx = std::max(1, static_cast<int>(std::ceil(width / g.cell_m)));
  g.ny = std::max(1, static_cast<int>(std::ceil(depth / g.cell_m)));
  const std::size_t cells = static_cast<std::size_t>(g.nx) * static_cast<std::size_t>(g.ny);
  // Two passes (count, then fill) into compressed rows: one allocation, contiguous cells.
  std::vector<std::uint32_t> count(cells + 1, 0);
  g.top_z.assign(cells, -std::numeric_limits<float>::infinity());
  for (std::uint32_t i : members) {
    const float top = static_cast<float>(prims[i].boundsMax().z());
    forEachCell(g, prims[i], [&](std::size_t c) {
      ++count[c + 1];
      g.top_z[c] = std::max(g.top_z[c], top);
    });
  }
  for (std::size_t c = 0; c < cells; ++c) count[c + 1] += count[c];
  g.begin = count;
  g.items.resize(g.begin.back());
  std::vector<std::uint32_t> fill(g.begin.begin(), g.begin.end() - 1);
  for (std::uint32_t i : members) forEachCell(g, prims[i], [&](std::size_t c) { g.items[fill[c]++] = i; });
  return g;
}

}  // namespace

Scene::Scene(std::vector<Primitive> primitives, const SceneIndexParams& params) : primitives_(std::move(primitives)) {
  std::vector<std::uint32_t> ground, objects;
  ground_z_min_ = kInf;
  ground_z_max_ = -kInf;
  top_z_ = 0.0;
  for (std::uint32_t i = 0; i < primitives_.size(); ++i) {
    const double z0 = primitives_[i].boundsMin().z(), z1 = primitives_[i].boundsMax().z();
    top_z_ = std::max(top_z_, z1);
    if (z1 - z0 <= params.ground_layer_thickness_m && z1 <= params.ground_layer_top_m) {
      ground.push_back(i);
      ground_z_min_ = std::min(ground_z_min_, z0);
      ground_z_max_ = std::max(ground_z_max_, z1);
    } else {
      objects.push_back(i);
    }
  }
  ground_ = buildGrid(primitives_, ground, params.ground_cell_m, params.max_cells);
  objects_ = buildGrid(primitives_, objects, params.cell_m, params.max_cells);
  field_index_ = static_cast<std::uint32_t>(primitives_.size());
  primitives_.push_back(makeField(params.field_z_m, 1.0e6));
}

void Scene::traverse(const Grid& g, const Ray& ray, double t_min, double t_from, double t_to, RayScratch& scratch,
                     std::optional<Hit>& best) const {
  if (g.nx == 0) return;
  double t_enter = t_from, t_exit = best ? std::min(best->t, t_to) : t_to;
  if (!clipSlab(ray.origin.x(), ray.dir.x(), g.x0, g.x0 + g.nx * g.cell_m, t_enter, t_exit) ||
      !clipSlab(ray.origin.y(), ray.dir.y(), g.y0, g.y0 + g.ny * g.cell_m, t_enter, t_exit)) {
    return;
  }
  const Eigen::Vector3d entry = ray.at(t_enter);
  int ix = std::clamp(static_cast<int>(std::floor((entry.x() - g.x0) / g.cell_m)), 0, g.nx - 1);
  int iy = std::clamp(static_cast<int>(std::floor((entry.y() - g.y0) / g.cell_m)), 0, g.ny - 1);
  const int step_x = ray.dir.x() >= 0 ? 1 : -1, step_y = ray.dir.y() >= 0 ? 1 : -1;
  auto firstBoundary = [&](double origin, double dir, double base, int index, int step) {
    if (std::abs(dir) < 1e-15) return kInf;
    return (base + (index + (step > 0 ? 1 : 0)) * g.cell_m - origin) / dir;
  };
  double t_next_x = firstBoundary(ray.origin.x(), ray.dir.x(), g.x0, ix, step_x);
  double t_next_y = firstBoundary(ray.origin.y(), ray.dir.y(), g.y0, iy, step_y);
  const double dt_x = std::abs(ray.dir.x()) < 1e-15 ? kInf : g.cell_m / std::abs(ray.dir.x());
  const double dt_y = std::abs(ray.dir.y()) < 1e-15 ? kInf : g.cell_m / std::abs(ray.dir.y());

  double t_in = t_enter;
  while (true) {
    const double t_out = std::min({t_next_x, t_next_y, t_exit});
    const std::size_t cell = static_cast<std::size_t>(iy) * g.nx + ix;
    const double z_low = ray.origin.z() + std::min(t_in * ray.dir.z(), t_out * ray.dir.z());
    if (z_low <= g.top_z[cell]) {
      for (std::uint32_t k = g.begin[cell]; k < g.begin[cell + 1]; ++k) {
        const std::uint32_t i = g.items[k];
        if (scratch.stamp_[i] == scratch.ray_) continue;  // already tested from another cell
        scratch.stamp_[i] = scratch.ray_;
        if (auto hit = sim::intersect(primitives_[i], ray, t_min, best ? std::min(best->t, t_to) : t_to)) {
          hit->primitive = i;
          best = hit;
        }
      }
    }
    if (best && best->t <= t_out) return;
    if (t_out >= t_exit) return;
    if (ray.dir.z() >= 0.0 && ray.origin.z() + t_out * ray.dir.z() > top_z_) return;  // only sky left
    if (t_next_x < t_next_y) {
      ix += step_x;
      t_in = t_next_x;
      t_next_x += dt_x;
    } else {
      iy += step_y;
      t_in = t_next_y;
      t_next_y += dt_y;
    }
    if (ix < 0 || ix >= g.nx || iy < 0 || iy >= g.ny) return;
  }
}

std::optional<Hit> Scene::intersect(const Ray& ray, double t_min, double t_max, RayScratch& scratch) const {
  std::optional<Hit> best = sim::intersect(primitives_[field_index_], ray, t_min, t_max);
  if (best) best->primitive = field_index_;
  if (scratch.stamp_.size() != primitives_.size()) scratch.stamp_.assign(primitives_.size(), 0);
  if (++scratch.ray_ == 0) {  // wrapped: old stamps could collide with new ray ids
    std::fill(scratch.stamp_.begin(), scratch.stamp_.end(), 0);
    scratch.ray_ = 1;
  }
  // The ground layer only where the ray is inside its height band, then objects up to that hit.
  double t_from = t_min, t_to = t_max;
  if (ground_.members > 0 && clipSlab(ray.origin.z(), ray.dir.z(), ground_z_min_, ground_z_max_, t_from, t_to)) {
    traverse(ground_, ray, t_min, std::max(t_min, t_from - 1e-9), t_to + 1e-9, scratch, best);
  }
  traverse(objects_, ray, t_min, t_min, best ? best->t : t_max, scratch, best);
  return best;
}

std::optional<Hit> Scene::intersectBruteForce(const Ray& ray, double t_min, double t_max) const {
  std::optional<Hit> best;
  for (std::uint32_t i = 0; i < primitives_.size(); ++i) {
    if (auto hit = sim::intersect(primitives_[i], ray, t_min, best ? best->t : t_max)) {
      hit->primitive = i;
      best = hit;
    }
  }
  return best;
}

}  // namespace semmap::sim

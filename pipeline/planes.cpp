#include "pipeline/planes.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <array>
#include <cassert>
#include <cmath>
#include <limits>
#include <numeric>
#include <random>

#include "pipeline/radix_sort.hpp"

namespace semmap {
namespace {

constexpr double kPi = 3.14159265358979323846;

// ---------------------------------------------------------------------------------------------
// PCA of a point set from its first and second moments. Accumulating moments (instead of
// keeping points) lets a cell's neighbourhood statistics be the sum of 27 cells' moments.
struct Moments {
  double n = 0;
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  Eigen::Matrix3d sum_sq = Eigen::Matrix3d::Zero();  // Σ p pᵀ

  void add(const Eigen::Vector3f& p) {
    const Eigen::Vector3d q = p.cast<double>();
    n += 1;
    sum += q;
    sum_sq.noalias() += q * q.transpose();
  }
  Moments& operator+=(const Moments& o) {
    n += o.n;
    sum += o.sum;
    sum_sq += o.sum_sq;
    return *this;
  }
};

struct Pca {
  Eigen::Vector3f centroid = Eigen::Vector3f::Zero();
  Eigen::Vector3d eigenvalues = Eigen::Vector3d::Zero();  // of the scatter matrix, descending
  Eigen::Vector3f major_axis = Eigen::Vector3f::UnitX();  // eigenvector of the largest
  Eigen::Vector3f normal = Eigen::Vector3f::UnitZ();      // eigenvector of the smallest
  double n = 0;
};

Pca pcaOf(const Moments& m) {
  Pca out;
  out.n = m.n;
  if (m.n <= 0) return out;
  const Eigen::Vector3d c = m.sum / m.n;
  // Scatter about the centroid: Σ (p - c)(p - c)ᵀ = Σ p pᵀ - n c cᵀ.
  Eigen::Matrix3d scatter = m.sum_sq - m.n * c * c.transpose();
  scatter = 0.5 * (scatter + scatter.transpose());
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(scatter);  // ascending eigenvalues
  const Eigen::Vector3d ev = eig.eigenvalues().cwiseMax(0.0);
  out.centroid = c.cast<float>();
  out.eigenvalues = Eigen::Vector3d(ev[2], ev[1], ev[0]);
  out.major_axis = eig.eigenvectors().col(2).cast<float>().normalized();
  out.normal = eig.eigenvectors().col(0).cast<float>().normalized();
  return out;
}

Moments momentsOf(const PointMatrix& cloud, const std::vector<std::uint32_t>& rows) {
  Moments m;
  for (const auto r : rows) m.add(cloud.row(r).head<3>().transpose());
  return m;
}

Eigen::Vector3f pointAt(const PointMatrix& cloud, std::uint32_t row) {
  return cloud.row(row).head<3>().transpose();
}

PlanePatch patchFromPca(const Pca& pca, std::vector<std::uint32_t> indices) {
  PlanePatch patch;
  patch.normal = pca.normal;
  patch.centroid = pca.centroid;
  patch.singular_values = pca.eigenvalues.cwiseSqrt().cast<float>();  // σ_i = sqrt(λ_i(scatter))
  patch.indices = std::move(indices);
  return patch;
}

/// Standard deviation of the points along their second principal axis [m].
double secondAxisSpread(const PlanePatch& patch) {
  const double n = static_cast<double>(patch.indices.size());
  return n > 0 ? patch.singular_values[1] / std::sqrt(n) : 0.0;
}

// ---------------------------------------------------------------------------------------------
// MLESAC scoring of one plane hypothesis over the scoring subset.
struct Hypothesis {
  Eigen::Vector3f normal;
  float offset;  // n·p + offset = 0
};

struct MixtureScore {
  double negative_log_likelihood = std::numeric_limits<double>::infinity();
  double inlier_fraction = 0;
};

/// Torr & Zisserman's mixture: p(e) = γ N(e; 0, σ²) + (1 - γ) / ν. γ is estimated by a few EM
/// steps for this hypothesis; the score is the negative log likelihood of the residuals.
MixtureScore scoreHypothesis(const std::vector<Eigen::Vector3f>& points, const Hypothesis& h, double sigma_m,
                             double outlier_range_m, int em_iterations, std::vector<double>& gauss) {
  const double inv_two_var = 1.0 / (2.0 * sigma_m * sigma_m);
  const double gauss_norm = 1.0 / (std::sqrt(2.0 * kPi) * sigma_m);
  const double uniform = 1.0 / outlier_range_m;
  gauss.resize(points.size());
  for (std::size_t k = 0; k < points.size(); ++k) {
    const double e = h.normal.dot(points[k]) + h.offset;
    const double z = e * e * inv_two_var;
    gauss[k] = z > 40.0 ? 0.0 : gauss_norm * std::exp(-z);  // beyond ~9σ the Gaussian is nil
  }
  double gamma = 0.5;
  for (int it = 0; it < em_iterations; ++it) {
    double responsibility = 0;
    for (const double g : gauss) {
      const double in = gamma * g;
      responsibility += in / (in + (1.0 - gamma) * uniform);
    }
    gamma = std::clamp(responsibility / static_cast<double>(gauss.size()), 1e-3, 1.0 - 1e-3);
  }
  MixtureScore score;
  score.negative_log_likelihood = 0;
  for (const double g : gauss) score.negative_log_likelihood -= std::log(gamma * g + (1.0 - gamma) * uniform);
  score.inlier_fraction = gamma;
  return score;
}

/// RANSAC's adaptive stopping rule for 3-point samples.
int requiredIterations(double inlier_fraction, double confidence, int max_iterations) {
  const double all_inlier = std::pow(std::clamp(inlier_fraction, 1e-6, 1.0 - 1e-9), 3);
  const double needed = std::log(1.0 - confidence) / std::log(1.0 - all_inlier);
  if (!std::isfinite(needed)) return max_iterations;
  return static_cast<int>(std::min<double>(max_iterations, std::ceil(needed)));
}

std::vector<std::uint32_t> inliersOf(const PointMatrix& cloud, const std::vector<std::uint32_t>& rows,
                                     const Eigen::Vector3f& normal, const Eigen::Vector3f& point_on_plane,
                                     double threshold_m) {
  std::vector<std::uint32_t> inliers;
  inliers.reserve(rows.size());
  for (const auto r : rows)
    if (std::abs(normal.dot(pointAt(cloud, r) - point_on_plane)) < threshold_m) inliers.push_back(r);
  return inliers;
}

// ---------------------------------------------------------------------------------------------
// The cell grid: points sorted by the key of their cubic cell.
struct Cell {
  std::uint64_t key = 0;
  std::array<int, 3> coord{};
  std::vector<std::uint32_t> rows;
};

constexpr int kKeyBits = 21;
constexpr std::int64_t kKeyOffset = std::int64_t{1} << (kKeyBits - 1);
constexpr std::int64_t kKeyMax = (std::int64_t{1} << kKeyBits) - 1;

std::uint64_t cellKey(const std::array<int, 3>& c) {
  return (static_cast<std::uint64_t>(c[0] + kKeyOffset) << (2 * kKeyBits)) |
         (static_cast<std::uint64_t>(c[1] + kKeyOffset) << kKeyBits) | static_cast<std::uint64_t>(c[2] + kKeyOffset);
}

/// Cell coordinate of p, or false when p is not finite or beyond the key's range (±1000 km at 1 m).
bool cellCoord(const Eigen::Vector3f& p, double cell_size_m, std::array<int, 3>* c) {
  for (int a = 0; a < 3; ++a) {
    const double v = std::floor(static_cast<double>(p[a]) / cell_size_m);
    if (!std::isfinite(v) || v + kKeyOffset < 0 || v + kKeyOffset > kKeyMax) return false;
    (*c)[a] = static_cast<int>(v);
  }
  return true;
}

class CellGrid {
 public:
  CellGrid(const PointMatrix& points, double cell_size_m) {
    const auto n = static_cast<std::size_t>(points.rows());
    cell_of_point_.assign(n, -1);
    std::vector<std::array<int, 3>> coords(n);
    std::vector<std::uint32_t> valid;
    valid.reserve(n);
    std::array<int, 3> lo{std::numeric_limits<int>::max(), std::numeric_limits<int>::max(), std::numeric_limits<int>::max()};
    std::array<int, 3> hi{std::numeric_limits<int>::min(), std::numeric_limits<int>::min(), std::numeric_limits<int>::min()};
    for (std::size_t i = 0; i < n; ++i) {
      auto& c = coords[i];
      if (!cellCoord(pointAt(points, static_cast<std::uint32_t>(i)), cell_size_m, &c)) continue;
      valid.push_back(static_cast<std::uint32_t>(i));
      for (int a = 0; a < 3; ++a) lo[a] = std::min(lo[a], c[a]), hi[a] = std::max(hi[a], c[a]);
    }
    if (valid.empty()) return;
    // Sorted by a dense key over the cells' bounding box: lexicographic in (x, y, z) like
    // cellKey, so the same order, but a few bits wide instead of 63 — two or three radix passes
    // instead of five or six. Ties keep their ascending point order.
    const auto span_y = static_cast<std::uint64_t>(hi[1] - lo[1] + 1), span_z = static_cast<std::uint64_t>(hi[2] - lo[2] + 1);
    auto dense = [&](std::uint32_t row) {
      const auto& c = coords[row];
      return (static_cast<std::uint64_t>(c[0] - lo[0]) * span_y + static_cast<std::uint64_t>(c[1] - lo[1])) * span_z +
             static_cast<std::uint64_t>(c[2] - lo[2]);
    };
    std::vector<std::pair<std::uint64_t, std::uint32_t>> keyed;
    keyed.reserve(valid.size());
    for (const std::uint32_t row : valid) keyed.emplace_back(dense(row), row);
    const std::uint64_t top = static_cast<std::uint64_t>(hi[0] - lo[0] + 1) * span_y * span_z - 1;  // largest key
    radixSort(keyed, [](const auto& e) { return e.first; }, std::max(1, static_cast<int>(std::bit_width(top))));
    for (std::size_t begin = 0; begin < keyed.size();) {
      std::size_t end = begin + 1;
      while (end < keyed.size() && keyed[end].first == keyed[begin].first) ++end;
      Cell& cell = cells_.emplace_back();
      cell.coord = coords[keyed[begin].second];
      cell.key = cellKey(cell.coord);
      cell.rows.reserve(end - begin);
      for (std::size_t k = begin; k < end; ++k) {
        cell.rows.push_back(keyed[k].second);
        cell_of_point_[keyed[k].second] = static_cast<std::int32_t>(cells_.size() - 1);
      }
      begin = end;
    }
  }

  const std::vector<Cell>& cells() const { return cells_; }
  std::int32_t cellOfPoint(std::size_t row) const { return cell_of_point_[row]; }

  /// Calls f(neighbour index) for each existing cell of the 26-neighbourhood of cell i, in
  /// (dx, dy, dz) order; with `forward_only`, only for the 13 neighbours with a larger key (each
  /// pair visited once). Cells are sorted by key, z last: the three cells (x+dx, y+dy, z−1..z+1)
  /// are consecutive, so one binary search per (dx, dy) finds them.
  template <typename F>
  void forEachNeighbour(std::size_t i, bool forward_only, F&& f) const {
    const auto& c = cells_[i].coord;
    for (int dx = -1; dx <= 1; ++dx)
      for (int dy = -1; dy <= 1; ++dy) {
        if (forward_only && (dx < 0 || (dx == 0 && dy < 0))) continue;  // every key there is smaller
        std::size_t j = lowerBound({c[0] + dx, c[1] + dy, c[2] - 1});
        for (int dz = -1; dz <= 1; ++dz) {
          const Cell* cell = j < cells_.size() ? &cells_[j] : nullptr;
          if (!cell || cell->coord[0] != c[0] + dx || cell->coord[1] != c[1] + dy || cell->coord[2] != c[2] + dz) continue;
          const std::size_t hit = j++;
          if ((dx == 0 && dy == 0 && dz == 0) || (forward_only && cells_[hit].key < cells_[i].key)) continue;
          f(hit);
        }
      }
  }

 private:
  /// Index of the first cell whose key is not below coord's (cells_.size() if none). Coords
  /// beyond the key's range compare as the range's ends, which no cell has.
  std::size_t lowerBound(const std::array<int, 3>& coord) const {
    std::array<int, 3> clamped;
    for (int a = 0; a < 3; ++a)
      clamped[a] = static_cast<int>(std::clamp<std::int64_t>(coord[a], -kKeyOffset, kKeyMax - kKeyOffset));
    const std::uint64_t key = cellKey(clamped);
    const auto it = std::lower_bound(cells_.begin(), cells_.end(), key,
                                     [](const Cell& cell, std::uint64_t k) { return cell.key < k; });
    return static_cast<std::size_t>(it - cells_.begin());
  }

  std::vector<Cell> cells_;
  std::vector<std::int32_t> cell_of_point_;
};

// ---------------------------------------------------------------------------------------------
class UnionFind {
 public:
  explicit UnionFind(std::size_t n) : parent_(n) { std::iota(parent_.begin(), parent_.end(), std::size_t{0}); }
  std::size_t find(std::size_t x) {
    while (parent_[x] != x) x = parent_[x] = parent_[parent_[x]];  // path halving
    return x;
  }
  void unite(std::size_t a, std::size_t b) {
    a = find(a);
    b = find(b);
    if (a != b) parent_[std::max(a, b)] = std::min(a, b);
  }

 private:
  std::vector<std::size_t> parent_;
};

/// The merge test of Sec. 5.2: normals within alpha_max and mean centroid-to-plane distance
/// below d_max.
bool shouldMerge(const PlanePatch& a, const PlanePatch& b, double min_cos, double max_distance_m) {
  if (std::abs(a.normal.dot(b.normal)) <= min_cos) return false;
  const double d_ab = std::abs(b.normal.dot(a.centroid - b.centroid));
  const double d_ba = std::abs(a.normal.dot(b.centroid - a.centroid));
  return 0.5 * (d_ab + d_ba) < max_distance_m;
}

std::uint32_t cellSeed(std::uint32_t seed, std::uint64_t key) {
  std::uint64_t h = key * 0x9E3779B97F4A7C15ull ^ seed;
  h ^= h >> 31;
  return static_cast<std::uint32_t>(h ^ (h >> 32));
}

/// Fits each populated cell; returns per cell the (non-degenerate) plane or an empty patch.
std::vector<PlanePatch> fitCells(const PointMatrix& points, const CellGrid& grid, const PlaneOptions& o,
                                 std::size_t* fitted) {
  std::vector<PlanePatch> planes(grid.cells().size());
  const double outlier_range_m = o.cell_size_m * std::sqrt(3.0);  // the cell's diagonal
  for (std::size_t i = 0; i < grid.cells().size(); ++i) {
    const Cell& cell = grid.cells()[i];
    if (static_cast<int>(cell.rows.size()) < o.min_cell_points) continue;
    ++*fitted;
    PlanePatch plane;
    std::vector<std::uint32_t> inliers;
    if (!fitPlaneMlesac(points, cell.rows, o.mlesac_sigma_m, outlier_range_m, o, cellSeed(o.seed, cell.key),
                        &plane, &inliers))
      continue;
    if (static_cast<double>(inliers.size()) < o.min_inlier_fraction * static_cast<double>(cell.rows.size())) continue;
    if (secondAxisSpread(plane) < o.min_plane_spread_m) continue;  // one scan line: plane undetermined
    planes[i] = std::move(plane);
  }
  return planes;
}

/// Union-find over the cell planes; returns the kept merged patches and, per cell, the kept
/// patch its plane ended up in (-1 for none).
std::vector<PlanePatch> mergeCells(const PointMatrix& points, const CellGrid& grid,
                                   const std::vector<PlanePatch>& cell_planes, const PlaneOptions& o,
                                   std::vector<std::int32_t>* patch_of_cell) {
  const double min_cos = std::cos(o.merge_max_angle_deg * kPi / 180.0);
  UnionFind groups(cell_planes.size());
  for (std::size_t i = 0; i < cell_planes.size(); ++i) {
    if (cell_planes[i].indices.empty()) continue;
    grid.forEachNeighbour(i, /*forward_only=*/true, [&](std::size_t j) {
      if (!cell_planes[j].indices.empty() && shouldMerge(cell_planes[i], cell_planes[j], min_cos, o.merge_max_distance_m))
        groups.unite(i, j);
    });
  }
  // Gather the inliers of each group (the root has the smallest index, so groups come out in
  // cell-key order and the result is deterministic).
  std::vector<int> patch_of_root(cell_planes.size(), -1);
  std::vector<std::vector<std::uint32_t>> members;
  for (std::size_t i = 0; i < cell_planes.size(); ++i) {
    if (cell_planes[i].indices.empty()) continue;
    const std::size_t root = groups.find(i);
    if (patch_of_root[root] < 0) {
      patch_of_root[root] = static_cast<int>(members.size());
      members.emplace_back();
    }
    auto& m = members[static_cast<std::size_t>(patch_of_root[root])];
    m.insert(m.end(), cell_planes[i].indices.begin(), cell_planes[i].indices.end());
  }
  std::vector<PlanePatch> patches;
  std::vector<std::int32_t> kept_of_member(members.size(), -1);
  for (std::size_t m = 0; m < members.size(); ++m) {
    auto& rows = members[m];
    if (static_cast<int>(rows.size()) <= o.min_patch_points) continue;
    radixSortValues(rows);
    const Pca pca = pcaOf(momentsOf(points, rows));
    kept_of_member[m] = static_cast<std::int32_t>(patches.size());
    patches.push_back(patchFromPca(pca, std::move(rows)));
  }
  patch_of_cell->assign(cell_planes.size(), -1);
  for (std::size_t i = 0; i < cell_planes.size(); ++i)
    if (!cell_planes[i].indices.empty())
      (*patch_of_cell)[i] = kept_of_member[static_cast<std::size_t>(patch_of_root[groups.find(i)])];
  return patches;
}

/// Points that their own cell's plane rejected (the foot of a wall in a floor cell, the floor
/// in a wall's cell, the points of a cell whose fit failed) join the kept patch of the
/// neighbouring cell plane (27-neighbourhood) they lie on, within 3 sigma; the nearest wins.
/// Without this, every surface would lose a cell-wide seam at each corner.
void adoptNeighbourInliers(const PointMatrix& points, const CellGrid& grid, const std::vector<PlanePatch>& cell_planes,
                           const std::vector<std::int32_t>& patch_of_cell, const PlaneOptions& o,
                           PlaneSegmentation& seg) {
  const float threshold_m = static_cast<float>(3.0 * o.mlesac_sigma_m);
  std::vector<std::size_t> planes_near;
  for (std::size_t i = 0; i < grid.cells().size(); ++i) {
    planes_near.clear();
    if (patch_of_cell[i] >= 0) planes_near.push_back(i);
    grid.forEachNeighbour(i, /*forward_only=*/false, [&](std::size_t j) {
      if (patch_of_cell[j] >= 0) planes_near.push_back(j);
    });
    if (planes_near.empty()) continue;
    for (const auto r : grid.cells()[i].rows) {
      if (seg.patch_of_point[r] >= 0) continue;
      const Eigen::Vector3f p = pointAt(points, r);
      float best = threshold_m;
      std::int32_t best_patch = -1;
      for (const auto j : planes_near) {
        const float d = std::abs(cell_planes[j].normal.dot(p - cell_planes[j].centroid));
        if (d < best) best = d, best_patch = patch_of_cell[j];
      }
      if (best_patch < 0) continue;
      seg.patch_of_point[r] = best_patch;
      seg.patches[static_cast<std::size_t>(best_patch)].indices.push_back(r);
    }
  }
  for (auto& patch : seg.patches) radixSortValues(patch.indices);
}

GroundPlane nominalGround(const PlaneOptions& o) {
  GroundPlane g;
  g.normal = Eigen::Vector3f::UnitZ();
  g.offset_m = static_cast<float>(o.nominal_sensor_height_m);
  g.fitted = false;
  return g;
}

/// MLESAC over the points of the low, near-horizontal patches. Roads are only approximately
/// planar over tens of metres, so the inlier noise is wider than a cell's.
GroundPlane fitGround(const PointMatrix& points, const std::vector<PlanePatch>& patches, const PlaneOptions& o) {
  const double min_cos = std::cos(o.ground_max_tilt_deg * kPi / 180.0);
  const float nominal_z = static_cast<float>(-o.nominal_sensor_height_m);
  std::vector<std::uint32_t> candidates;
  for (const auto& p : patches)
    if (std::abs(p.normal.z()) > min_cos && std::abs(p.centroid.z() - nominal_z) < o.ground_search_band_m)
      candidates.insert(candidates.end(), p.indices.begin(), p.indices.end());
  if (candidates.size() < 3) return nominalGround(o);
  // A stride subsample bounds the cost; the patches are spread over the scene, so is the sample.
  constexpr std::size_t kMaxGroundPoints = 4000;
  if (candidates.size() > kMaxGroundPoints) {
    radixSortValues(candidates);
    const std::size_t stride = (candidates.size() + kMaxGroundPoints - 1) / kMaxGroundPoints;
    std::vector<std::uint32_t> sub;
    for (std::size_t k = 0; k < candidates.size(); k += stride) sub.push_back(candidates[k]);
    candidates.swap(sub);
  }
  PlaneOptions ground_opts = o;
  ground_opts.mlesac_max_score_points = 512;
  const double ground_sigma_m = std::max(0.05, 2.0 * o.mlesac_sigma_m);
  PlanePatch plane;
  std::vector<std::uint32_t> inliers;
  if (!fitPlaneMlesac(points, candidates, ground_sigma_m, 2.0 * o.ground_search_band_m, ground_opts, o.seed, &plane,
                      &inliers))
    return nominalGround(o);
  Eigen::Vector3f n = plane.normal;
  if (n.z() < 0) n = -n;  // normals point up, so height is positive above the road
  if (n.z() < min_cos) return nominalGround(o);
  GroundPlane g;
  g.normal = n;
  g.offset_m = -n.dot(plane.centroid);
  g.fitted = true;
  return g;
}

LocalShape shapeOf(const Eigen::Vector3f& normal, const Eigen::Vector3d& eigenvalues, double n,
                   const Eigen::Vector3f& ground_normal, double size_cap_m2) {
  LocalShape v;
  v.normal_cos = std::min(1.0f, std::abs(normal.dot(ground_normal)));
  // s3² / s1² = λ3 / λ1: 0 for a perfect plane, 1 for an isotropic blob.
  v.plane_fit = eigenvalues[0] > 0 ? static_cast<float>(eigenvalues[2] / eigenvalues[0]) : 1.0f;
  // s1·s2 / N = sqrt(λ1 λ2) / N: an area-like extent [m²] independent of the point density.
  v.patch_size = static_cast<float>(std::min(size_cap_m2, std::sqrt(eigenvalues[0] * eigenvalues[1]) / n));
  return v;
}

/// Fallback for points in no kept patch: PCA of the point's cell and its 26 neighbours.
LocalShape neighbourhoodShape(const Pca& pca, const Eigen::Vector3f& ground_normal, const PlaneOptions& o) {
  LocalShape v;  // fewer than 3 points: normal_cos 0, plane_fit 1, patch_size 0
  if (pca.n < 3) return v;
  const double second_spread_m = std::sqrt(pca.eigenvalues[1] / pca.n);
  if (second_spread_m < o.min_plane_spread_m) {
    // Line-like: the most level plane containing the line has |n·g| = sqrt(1 - (l·g)²).
    const float l_dot_g = pca.major_axis.dot(ground_normal);
    v.normal_cos = std::sqrt(std::max(0.0f, 1.0f - l_dot_g * l_dot_g));
    return v;
  }
  return shapeOf(pca.normal, pca.eigenvalues, pca.n, ground_normal, o.patch_size_cap_m2);
}

/// |n · g| of the fine neighbourhood, or NaN when it holds too few points or is line-like.
float fineNormalCos(const Pca& pca, const Eigen::Vector3f& ground_normal, const PlaneOptions& o) {
  if (pca.n < o.fine_normal_min_points) return std::numeric_limits<float>::quiet_NaN();
  if (std::sqrt(pca.eigenvalues[1] / pca.n) < o.fine_normal_min_spread_m) return std::numeric_limits<float>::quiet_NaN();
  return std::min(1.0f, std::abs(pca.normal.dot(ground_normal)));
}

/// Fills seg.fine_normal_cos for the points in no kept patch: the normal of the fine cell grid's
/// 27-neighbourhood, computed once per fine cell that holds such points.
void computeFineNormals(const PointMatrix& points, const PlaneOptions& o, PlaneSegmentation& seg) {
  seg.fine_normal_cos.assign(static_cast<std::size_t>(points.rows()), std::numeric_limits<float>::quiet_NaN());
  const CellGrid fine(points, o.fine_normal_cell_m);
  const std::size_t n_cells = fine.cells().size();
  std::vector<Moments> moments(n_cells);
  std::vector<std::uint8_t> needs_normal(n_cells, 0);
  for (std::size_t i = 0; i < n_cells; ++i)
    for (const auto r : fine.cells()[i].rows) {
      moments[i].add(pointAt(points, r));
      if (seg.patch_of_point[r] < 0) needs_normal[i] = 1;
    }
  for (std::size_t i = 0; i < n_cells; ++i) {
    if (!needs_normal[i]) continue;
    Moments m = moments[i];
    fine.forEachNeighbour(i, /*forward_only=*/false, [&](std::size_t j) { m += moments[j]; });
    const float c = fineNormalCos(pcaOf(m), seg.ground.normal, o);
    for (const auto r : fine.cells()[i].rows)
      if (seg.patch_of_point[r] < 0) seg.fine_normal_cos[r] = c;
  }
}

/// Fills seg.patch_shape, seg.cell_of_point and seg.cell_shape (for cells holding points that
/// are in no kept patch) once the ground normal is known.
void computeShapes(const PointMatrix& points, const CellGrid& grid, const PlaneOptions& o, PlaneSegmentation& seg) {
  const Eigen::Vector3f& g = seg.ground.normal;
  seg.patch_shape.resize(seg.patches.size());
  for (std::size_t k = 0; k < seg.patches.size(); ++k) {
    const auto& p = seg.patches[k];
    const Eigen::Vector3d ev = p.singular_values.cast<double>().cwiseAbs2();
    seg.patch_shape[k] = shapeOf(p.normal, ev, static_cast<double>(p.indices.size()), g, o.patch_size_cap_m2);
  }
  const std::size_t n_cells = grid.cells().size();
  seg.cell_of_point.resize(static_cast<std::size_t>(points.rows()));
  std::vector<std::uint8_t> needs_shape(n_cells, 0);
  for (std::size_t r = 0; r < seg.cell_of_point.size(); ++r) {
    seg.cell_of_point[r] = grid.cellOfPoint(r);
    if (seg.cell_of_point[r] >= 0 && seg.patch_of_point[r] < 0) needs_shape[static_cast<std::size_t>(seg.cell_of_point[r])] = 1;
  }
  std::vector<Moments> moments(n_cells);
  for (std::size_t i = 0; i < n_cells; ++i)
    for (const auto r : grid.cells()[i].rows) moments[i].add(pointAt(points, r));
  seg.cell_shape.assign(n_cells, LocalShape{});
  for (std::size_t i = 0; i < n_cells; ++i) {
    if (!needs_shape[i]) continue;
    Moments m = moments[i];
    grid.forEachNeighbour(i, /*forward_only=*/false, [&](std::size_t j) { m += moments[j]; });
    seg.cell_shape[i] = neighbourhoodShape(pcaOf(m), g, o);
  }
  computeFineNormals(points, o, seg);
}

}  // namespace

bool PlaneOptions::isValid(std::string* why) const {
  auto fail = [&](const char* m) {
    if (why) *why = m;
    return false;
  };
  auto positive = [](double v) { return std::isfinite(v) && v > 0; };
  if (!positive(cell_size_m)) return fail("cell_size_m must be positive and finite");
  if (min_cell_points < 3) return fail("min_cell_points must be at least 3");
  if (!positive(mlesac_sigma_m)) return fail("mlesac_sigma_m must be positive");
  if (mlesac_max_iterations < 1) return fail("mlesac_max_iterations must be at least 1");
  if (!(mlesac_confidence > 0 && mlesac_confidence < 1)) return fail("mlesac_confidence must be in (0,1)");
  if (mlesac_em_iterations < 1) return fail("mlesac_em_iterations must be at least 1");
  if (mlesac_max_score_points < 3) return fail("mlesac_max_score_points must be at least 3");
  if (!(min_inlier_fraction >= 0 && min_inlier_fraction <= 1)) return fail("min_inlier_fraction must be in [0,1]");
  if (!(std::isfinite(min_plane_spread_m) && min_plane_spread_m >= 0)) return fail("min_plane_spread_m must be >= 0");
  if (!(merge_max_angle_deg >= 0 && merge_max_angle_deg < 90)) return fail("merge_max_angle_deg must be in [0,90)");
  if (!positive(merge_max_distance_m)) return fail("merge_max_distance_m must be positive");
  if (min_patch_points < 0) return fail("min_patch_points must be >= 0");
  if (!positive(fine_normal_cell_m)) return fail("fine_normal_cell_m must be positive and finite");
  if (fine_normal_min_points < 3) return fail("fine_normal_min_points must be at least 3");
  if (!(std::isfinite(fine_normal_min_spread_m) && fine_normal_min_spread_m >= 0))
    return fail("fine_normal_min_spread_m must be >= 0");
  if (!positive(patch_size_cap_m2)) return fail("patch_size_cap_m2 must be positive");
  if (!(std::isfinite(height_min_m) && std::isfinite(height_max_m) && height_min_m < height_max_m))
    return fail("height_min_m must be below height_max_m");
  if (!(std::isfinite(nominal_sensor_height_m))) return fail("nominal_sensor_height_m must be finite");
  if (!positive(ground_search_band_m)) return fail("ground_search_band_m must be positive");
  if (!(ground_max_tilt_deg > 0 && ground_max_tilt_deg < 90)) return fail("ground_max_tilt_deg must be in (0,90)");
  return true;
}

bool fitPlaneMlesac(const PointMatrix& cloud, const std::vector<std::uint32_t>& rows, double sigma_m,
                    double outlier_range_m, const PlaneOptions& options, std::uint32_t seed, PlanePatch* plane,
                    std::vector<std::uint32_t>* inliers) {
  assert(plane && inliers && sigma_m > 0 && outlier_range_m > 0);
  if (rows.size() < 3) return false;
  std::mt19937 rng(seed);
  // Scoring subset: a random sample of the rows when there are many (partial Fisher-Yates).
  std::vector<std::uint32_t> pool = rows;
  const std::size_t n_score = std::min(pool.size(), static_cast<std::size_t>(options.mlesac_max_score_points));
  for (std::size_t k = 0; k < n_score; ++k) {
    std::uniform_int_distribution<std::size_t> pick(k, pool.size() - 1);
    std::swap(pool[k], pool[pick(rng)]);
  }
  std::vector<Eigen::Vector3f> score_points(n_score);
  for (std::size_t k = 0; k < n_score; ++k) score_points[k] = pointAt(cloud, pool[k]);

  std::uniform_int_distribution<std::size_t> pick_row(0, rows.size() - 1);
  std::vector<double> gauss;
  MixtureScore best;
  Hypothesis best_h{Eigen::Vector3f::UnitZ(), 0.0f};
  int required = options.mlesac_max_iterations;
  for (int it = 0; it < required; ++it) {
    const Eigen::Vector3f a = pointAt(cloud, rows[pick_row(rng)]);
    const Eigen::Vector3f b = pointAt(cloud, rows[pick_row(rng)]);
    const Eigen::Vector3f c = pointAt(cloud, rows[pick_row(rng)]);
    Eigen::Vector3f n = (b - a).cross(c - a);
    const float norm = n.norm();
    // Collinear or repeated samples (a scan line) define no plane.
    if (!(norm > 1e-6f * std::max(1.0f, (b - a).squaredNorm() + (c - a).squaredNorm()))) continue;
    n /= norm;
    const Hypothesis h{n, -n.dot(a)};
    const MixtureScore s = scoreHypothesis(score_points, h, sigma_m, outlier_range_m, options.mlesac_em_iterations, gauss);
    if (s.negative_log_likelihood < best.negative_log_likelihood) {
      best = s;
      best_h = h;
      required = requiredIterations(s.inlier_fraction, options.mlesac_confidence, options.mlesac_max_iterations);
    }
  }
  if (!std::isfinite(best.negative_log_likelihood)) return false;

  // Refine: PCA of the 3σ inliers, then once more with the refined plane's inliers.
  const double threshold_m = 3.0 * sigma_m;
  Eigen::Vector3f normal = best_h.normal;
  Eigen::Vector3f on_plane = -best_h.offset * best_h.normal;
  std::vector<std::uint32_t> in;
  Pca pca;
  for (int pass = 0; pass < 2; ++pass) {
    in = inliersOf(cloud, rows, normal, on_plane, threshold_m);
    if (in.size() < 3) return false;
    pca = pcaOf(momentsOf(cloud, in));
    normal = pca.normal;
    on_plane = pca.centroid;
  }
  *plane = patchFromPca(pca, in);
  *inliers = std::move(in);
  return true;
}

PlaneSegmentation segmentPlanes(const PointMatrix& points, const PlaneOptions& options) {
  assert(options.isValid());
  PlaneSegmentation out;
  out.patch_of_point.assign(static_cast<std::size_t>(points.rows()), -1);
  const CellGrid grid(points, options.cell_size_m);
  std::vector<PlanePatch> cell_planes = fitCells(points, grid, options, &out.cells_fitted);
  for (const auto& p : cell_planes) out.cells_planar += p.indices.empty() ? 0 : 1;
  std::vector<std::int32_t> patch_of_cell;
  out.patches = mergeCells(points, grid, cell_planes, options, &patch_of_cell);
  for (std::size_t k = 0; k < out.patches.size(); ++k)
    for (const auto r : out.patches[k].indices) out.patch_of_point[r] = static_cast<std::int32_t>(k);
  adoptNeighbourInliers(points, grid, cell_planes, patch_of_cell, options, out);
  out.ground = fitGround(points, out.patches, options);
  computeShapes(points, grid, options, out);
  return out;
}

void geometricFeatures(const PointMatrix& points, const PlaneSegmentation& seg, const PlaneOptions& options,
                       const std::vector<std::uint32_t>& rows, FeatureMatrix& full) {
  using namespace feature_col;
  assert(full.rows() == static_cast<Eigen::Index>(rows.size()) && full.cols() > kHeight);
  assert(seg.patch_of_point.size() == static_cast<std::size_t>(points.rows()));
  assert(seg.cell_of_point.size() == seg.patch_of_point.size());
  assert(seg.fine_normal_cos.size() == seg.patch_of_point.size());
  const float h_min = static_cast<float>(options.height_min_m), h_max = static_cast<float>(options.height_max_m);
  const bool with_remission = full.cols() > kRemission;  // the full record, not columns 0..3 only
  for (std::size_t k = 0; k < rows.size(); ++k) {
    const auto i = static_cast<Eigen::Index>(k);
    const std::size_t row = rows[k];
    assert(row < seg.patch_of_point.size());
    LocalShape v;  // non-finite points keep the "no neighbours" values
    if (seg.patch_of_point[row] >= 0)
      v = seg.patch_shape[static_cast<std::size_t>(seg.patch_of_point[row])];
    else if (seg.cell_of_point[row] >= 0) {
      v = seg.cell_shape[static_cast<std::size_t>(seg.cell_of_point[row])];
      if (std::isfinite(seg.fine_normal_cos[row])) v.normal_cos = seg.fine_normal_cos[row];
    }
    const Eigen::Vector3f p = pointAt(points, rows[k]);
    const float h = p.allFinite() ? seg.ground.height(p) : 0.0f;
    full(i, kNormalCos) = v.normal_cos;
    full(i, kPlaneFit) = v.plane_fit;
    full(i, kPatchSize) = v.patch_size;
    full(i, kHeight) = std::clamp(h, h_min, h_max);
    if (with_remission) full(i, kRemission) = remissionFeature(points(static_cast<Eigen::Index>(row), 3));
  }
}

PlaneSegmentation computeGeometricFeatures(const PointMatrix& points, const PlaneOptions& options,
                                           FeatureMatrix& full) {
  full.setZero(points.rows(), feature_col::kFullDims);
  PlaneSegmentation seg = segmentPlanes(points, options);
  std::vector<std::uint32_t> all(static_cast<std::size_t>(points.rows()));
  std::iota(all.begin(), all.end(), 0u);
  geometricFeatures(points, seg, options, all, full);
  return seg;
}

}  // namespace semmap

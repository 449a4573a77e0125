#include "pipeline/splitmix64.hpp"
#include "pipeline/calib/laser_target.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cassert>
#include <cmath>
#include <map>
#include <numeric>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <unordered_map>

namespace semmap::calib {
namespace {

constexpr double kDegToRad = M_PI / 180.0;
constexpr int kNoPlane = -1;

using Rng = SplitMix64;  // results must not depend on the standard library's distributions

Eigen::Vector3d pointAt(const PointMatrix& p, std::uint32_t row) {
  return {double(p(row, 0)), double(p(row, 1)), double(p(row, 2))};
}

/// Least-squares plane (PCA) of the given rows, normal towards the origin (the sensor).
LaserPlane fitPlanePca(const PointMatrix& points, const std::vector<std::uint32_t>& rows) {
  LaserPlane plane;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (auto r : rows) mean += pointAt(points, r);
  mean /= std::max<std::size_t>(rows.size(), 1);
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (auto r : rows) {
    const Eigen::Vector3d d = pointAt(points, r) - mean;
    cov += d * d.transpose();
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
  plane.normal = eig.eigenvectors().col(0);
  if (plane.normal.dot(mean) > 0) plane.normal = -plane.normal;
  plane.centroid = mean;
  plane.fit_points = static_cast<int>(rows.size());
  plane.rms_m = rows.empty() ? 0.0 : std::sqrt(std::max(eig.eigenvalues()[0], 0.0) / rows.size());
  plane.spread_m = rows.empty() ? 0.0 : std::sqrt(std::max(eig.eigenvalues()[1], 0.0) / rows.size());
  return plane;
}

// ---------------------------------------------------------------------------------------------
// Iterative MLESAC plane extraction

struct Segment {
  LaserPlane plane;
  std::vector<std::uint32_t> members;
  Eigen::Vector2d extent = Eigen::Vector2d::Zero();  // larger, smaller side of its min-area rectangle [m]
};

/// Negative log-likelihood of residuals under γ·N(0,σ²) + (1−γ)·U(ν), γ estimated by EM.
/// `gauss` is scratch space for the residuals' Gaussian kernels, computed once.
double mlesacCost(const std::vector<double>& residuals, double sigma, double nu, int em_iterations,
                  std::vector<double>& gauss) {
  const double norm = 1.0 / (std::sqrt(2.0 * M_PI) * sigma);
  const double p_out = 1.0 / nu;
  gauss.resize(residuals.size());
  for (std::size_t i = 0; i < residuals.size(); ++i) {
    const double z2 = residuals[i] * residuals[i] / (sigma * sigma);
    gauss[i] = z2 > 64.0 ? 0.0 : norm * std::exp(-0.5 * z2);  // beyond 8σ: no inlier mass
  }
  double gamma = 0.5;
  for (int it = 0; it < em_iterations; ++it) {
    double sum = 0.0;
    for (double g : gauss) {
      const double p_in = gamma * g;
      sum += p_in / (p_in + (1.0 - gamma) * p_out);
    }
    gamma = std::clamp(sum / residuals.size(), 1e-6, 1.0 - 1e-6);
  }
  double cost = 0.0;
  for (double g : gauss) cost -= std::log(gamma * g + (1.0 - gamma) * p_out);
  return cost;
}

std::optional<LaserPlane> mlesacPlane(const PointMatrix& points, const std::vector<std::uint32_t>& pool, Rng& rng,
                                      const LaserTargetOptions& o) {
  if (pool.size() < 3) return std::nullopt;
  std::vector<std::uint32_t> scored;
  const std::size_t n_score = std::min<std::size_t>(pool.size(), static_cast<std::size_t>(o.mlesac_max_score_points));
  for (std::size_t k = 0; k < n_score; ++k) scored.push_back(pool[rng.below(pool.size())]);
  // ν: the width over which outlier residuals spread — the pool's extent.
  Eigen::Vector3d lo = pointAt(points, scored[0]), hi = lo;
  for (auto r : scored) {
    lo = lo.cwiseMin(pointAt(points, r));
    hi = hi.cwiseMax(pointAt(points, r));
  }
  const double nu = std::max((hi - lo).norm(), 10.0 * o.plane_sigma_m);
  std::optional<LaserPlane> best;
  double best_cost = INFINITY;
  std::vector<double> res(scored.size()), gauss;
  std::vector<Eigen::Vector3d> scored_points;
  for (auto r : scored) scored_points.push_back(pointAt(points, r));
  for (int it = 0; it < o.mlesac_iterations; ++it) {
    const Eigen::Vector3d a = pointAt(points, pool[rng.below(pool.size())]);
    const Eigen::Vector3d b = pointAt(points, pool[rng.below(pool.size())]);
    const Eigen::Vector3d c = pointAt(points, pool[rng.below(pool.size())]);
    Eigen::Vector3d n = (b - a).cross(c - a);
    if (n.norm() < 1e-6) continue;
    n.normalize();
    for (std::size_t k = 0; k < scored.size(); ++k) res[k] = n.dot(scored_points[k] - a);
    const double cost = mlesacCost(res, o.plane_sigma_m, nu, o.mlesac_em_iterations, gauss);
    if (cost < best_cost) {
      best_cost = cost;
      LaserPlane p;
      p.normal = n.dot(a) > 0 ? Eigen::Vector3d(-n) : n;
      p.centroid = a;
      best = p;
    }
  }
  return best;
}

std::vector<std::uint32_t> inliersOf(const PointMatrix& points, const std::vector<std::uint32_t>& pool,
                                     const LaserPlane& plane, double threshold) {
  std::vector<std::uint32_t> in;
  for (auto r : pool)
    if (std::abs(plane.signedDistance(pointAt(points, r))) < threshold) in.push_back(r);
  return in;
}

/// Orthonormal in-plane basis: ey is the sensor's up axis (z) projected into the plane, ex = ey × n
/// (to the right as seen from the sensor's side).
struct PlaneBasis {
  Eigen::Vector3d origin, ex, ey, n;
  static std::optional<PlaneBasis> of(const LaserPlane& plane) {
    const Eigen::Vector3d up = Eigen::Vector3d::UnitZ();
    Eigen::Vector3d ey = up - up.dot(plane.normal) * plane.normal;
    if (ey.norm() < 0.3) return std::nullopt;  // plane within ~17° of horizontal: not a target face
    ey.normalize();
    return PlaneBasis{plane.centroid, ey.cross(plane.normal), ey, plane.normal};
  }
  Eigen::Vector2d to2d(const Eigen::Vector3d& p) const { return {ex.dot(p - origin), ey.dot(p - origin)}; }
  Eigen::Vector3d to3d(const Eigen::Vector2d& q) const { return origin + q.x() * ex + q.y() * ey; }
  /// Any in-plane basis for horizontal planes too (used only for clustering).
  static PlaneBasis anyOf(const LaserPlane& plane) {
    if (auto b = of(plane)) return *b;
    Eigen::Vector3d ex = plane.normal.cross(Eigen::Vector3d::UnitX());
    if (ex.norm() < 0.5) ex = plane.normal.cross(Eigen::Vector3d::UnitY());
    ex.normalize();
    return PlaneBasis{plane.centroid, ex, plane.normal.cross(ex), plane.normal};
  }
};

/// Largest 8-connected cluster of the inliers on an in-plane grid; the others stay in the pool.
std::vector<std::uint32_t> largestCluster(const PointMatrix& points, const std::vector<std::uint32_t>& inliers,
                                          const LaserPlane& plane, double cell) {
  const PlaneBasis basis = PlaneBasis::anyOf(plane);
  auto key = [](long long i, long long j) { return (i << 32) ^ (j & 0xffffffffLL); };
  std::unordered_map<long long, int> cell_of;
  std::vector<std::pair<long long, long long>> cells;
  std::vector<int> cell_index(inliers.size());
  for (std::size_t k = 0; k < inliers.size(); ++k) {
    const Eigen::Vector2d q = basis.to2d(pointAt(points, inliers[k]));
    const long long i = static_cast<long long>(std::floor(q.x() / cell));
    const long long j = static_cast<long long>(std::floor(q.y() / cell));
    auto [it, inserted] = cell_of.emplace(key(i, j), static_cast<int>(cells.size()));
    if (inserted) cells.emplace_back(i, j);
    cell_index[k] = it->second;
  }
  std::vector<int> parent(cells.size());
  std::iota(parent.begin(), parent.end(), 0);
  auto find = [&](int x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  };
  for (std::size_t c = 0; c < cells.size(); ++c)
    for (int di = -1; di <= 1; ++di)
      for (int dj = -1; dj <= 1; ++dj) {
        auto it = cell_of.find(key(cells[c].first + di, cells[c].second + dj));
        if (it != cell_of.end()) parent[find(static_cast<int>(c))] = find(it->second);
      }
  std::unordered_map<int, std::size_t> count;
  for (int ci : cell_index) ++count[find(ci)];
  int best_root = -1;
  std::size_t best_count = 0;
  for (auto [root, n] : count)
    if (n > best_count || (n == best_count && root < best_root)) best_root = root, best_count = n;
  std::vector<std::uint32_t> members;
  for (std::size_t k = 0; k < inliers.size(); ++k)
    if (find(cell_index[k]) == best_root) members.push_back(inliers[k]);
  return members;
}

Eigen::Vector2d segmentExtent(const PointMatrix& points, const std::vector<std::uint32_t>& rows, const LaserPlane& plane) {
  const PlaneBasis basis = PlaneBasis::anyOf(plane);
  std::vector<cv::Point2f> q;
  q.reserve(rows.size());
  for (auto r : rows) {
    const Eigen::Vector2d p = basis.to2d(pointAt(points, r));
    q.emplace_back(static_cast<float>(p.x()), static_cast<float>(p.y()));
  }
  const cv::RotatedRect rect = cv::minAreaRect(q);
  return {std::max(rect.size.width, rect.size.height), std::min(rect.size.width, rect.size.height)};
}

std::vector<Segment> extractPlanes(const PointMatrix& points, std::vector<std::uint32_t> pool,
                                   const LaserTargetOptions& o) {
  Rng rng(o.seed);
  std::vector<Segment> segments;
  const double threshold = 3.0 * o.plane_sigma_m;
  while (static_cast<int>(segments.size()) < o.max_planes && static_cast<int>(pool.size()) >= o.min_plane_points) {
    auto hypothesis = mlesacPlane(points, pool, rng, o);
    if (!hypothesis) break;
    // Least-squares polish of the winning hypothesis on its inliers (twice: the inlier set moves).
    LaserPlane plane = *hypothesis;
    std::vector<std::uint32_t> inliers = inliersOf(points, pool, plane, threshold);
    for (int round = 0; round < 2 && inliers.size() >= 3; ++round) {
      plane = fitPlanePca(points, inliers);
      inliers = inliersOf(points, pool, plane, threshold);
    }
    if (static_cast<int>(inliers.size()) < o.min_plane_points) break;
    std::vector<std::uint32_t> members = largestCluster(points, inliers, plane, o.cluster_cell_m);
    if (static_cast<int>(members.size()) < o.min_plane_points) {
      // The best plane's points are scattered: nothing planar and connected is left.
      break;
    }
    Segment s;
    s.plane = fitPlanePca(points, members);
    s.members = members;
    s.extent = segmentExtent(points, members, s.plane);
    // Every inlier leaves the pool, not only the segment: a large plane (the ground) falls apart
    // into many clusters at range and would otherwise be found again and again.
    std::vector<char> taken(points.rows(), 0);
    for (auto r : inliers) taken[r] = 1;
    pool.erase(std::remove_if(pool.begin(), pool.end(), [&](std::uint32_t r) { return taken[r] != 0; }), pool.end());
    segments.push_back(std::move(s));
  }
  return segments;
}

/// Foreground: only the points in a circle around the centroid (Sec. 5.1), so the margins'
/// mixed returns and edge effects do not tilt the plane.
LaserPlane refitForeground(const PointMatrix& points, const Segment& seg, const TargetSpec& spec,
                           const LaserTargetOptions& o) {
  const double radius = o.centre_circle_fraction * 0.5 * std::min(spec.foreground_width_m, spec.foreground_height_m);
  std::vector<std::uint32_t> inner;
  for (auto r : seg.members) {
    const Eigen::Vector3d d = pointAt(points, r) - seg.plane.centroid;
    const Eigen::Vector3d in_plane = d - d.dot(seg.plane.normal) * seg.plane.normal;
    if (in_plane.norm() <= radius) inner.push_back(r);
  }
  if (inner.size() < 10) return seg.plane;
  return fitPlanePca(points, inner);
}

// ---------------------------------------------------------------------------------------------
// Edge samples: brackets between two rays, intersected with the fitted plane

Eigen::Vector3d direction(double azimuth, double elevation) {
  return {std::cos(elevation) * std::cos(azimuth), std::cos(elevation) * std::sin(azimuth), std::sin(elevation)};
}

/// Distance along the unit ray from the origin to the plane; nullopt if (nearly) parallel or behind.
std::optional<double> rayToPlane(const LaserPlane& plane, const Eigen::Vector3d& dir) {
  const double denom = plane.normal.dot(dir);
  if (std::abs(denom) < 0.05) return std::nullopt;
  const double t = plane.normal.dot(plane.centroid) / denom;
  if (!(t > 0.0)) return std::nullopt;
  return t;
}

struct EdgeContext {
  const PointMatrix& points;
  const ScanRings& rings;
  const std::vector<signed char>& label;  // per row: 0 background, 1 foreground, kNoPlane
  const LaserTargetOptions& o;
  /// Per laser: (azimuth, row) of all its points over all revolutions, sorted.
  std::vector<std::vector<std::pair<double, std::uint32_t>>> by_laser;
  std::vector<double> laser_step;
};

/// True when the neighbour return is nearer than the plane along its own ray: it occludes the
/// plane, so the transition is the occluder's edge, not this plane's.
bool occludes(const EdgeContext& ctx, const LaserPlane& plane, std::uint32_t neighbour) {
  const Eigen::Vector3d p = pointAt(ctx.points, neighbour);
  const double range = p.norm();
  const auto t = rayToPlane(plane, p / range);
  return t && range < *t - ctx.o.occlusion_margin_m;
}

std::optional<LaserEdgePoint> bracketSample(const LaserPlane& plane, const Eigen::Vector3d& dir_in,
                                            const Eigen::Vector3d& dir_out, int rect, bool across) {
  const auto t_in = rayToPlane(plane, dir_in);
  const auto t_out = rayToPlane(plane, dir_out);
  if (!t_in || !t_out) return std::nullopt;
  LaserEdgePoint e;
  const Eigen::Vector3d x_in = *t_in * dir_in, x_out = *t_out * dir_out;
  e.point = 0.5 * (x_in + x_out);
  e.bracket = x_out - x_in;
  e.rect = rect;
  e.across_rings = across;
  return e;
}

/// Mixed returns (problem (B)): a beam whose footprint straddles the edge returns a range between
/// the plane and the surface behind it. The last clean on-plane return is then about a footprint
/// radius inside the edge; the first return that is clean on the far side — not followed by a
/// still farther one — is as far outside, so bracketing between those two keeps the midpoint
/// unbiased. `range_of(k)` gives the k-th return beyond the plane (k = 0 the first neighbour),
/// or a negative value when there is none. Returns −1 when more than `max_mixed` returns in a
/// row are mixed: the scan line then runs along the edge, and no bracket can be trusted.
template <class RangeOf>
int firstCleanOffReturn(const RangeOf& range_of, double margin_m, int max_mixed) {
  for (int k = 0; k <= max_mixed; ++k) {
    const double here = range_of(k), next = range_of(k + 1);
    if (here < 0 || next < 0 || next < here + margin_m) return k;  // k lies on a continuous surface
  }
  return -1;
}

constexpr int kMaxMixedReturns = 3;

/// Transitions along each ring: the last on-plane return and the first clean return beyond it.
void ringTransitions(const EdgeContext& ctx, const LaserPlane& plane, int rect, std::vector<LaserEdgePoint>& out,
                     std::vector<int>& group, int& next_group) {
  const double margin = 3.0 * ctx.o.plane_sigma_m;
  for (const ScanRing& ring : ctx.rings.rings) {
    const auto& idx = ring.indices;
    const auto n = static_cast<std::ptrdiff_t>(idx.size());
    const double step = ring.azimuth_step_rad;
    if (!(step > 0)) continue;
    for (std::ptrdiff_t k = 0; k < n; ++k) {
      if (ctx.label[idx[k]] != rect) continue;
      const double az_in = azimuthOf(ctx.points, idx[k]);
      const double el_in = elevationOf(ctx.points, idx[k]);
      for (int side : {-1, +1}) {
        const std::ptrdiff_t j = k + side;
        if (j >= 0 && j < n && ctx.label[idx[j]] == rect) continue;  // inside the plane (gaps are dropouts)
        // The m-th return beyond the plane, if it continues the ring without a gap of missing returns.
        auto row_of = [&](int m) -> std::ptrdiff_t {
          const std::ptrdiff_t r = k + side * (m + 1);
          if (r < 0 || r >= n) return -1;
          const double prev_az = azimuthOf(ctx.points, idx[r - side]);
          return std::abs(azimuthOf(ctx.points, idx[r]) - prev_az) <= ctx.o.gap_factor * step ? r : -1;
        };
        Eigen::Vector3d dir_out;
        if (row_of(0) >= 0) {
          if (occludes(ctx, plane, idx[row_of(0)])) continue;
          auto range_of = [&](int m) {
            for (int q = 0; q <= m; ++q)
              if (row_of(q) < 0) return -1.0;
            return pointAt(ctx.points, idx[row_of(m)]).norm();
          };
          const int m = firstCleanOffReturn(range_of, margin, kMaxMixedReturns);
          if (m < 0) continue;
          dir_out = pointAt(ctx.points, idx[row_of(m)]).normalized();
        } else {
          dir_out = direction(az_in + side * step, el_in);  // missing returns next to the plane
        }
        const Eigen::Vector3d dir_in = pointAt(ctx.points, idx[k]).normalized();
        if (auto e = bracketSample(plane, dir_in, dir_out, rect, false)) {
          out.push_back(*e);
          group.push_back(next_group++);  // revolutions fire at different azimuths: independent
        }
      }
    }
  }
}

/// Returns of laser `laser` within ±window of azimuth `az`: whether any is on the plane, any
/// occludes it, and the smallest range of the others (−1 when there are none).
struct LaserColumn {
  bool any = false, on_plane = false, occluded = false;
  double range = -1.0;
};

LaserColumn laserColumn(const EdgeContext& ctx, const LaserPlane& plane, int rect, int laser, double az) {
  LaserColumn c;
  if (laser < 0 || laser >= ctx.rings.numLasers()) return c;
  const auto& list = ctx.by_laser[laser];
  const double window = 0.6 * ctx.laser_step[laser];
  for (auto it = std::lower_bound(list.begin(), list.end(), std::make_pair(az - window, std::uint32_t(0)));
       it != list.end() && it->first <= az + window; ++it) {
    c.any = true;
    if (ctx.label[it->second] == rect) {
      c.on_plane = true;
    } else if (occludes(ctx, plane, it->second)) {
      c.occluded = true;
    } else {
      const double r = pointAt(ctx.points, it->second).norm();
      if (c.range < 0 || r < c.range) c.range = r;
    }
  }
  return c;
}

/// Transitions between vertically adjacent lasers at the same azimuth.
void laserTransitions(const EdgeContext& ctx, const LaserPlane& plane, int rect, std::vector<LaserEdgePoint>& out,
                      std::vector<int>& group, int& next_group) {
  const int n_lasers = ctx.rings.numLasers();
  const double margin = 3.0 * ctx.o.plane_sigma_m;
  std::map<std::pair<int, int>, int> group_of;
  for (const ScanRing& ring : ctx.rings.rings) {
    for (std::uint32_t row : ring.indices) {
      if (ctx.label[row] != rect) continue;
      const double az = azimuthOf(ctx.points, row);
      for (int dl : {-1, +1}) {
        const int first = ring.laser + dl;
        if (first < 0 || first >= n_lasers) continue;
        const LaserColumn c = laserColumn(ctx, plane, rect, first, az);
        if (c.on_plane || (c.any && c.occluded)) continue;
        auto range_of = [&](int m) {
          const LaserColumn cm = laserColumn(ctx, plane, rect, ring.laser + dl * (m + 1), az);
          return cm.on_plane || cm.occluded ? -1.0 : cm.range;
        };
        const int m = c.any ? firstCleanOffReturn(range_of, margin, kMaxMixedReturns) : 0;
        if (m < 0) continue;
        const int other = ring.laser + dl * (m + 1);
        if (other < 0 || other >= n_lasers) continue;
        const Eigen::Vector3d dir_in = pointAt(ctx.points, row).normalized();
        const Eigen::Vector3d dir_out = direction(az, ctx.rings.laser_elevation_rad[other]);
        if (auto e = bracketSample(plane, dir_in, dir_out, rect, true)) {
          out.push_back(*e);
          // All samples of one laser pair share (nearly) one elevation bracket: one group.
          auto [g, inserted] = group_of.emplace(std::make_pair(ring.laser, other), next_group);
          if (inserted) ++next_group;
          group.push_back(g->second);
        }
      }
    }
  }
}

EdgeContext makeEdgeContext(const PointMatrix& points, const ScanRings& rings, const std::vector<signed char>& label,
                            const LaserTargetOptions& o) {
  EdgeContext ctx{points, rings, label, o, {}, {}};
  ctx.by_laser.resize(rings.numLasers());
  ctx.laser_step.assign(rings.numLasers(), 0.0);
  std::vector<std::vector<double>> steps(rings.numLasers());
  for (const ScanRing& ring : rings.rings) {
    for (auto row : ring.indices) ctx.by_laser[ring.laser].emplace_back(azimuthOf(points, row), row);
    steps[ring.laser].push_back(ring.azimuth_step_rad);
  }
  for (int l = 0; l < rings.numLasers(); ++l) {
    std::sort(ctx.by_laser[l].begin(), ctx.by_laser[l].end());
    auto& s = steps[l];
    std::nth_element(s.begin(), s.begin() + s.size() / 2, s.end());
    ctx.laser_step[l] = s.empty() ? 0.0 : s[s.size() / 2];
  }
  return ctx;
}

// ---------------------------------------------------------------------------------------------
// Known-size rectangle fit in the plane

struct Rect2d {
  Eigen::Vector2d centre = Eigen::Vector2d::Zero();
  double theta = 0.0;  // rotation of the width axis from the plane's ex towards ey [rad]
  Eigen::Vector2d size = Eigen::Vector2d::Zero();

  Eigen::Matrix2d rotation() const { return Eigen::Rotation2Dd(theta).toRotationMatrix(); }
  /// tl, tr, br, bl
  std::array<Eigen::Vector2d, 4> corners() const {
    const Eigen::Matrix2d R = rotation();
    const Eigen::Vector2d h = 0.5 * size;
    return {centre + R * Eigen::Vector2d(-h.x(), h.y()), centre + R * Eigen::Vector2d(h.x(), h.y()),
            centre + R * Eigen::Vector2d(h.x(), -h.y()), centre + R * Eigen::Vector2d(-h.x(), -h.y())};
  }
  /// Outward unit normal of side s (0 top, 1 right, 2 bottom, 3 left) and its distance from the centre.
  Eigen::Vector2d outward(int s) const {
    static const Eigen::Vector2d kLocal[4] = {{0, 1}, {1, 0}, {0, -1}, {-1, 0}};
    return rotation() * kLocal[s];
  }
  double halfExtent(int s) const { return (s % 2 == 0) ? 0.5 * size.y() : 0.5 * size.x(); }
  double signedDistance(const Eigen::Vector2d& q, int s) const { return outward(s).dot(q - centre) - halfExtent(s); }
  bool contains(const Eigen::Vector2d& q) const {
    for (int s = 0; s < 4; ++s)
      if (signedDistance(q, s) > 0.0) return false;
    return true;
  }
  int nearestSide(const Eigen::Vector2d& q) const {
    const Eigen::Vector2d local = rotation().transpose() * (q - centre);
    const Eigen::Vector2d h = 0.5 * size;
    auto segDist = [](const Eigen::Vector2d& p, const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
      const Eigen::Vector2d ab = b - a;
      const double t = std::clamp((p - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
      return (p - a - t * ab).norm();
    };
    const Eigen::Vector2d tl(-h.x(), h.y()), tr(h.x(), h.y()), br(h.x(), -h.y()), bl(-h.x(), -h.y());
    const double d[4] = {segDist(local, tl, tr), segDist(local, tr, br), segDist(local, br, bl), segDist(local, bl, tl)};
    return static_cast<int>(std::min_element(d, d + 4) - d);
  }
};

double huberResidual(double r, double k) {
  const double a = std::abs(r);
  return a <= k ? r : std::copysign(std::sqrt(2.0 * k * a - k * k), r);
}

/// σ across side s for an edge sample: the bracket's component across the edge as a uniform
/// interval (÷√12), the beam footprint's radius as another (÷√3), at least the floor, and
/// inflated by √(group size) for samples that share one bracket.
double acrossSigma(const Eigen::Vector3d& point, double bracket_across_m, const LaserTargetOptions& o, int group_size) {
  const double footprint_radius = 0.5e-3 * o.beam_divergence_mrad * point.norm();
  const double var = bracket_across_m * bracket_across_m / 12.0 + footprint_radius * footprint_radius / 3.0;
  return std::max(std::sqrt(var), o.edge_sigma_floor_m) * std::sqrt(static_cast<double>(std::max(group_size, 1)));
}

struct RectFitInput {
  std::vector<Eigen::Vector3d> points;  // the samples in 3D (for their range)
  std::vector<Eigen::Vector2d> q;
  std::vector<Eigen::Vector2d> bracket;  // in-plane bracket vectors
  std::vector<int> group_size;
};

/// Best placement of a known-size rectangle over the plane's points: the rotation (within ±45°
/// of the plane's "up") and position that hold the most points, found on a 1 cm grid with a
/// summed-area table. Robust to what touches the board (a post, a coplanar strip of another
/// surface), unlike a bounding box.
struct Coverage {
  Rect2d rect;
  double inside_fraction = 0.0;   // of the points
  Eigen::Vector2d filled = Eigen::Vector2d::Zero();  // extent of the points inside, along the rect's axes [m]
};

Coverage placeRectangle(const std::vector<Eigen::Vector2d>& q, const Eigen::Vector2d& size) {
  constexpr double kBin = 0.01;
  Coverage best;
  if (q.empty()) return best;
  auto evaluate = [&](double theta) {
    const Eigen::Matrix2d Rt = Eigen::Rotation2Dd(-theta).toRotationMatrix();
    Eigen::Vector2d lo(INFINITY, INFINITY), hi(-INFINITY, -INFINITY);
    std::vector<Eigen::Vector2d> r(q.size());
    for (std::size_t i = 0; i < q.size(); ++i) {
      r[i] = Rt * q[i];
      lo = lo.cwiseMin(r[i]);
      hi = hi.cwiseMax(r[i]);
    }
    lo -= size;  // room for windows hanging over the points' bounds
    hi += size;
    const int nx = static_cast<int>((hi.x() - lo.x()) / kBin) + 2, ny = static_cast<int>((hi.y() - lo.y()) / kBin) + 2;
    if (static_cast<long long>(nx) * ny > 4'000'000) return;  // far larger than a target: not one
    std::vector<int> sat(static_cast<std::size_t>(nx + 1) * (ny + 1), 0);
    auto at = [&](int x, int y) -> int& { return sat[static_cast<std::size_t>(y) * (nx + 1) + x]; };
    for (const auto& p : r) ++at(static_cast<int>((p.x() - lo.x()) / kBin) + 1, static_cast<int>((p.y() - lo.y()) / kBin) + 1);
    for (int y = 1; y <= ny; ++y)
      for (int x = 1; x <= nx; ++x) at(x, y) += at(x - 1, y) + at(x, y - 1) - at(x - 1, y - 1);
    const int wx = static_cast<int>(std::lround(size.x() / kBin)), wy = static_cast<int>(std::lround(size.y() / kBin));
    int max_count = -1;
    for (int y = 0; y + wy <= ny; ++y)
      for (int x = 0; x + wx <= nx; ++x) max_count = std::max(max_count, at(x + wx, y + wy) - at(x, y + wy) - at(x + wx, y) + at(x, y));
    if (max_count <= 0 || max_count < best.inside_fraction * q.size()) return;
    // The placements holding (nearly) all of the maximum form a small plateau: take its middle.
    Eigen::Vector2d sum = Eigen::Vector2d::Zero();
    int n = 0;
    const int threshold = max_count - std::max(1, max_count / 400);
    for (int y = 0; y + wy <= ny; ++y)
      for (int x = 0; x + wx <= nx; ++x)
        if (at(x + wx, y + wy) - at(x, y + wy) - at(x + wx, y) + at(x, y) >= threshold) sum += Eigen::Vector2d(x, y), ++n;
    const Eigen::Vector2d corner = lo + kBin * (sum / n);
    Coverage c;
    c.rect.centre = Eigen::Rotation2Dd(theta).toRotationMatrix() * (corner + 0.5 * size);
    c.rect.theta = theta;
    c.rect.size = size;
    c.inside_fraction = static_cast<double>(max_count) / q.size();
    Eigen::Vector2d in_lo(INFINITY, INFINITY), in_hi(-INFINITY, -INFINITY);
    const Eigen::Vector2d centre_r = Rt * c.rect.centre;
    for (const auto& p : r)
      if (std::abs(p.x() - centre_r.x()) <= 0.5 * size.x() && std::abs(p.y() - centre_r.y()) <= 0.5 * size.y())
        in_lo = in_lo.cwiseMin(p), in_hi = in_hi.cwiseMax(p);
    c.filled = (in_hi - in_lo).cwiseMax(0.0);
    if (c.inside_fraction > best.inside_fraction) best = c;
  };
  for (int deg = -45; deg < 45; ++deg) evaluate(deg * kDegToRad);
  const double coarse = best.rect.theta;
  for (double d = -1.0; d <= 1.0; d += 0.1) evaluate(coarse + d * kDegToRad);
  return best;
}

Rect2d fitKnownRectangle(const RectFitInput& in, Rect2d rect, const LaserTargetOptions& o) {
  std::vector<int> side(in.q.size());
  std::vector<double> sigma(in.q.size());
  for (int round = 0; round < o.rectangle_fit_rounds; ++round) {
    for (std::size_t i = 0; i < in.q.size(); ++i) {
      side[i] = rect.nearestSide(in.q[i]);
      sigma[i] = acrossSigma(in.points[i], std::abs(in.bracket[i].dot(rect.outward(side[i]))), o, in.group_size[i]);
    }
    auto residuals = [&](const Eigen::VectorXd& x, Eigen::VectorXd& r) {
      Rect2d t = rect;
      t.centre = x.head<2>();
      t.theta = x[2];
      r.resize(static_cast<Eigen::Index>(in.q.size()));
      for (std::size_t i = 0; i < in.q.size(); ++i)
        r[static_cast<Eigen::Index>(i)] = huberResidual(t.signedDistance(in.q[i], side[i]) / sigma[i], o.huber_k);
    };
    Eigen::VectorXd x(3);
    x << rect.centre, rect.theta;
    solveLevenbergMarquardt(residuals, x);
    rect.centre = x.head<2>();
    rect.theta = x[2];
  }
  return rect;
}

// ---------------------------------------------------------------------------------------------
// Target identification

struct TargetPair {
  int background = -1, foreground = -1;
  double score = INFINITY;
  Coverage coverage[2];  // of the background and foreground segments
};

std::vector<Eigen::Vector2d> inPlane(const PointMatrix& points, const std::vector<std::uint32_t>& rows, const PlaneBasis& b) {
  std::vector<Eigen::Vector2d> q;
  q.reserve(rows.size());
  for (auto r : rows) q.push_back(b.to2d(pointAt(points, r)));
  return q;
}

/// How badly a segment fails to be a rectangle of `size`: inf when it cannot be one, else the
/// relative shortfall of its filled extent plus the fraction of its points left outside.
double rectangleMismatch(const PointMatrix& points, const Segment& seg, const Eigen::Vector2d& size,
                         const LaserTargetOptions& o, Coverage* coverage) {
  const Eigen::Vector2d longest(std::max(size.x(), size.y()), std::min(size.x(), size.y()));
  // Quick rejections first: far too small, or far too large to be the board plus its support.
  if (seg.extent.x() < (1.0 - o.size_tolerance) * longest.x() || seg.extent.y() < (1.0 - o.size_tolerance) * longest.y() ||
      seg.extent.x() > 3.0 * longest.x())
    return INFINITY;
  const auto basis = PlaneBasis::of(seg.plane);
  if (!basis) return INFINITY;
  *coverage = placeRectangle(inPlane(points, seg.members, *basis), size);
  const Eigen::Vector2d shortfall = (size - coverage->filled).cwiseQuotient(size);
  if (coverage->inside_fraction < 1.0 - o.size_tolerance || shortfall.maxCoeff() > o.size_tolerance) return INFINITY;
  return shortfall.cwiseMax(0.0).maxCoeff() + (1.0 - coverage->inside_fraction);
}

std::optional<TargetPair> identifyTarget(const PointMatrix& points, const std::vector<Segment>& segs, const TargetSpec& spec,
                                         const LaserTargetOptions& o, std::string* why) {
  TargetPair best;
  const double cos_tol = std::cos(o.parallel_tolerance_deg * kDegToRad);
  std::vector<double> bg_fit(segs.size()), fg_fit(segs.size());
  std::vector<Coverage> bg_cov(segs.size()), fg_cov(segs.size());
  int bg_candidates = 0, fg_candidates = 0;
  for (std::size_t i = 0; i < segs.size(); ++i) {
    bg_fit[i] = rectangleMismatch(points, segs[i], rectangleSize(spec, 0), o, &bg_cov[i]);
    fg_fit[i] = rectangleMismatch(points, segs[i], rectangleSize(spec, 1), o, &fg_cov[i]);
    bg_candidates += std::isfinite(bg_fit[i]);
    fg_candidates += std::isfinite(fg_fit[i]);
  }
  std::string closest;
  for (std::size_t b = 0; b < segs.size(); ++b)
    for (std::size_t f = 0; f < segs.size(); ++f) {
      if (b == f || !std::isfinite(bg_fit[b]) || !std::isfinite(fg_fit[f])) continue;
      const LaserPlane& pb = segs[b].plane;
      const LaserPlane& pf = segs[f].plane;
      const double gap = pb.signedDistance(pf.centroid);  // > 0: foreground on the sensor's side
      const bool parallel = std::abs(pb.normal.dot(pf.normal)) >= cos_tol;
      if (!parallel || std::abs(gap - spec.standoff_m) > o.standoff_tolerance_m) {
        closest = "background- and foreground-sized planes found, but " +
                  (parallel ? std::to_string(gap) + " m apart instead of the stand-off " + std::to_string(spec.standoff_m) + " m"
                            : std::string("not parallel"));
        continue;
      }
      const double score = bg_fit[b] + fg_fit[f] + std::abs(gap - spec.standoff_m) / spec.standoff_m;
      if (score < best.score) best = {static_cast<int>(b), static_cast<int>(f), score, {bg_cov[b], fg_cov[f]}};
    }
  if (best.background < 0) {
    if (why)
      *why = !closest.empty() ? closest
                              : std::to_string(bg_candidates) + " planes of the background's size and " +
                                    std::to_string(fg_candidates) + " of the foreground's";
    return std::nullopt;
  }
  return best;
}

/// A rectangle placed in one plane basis, expressed in another (of a nearly identical plane).
Rect2d movedTo(Rect2d r, const PlaneBasis& from, const PlaneBasis& to) {
  const Eigen::Vector3d axis = from.ex * std::cos(r.theta) + from.ey * std::sin(r.theta);
  r.centre = to.to2d(from.to3d(r.centre));
  r.theta = std::atan2(to.ey.dot(axis), to.ex.dot(axis));
  return r;
}

LaserPlane refitInside(const PointMatrix& points, const Segment& seg, const Rect2d& outline) {
  const auto basis = PlaneBasis::of(seg.plane);
  if (!basis) return seg.plane;
  std::vector<std::uint32_t> inside;
  for (auto r : seg.members) {
    const Eigen::Vector2d q = basis->to2d(pointAt(points, r));
    if (outline.contains(q)) inside.push_back(r);
  }
  return inside.size() < 10 ? seg.plane : fitPlanePca(points, inside);
}

}  // namespace

bool LaserTargetOptions::isValid(std::string* why) const {
  auto fail = [&](const char* m) {
    if (why) *why = m;
    return false;
  };
  if (!(min_range_m >= 0.0 && max_range_m > min_range_m)) return fail("min_range_m / max_range_m: need 0 <= min < max");
  if (!(plane_sigma_m > 0.0)) return fail("plane_sigma_m must be > 0");
  if (mlesac_iterations < 1 || mlesac_max_score_points < 10 || mlesac_em_iterations < 1)
    return fail("mlesac_iterations, mlesac_em_iterations must be >= 1 and mlesac_max_score_points >= 10");
  if (max_planes < 2) return fail("max_planes must be >= 2 (the target has two)");
  if (min_plane_points < 10) return fail("min_plane_points must be >= 10");
  if (!(cluster_cell_m > 0.0)) return fail("cluster_cell_m must be > 0");
  if (!(parallel_tolerance_deg > 0.0 && parallel_tolerance_deg < 45.0)) return fail("parallel_tolerance_deg must be in (0, 45)");
  if (!(standoff_tolerance_m > 0.0)) return fail("standoff_tolerance_m must be > 0");
  if (!(size_tolerance > 0.0 && size_tolerance < 1.0)) return fail("size_tolerance must be in (0, 1)");
  if (!(centre_circle_fraction > 0.0 && centre_circle_fraction <= 1.0)) return fail("centre_circle_fraction must be in (0, 1]");
  if (!(gap_factor > 1.0)) return fail("gap_factor must be > 1");
  if (!(max_incidence_deg > 0.0 && max_incidence_deg < 90.0)) return fail("max_incidence_deg must be in (0, 90)");
  if (!(occlusion_margin_m > 0.0)) return fail("occlusion_margin_m must be > 0");
  if (!(plane_tolerance_m > 0.0) || !(edge_sigma_floor_m > 0.0)) return fail("plane_tolerance_m and edge_sigma_floor_m must be > 0");
  if (!(huber_k > 0.0)) return fail("huber_k must be > 0");
  if (rectangle_fit_rounds < 1) return fail("rectangle_fit_rounds must be >= 1");
  if (!(edge_gate_m > 0.0)) return fail("edge_gate_m must be > 0");
  if (!(membership_margin_m >= 0.0)) return fail("membership_margin_m must be >= 0");
  if (!(min_crossing_angle_deg >= 0.0 && min_crossing_angle_deg < 90.0)) return fail("min_crossing_angle_deg must be in [0, 90)");
  if (!(beam_divergence_mrad >= 0.0)) return fail("beam_divergence_mrad must be >= 0");
  if (!refine.geometry.isValid(why)) return false;
  return rings.isValid(why);
}

LaserTargetResult detectLaserTarget(const PointMatrix& points, const TargetSpec& spec, const LaserTargetOptions& o) {
  assert(spec.isValid());
  assert(o.isValid());
  LaserTargetResult result;
  auto fail = [&](const std::string& why) {
    result.ok = false;
    result.failure = why;
    return result;
  };

  // 1. Candidates within the range band.
  std::vector<std::uint32_t> pool;
  for (Eigen::Index i = 0; i < points.rows(); ++i) {
    const Eigen::Vector3d p = pointAt(points, static_cast<std::uint32_t>(i));
    const double r = p.norm();
    if (p.allFinite() && r >= o.min_range_m && r <= o.max_range_m) pool.push_back(static_cast<std::uint32_t>(i));
  }
  if (static_cast<int>(pool.size()) < 2 * o.min_plane_points)
    return fail("laser: only " + std::to_string(pool.size()) + " points within " + std::to_string(o.min_range_m) + "–" +
                std::to_string(o.max_range_m) + " m");

  // 2. Iterative MLESAC segmentation and 3. the target's pair of planes.
  const std::vector<Segment> segments = extractPlanes(points, pool, o);
  result.planes_extracted = static_cast<int>(segments.size());
  std::string why;
  const auto pair = identifyTarget(points, segments, spec, o, &why);
  if (!pair)
    return fail("laser: target not found among " + std::to_string(segments.size()) + " planes (" + why + ")");
  const Segment& bg_seg = segments[pair->background];
  const Segment& fg_seg = segments[pair->foreground];
  const double incidence =
      std::acos(std::clamp(bg_seg.plane.normal.dot(-bg_seg.plane.centroid.normalized()), -1.0, 1.0)) / kDegToRad;
  if (incidence > o.max_incidence_deg)
    return fail("laser: the target is seen edge-on (" + std::to_string(incidence) + "° from facing the lidar, at most " +
                std::to_string(o.max_incidence_deg) + "°); turn it towards the sensors");

  // 4. Final plane fits: the background from its points inside its placed outline (not the
  // support or a strip of another surface it touches), the foreground from its central circle.
  result.planes[0] = refitInside(points, bg_seg, pair->coverage[0].rect);
  result.planes[1] = refitForeground(points, fg_seg, spec, o);

  // 5. Edge samples of both planes. A plane's returns are its segment's members within a small
  // margin of the placed outline; members beyond are what touches the board (its post).
  std::array<PlaneBasis, 2> bases;
  std::array<Rect2d, 2> placed;
  for (int rect = 0; rect < 2; ++rect) {
    const auto basis = PlaneBasis::of(result.planes[rect]);
    if (!basis) return fail("laser: the target's plane is nearly horizontal; hold the target upright");
    bases[rect] = *basis;
    placed[rect] = movedTo(pair->coverage[rect].rect, *PlaneBasis::of((rect == 0 ? bg_seg : fg_seg).plane), *basis);
  }
  std::vector<signed char> label(points.rows(), kNoPlane);
  for (int rect = 0; rect < 2; ++rect)
    for (auto r : (rect == 0 ? bg_seg : fg_seg).members) {
      const Eigen::Vector2d q = bases[rect].to2d(pointAt(points, r));
      if (placed[rect].signedDistance(q, placed[rect].nearestSide(q)) <= o.membership_margin_m ||
          placed[rect].contains(q))
        label[r] = static_cast<signed char>(rect);
    }
  const ScanRings rings = buildScanRings(points, o.rings);
  if (rings.rings.empty()) return fail("laser: no scan rings found in the cloud");
  const EdgeContext ctx = makeEdgeContext(points, rings, label, o);

  TargetCorners initial{};
  int next_group = 0;
  for (int rect = 0; rect < 2; ++rect) {
    const LaserPlane& plane = result.planes[rect];
    const PlaneBasis* basis = &bases[rect];
    std::vector<LaserEdgePoint> edges;
    std::vector<int> group;
    ringTransitions(ctx, plane, rect, edges, group, next_group);
    laserTransitions(ctx, plane, rect, edges, group, next_group);
    const char* name = rect == 0 ? "background" : "foreground";
    if (edges.size() < 12)
      return fail(std::string("laser: only ") + std::to_string(edges.size()) + " edge samples on the " + name +
                  " rectangle (target too far or seen edge-on)");
    std::map<int, int> group_count;
    for (int g : group) ++group_count[g];
    RectFitInput in;
    for (std::size_t i = 0; i < edges.size(); ++i) {
      in.points.push_back(edges[i].point);
      in.q.push_back(basis->to2d(edges[i].point));
      in.bracket.emplace_back(basis->ex.dot(edges[i].bracket), basis->ey.dot(edges[i].bracket));
      in.group_size.push_back(group_count[group[i]]);
    }
    const Rect2d start = placed[rect];
    // Samples far from every side belong to something touching the board (its post), not to it.
    // A bracket crossing its side at a shallow angle comes from a scan line running along the
    // edge, through a stretch of mixed returns that no range test separates: dropped too.
    RectFitInput gated;
    std::vector<LaserEdgePoint> kept;
    for (std::size_t i = 0; i < edges.size(); ++i) {
      const int side = start.nearestSide(in.q[i]);
      const double d = std::abs(start.signedDistance(in.q[i], side));
      if (d > o.edge_gate_m + 0.5 * in.bracket[i].norm()) continue;
      const double crossing = std::abs(in.bracket[i].normalized().dot(start.outward(side)));
      if (!(crossing >= std::sin(o.min_crossing_angle_deg * kDegToRad))) continue;
      gated.points.push_back(in.points[i]);
      gated.q.push_back(in.q[i]);
      gated.bracket.push_back(in.bracket[i]);
      gated.group_size.push_back(in.group_size[i]);
      kept.push_back(edges[i]);
    }
    if (kept.size() < 12)
      return fail(std::string("laser: only ") + std::to_string(kept.size()) + " edge samples near the " + name +
                  " rectangle's outline");
    in = std::move(gated);
    edges = std::move(kept);
    const Rect2d fitted = fitKnownRectangle(in, start, o);
    const auto c2 = fitted.corners();
    for (int k = 0; k < 4; ++k) initial[cornerIndex(rect, k)] = basis->to3d(c2[k]);
    for (std::size_t i = 0; i < edges.size(); ++i) {
      edges[i].side = fitted.nearestSide(in.q[i]);
      const Eigen::Vector2d o2 = fitted.outward(edges[i].side);
      const Eigen::Vector3d across = o2.x() * basis->ex + o2.y() * basis->ey;
      edges[i].sigma_m = acrossSigma(edges[i].point, std::abs(edges[i].bracket.dot(across)), o, in.group_size[i]);
    }
    result.edges.insert(result.edges.end(), edges.begin(), edges.end());
  }
  result.initial_corners = initial;

  // 6. Joint constrained refinement of the eight corners. Each corner keeps to its plane within
  // that plane's uncertainty there: offset σ/√N plus tilt σ/(√N·spread) times the lever arm.
  std::array<double, kNumCorners> plane_sigma{};
  for (int i = 0; i < kNumCorners; ++i) {
    const LaserPlane& plane = result.planes[i / 4];
    const double n = std::max(plane.fit_points, 1);
    const double lever = (initial[i] - plane.centroid).norm();
    const double offset_var = plane.rms_m * plane.rms_m / n;
    const double tilt_var = offset_var / std::max(plane.spread_m * plane.spread_m, 1e-6);
    plane_sigma[i] = std::sqrt(offset_var + tilt_var * lever * lever + o.plane_tolerance_m * o.plane_tolerance_m);
  }
  auto measurements = [&](const TargetCorners& c, std::vector<double>& r) {
    for (const LaserEdgePoint& e : result.edges) {
      const Eigen::Vector3d& a = c[cornerIndex(e.rect, e.side)];
      const Eigen::Vector3d& b = c[cornerIndex(e.rect, (e.side + 1) % 4)];
      const Eigen::Vector3d along = (b - a).normalized();
      const Eigen::Vector3d across = along.cross(result.planes[e.rect].normal).normalized();
      r.push_back(huberResidual(across.dot(e.point - a) / e.sigma_m, o.huber_k));
    }
    for (int i = 0; i < kNumCorners; ++i) r.push_back(result.planes[i / 4].signedDistance(c[i]) / plane_sigma[i]);
  };
  result.refine = refineCorners(initial, spec, measurements, o.refine);
  result.corners = result.refine.corners;

  double sum = 0.0;
  for (const LaserEdgePoint& e : result.edges) {
    const Eigen::Vector3d& a = result.corners[cornerIndex(e.rect, e.side)];
    const Eigen::Vector3d& b = result.corners[cornerIndex(e.rect, (e.side + 1) % 4)];
    const Eigen::Vector3d across = (b - a).normalized().cross(result.planes[e.rect].normal).normalized();
    const double d = across.dot(e.point - a);
    sum += d * d;
  }
  result.edge_rms_m = std::sqrt(sum / result.edges.size());
  result.ok = true;
  return result;
}

}  // namespace semmap::calib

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

/// splitmix64: a small, fully specified generator so that results do not depend on the
/// standard library's distributions.
struct Rng {
  std::uint64_t state;
  explicit Rng(std::uint64_t seed) : state(seed) {}
  std::uint64_t next() {
    std::uint64_t z = (state += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
  }
  std::size_t below(std::size_t n) { return static_cast<std::size_t>(next() % n); }
};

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
double mlesacCost(const std::vector<double>& residuals, double sigma, double nu, int em_iterations) {
  const double norm = 1.0 / (std::sqrt(2.0 * M_PI) * sigma);
  const double p_out = 1.0 / nu;
  double gamma = 0.5;
  for (int it = 0; it < em_iterations; ++it) {
    double sum = 0.0;
    for (double e : residuals) {
      const double p_in = gamma * norm * std::exp(-0.5 * e * e / (sigma * sigma));
      sum += p_in / (p_in + (1.0 - gamma) * p_out);
    }
    gamma = std::clamp(sum / residuals.size(), 1e-6, 1.0 - 1e-6);
  }
  double cost = 0.0;
  for (double e : residuals) cost -= std::log(gamma * norm * std::exp(-0.5 * e * e / (sigma * sigma)) + (1.0 - gamma) * p_out);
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
  std::vector<double> res(scored.size());
  for (int it = 0; it < o.mlesac_iterations; ++it) {
    const Eigen::Vector3d a = pointAt(points, pool[rng.below(pool.size())]);
    const Eigen::Vector3d b = pointAt(points, pool[rng.below(pool.size())]);
    const Eigen::Vector3d c = pointAt(points, pool[rng.below(pool.size())]);
    Eigen::Vector3d n = (b - a).cross(c - a);
    if (n.norm() < 1e-6) continue;
    n.normalize();
    for (std::size_t k = 0; k < scored.size(); ++k) res[k] = n.dot(pointAt(points, scored[k]) - a);
    const double cost = mlesacCost(res, o.plane_sigma_m, nu, o.mlesac_em_iterations);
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

// ---------------------------------------------------------------------------------------------
// Target identification

struct TargetPair {
  int background = -1, foreground = -1;
  double score = INFINITY;
};

double sizeMismatch(const Eigen::Vector2d& extent, const Eigen::Vector2d& size) {
  const Eigen::Vector2d expected(std::max(size.x(), size.y()), std::min(size.x(), size.y()));
  return std::max(std::abs(extent.x() - expected.x()) / expected.x(), std::abs(extent.y() - expected.y()) / expected.y());
}

std::optional<TargetPair> identifyTarget(const std::vector<Segment>& segs, const TargetSpec& spec,
                                         const LaserTargetOptions& o, std::string* why) {
  TargetPair best;
  std::string closest = "no two parallel planes";
  double closest_score = INFINITY;
  const double cos_tol = std::cos(o.parallel_tolerance_deg * kDegToRad);
  for (std::size_t b = 0; b < segs.size(); ++b)
    for (std::size_t f = 0; f < segs.size(); ++f) {
      if (b == f) continue;
      const LaserPlane& pb = segs[b].plane;
      const LaserPlane& pf = segs[f].plane;
      if (std::abs(pb.normal.dot(pf.normal)) < cos_tol) continue;
      const double gap = pb.signedDistance(pf.centroid);  // > 0: foreground on the sensor's side
      const double fg_size = sizeMismatch(segs[f].extent, rectangleSize(spec, 1));
      const double bg_size = sizeMismatch(segs[b].extent, rectangleSize(spec, 0));
      const double gap_error = std::abs(gap - spec.standoff_m);
      const double score = fg_size + bg_size + gap_error / spec.standoff_m;
      if (score < closest_score) {
        closest_score = score;
        closest = "closest candidate: planes " + std::to_string(gap) + " m apart (stand-off " +
                  std::to_string(spec.standoff_m) + " m), extents " + std::to_string(segs[b].extent.x()) + "×" +
                  std::to_string(segs[b].extent.y()) + " m and " + std::to_string(segs[f].extent.x()) + "×" +
                  std::to_string(segs[f].extent.y()) + " m";
      }
      if (gap_error > o.standoff_tolerance_m || fg_size > o.size_tolerance || bg_size > o.size_tolerance) continue;
      if (score < best.score) best = {static_cast<int>(b), static_cast<int>(f), score};
    }
  if (best.background < 0) {
    if (why) *why = closest;
    return std::nullopt;
  }
  return best;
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

/// Transitions along each ring: the last on-plane return and its neighbour in azimuth.
void ringTransitions(const EdgeContext& ctx, const LaserPlane& plane, int rect, std::vector<LaserEdgePoint>& out,
                     std::vector<int>& group, int& next_group) {
  for (const ScanRing& ring : ctx.rings.rings) {
    const auto& idx = ring.indices;
    const double step = ring.azimuth_step_rad;
    if (!(step > 0)) continue;
    for (std::size_t k = 0; k < idx.size(); ++k) {
      if (ctx.label[idx[k]] != rect) continue;
      for (int side : {-1, +1}) {
        const std::ptrdiff_t j = static_cast<std::ptrdiff_t>(k) + side;
        const bool has_neighbour = j >= 0 && j < static_cast<std::ptrdiff_t>(idx.size());
        if (has_neighbour && ctx.label[idx[j]] == rect) continue;  // inside the plane (gaps are dropouts)
        const double az_in = azimuthOf(ctx.points, idx[k]);
        const double el_in = elevationOf(ctx.points, idx[k]);
        Eigen::Vector3d dir_out;
        if (has_neighbour && std::abs(azimuthOf(ctx.points, idx[j]) - az_in) <= ctx.o.gap_factor * step) {
          if (occludes(ctx, plane, idx[j])) continue;
          dir_out = pointAt(ctx.points, idx[j]).normalized();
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

/// Transitions between vertically adjacent lasers at the same azimuth.
void laserTransitions(const EdgeContext& ctx, const LaserPlane& plane, int rect, std::vector<LaserEdgePoint>& out,
                      std::vector<int>& group, int& next_group) {
  const int n_lasers = ctx.rings.numLasers();
  std::map<std::pair<int, int>, int> group_of;
  for (const ScanRing& ring : ctx.rings.rings) {
    for (std::uint32_t row : ring.indices) {
      if (ctx.label[row] != rect) continue;
      const double az = azimuthOf(ctx.points, row);
      for (int dl : {-1, +1}) {
        const int other = ring.laser + dl;
        if (other < 0 || other >= n_lasers) continue;
        const auto& list = ctx.by_laser[other];
        const double window = 0.6 * ctx.laser_step[other];
        auto it = std::lower_bound(list.begin(), list.end(), std::make_pair(az - window, std::uint32_t(0)));
        bool on_plane = false, occluded = false, any = false;
        for (; it != list.end() && it->first <= az + window; ++it) {
          any = true;
          if (ctx.label[it->second] == rect) on_plane = true;
          else if (occludes(ctx, plane, it->second)) occluded = true;
        }
        if (on_plane || (any && occluded)) continue;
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
/// interval (÷√12), at least the floor, inflated by √(group size) for correlated samples.
double acrossSigma(const LaserEdgePoint& e, const Eigen::Vector3d& across, double floor_m, int group_size) {
  const double width = std::abs(e.bracket.dot(across));
  return std::max(width / std::sqrt(12.0), floor_m) * std::sqrt(static_cast<double>(std::max(group_size, 1)));
}

struct RectFitInput {
  std::vector<Eigen::Vector2d> q;
  std::vector<Eigen::Vector2d> bracket;  // in-plane bracket vectors
  std::vector<int> group_size;
};

std::optional<Rect2d> initialRectangle(const RectFitInput& in, const Eigen::Vector2d& size, const LaserTargetOptions& o,
                                       std::string* why) {
  std::vector<cv::Point2f> pts;
  for (const auto& q : in.q) pts.emplace_back(static_cast<float>(q.x()), static_cast<float>(q.y()));
  const cv::RotatedRect box = cv::minAreaRect(pts);
  // The box's first axis is at box.angle; pick whichever of its two axes is nearer horizontal
  // as the width axis, so theta is within ±45°.
  double a = box.angle * kDegToRad;
  Eigen::Vector2d ext(box.size.width, box.size.height);
  while (a > M_PI / 4) {
    a -= M_PI / 2;
    ext = Eigen::Vector2d(ext.y(), ext.x());
  }
  while (a <= -M_PI / 4) {
    a += M_PI / 2;
    ext = Eigen::Vector2d(ext.y(), ext.x());
  }
  const double err_w = std::abs(ext.x() - size.x()) / size.x();
  const double err_h = std::abs(ext.y() - size.y()) / size.y();
  if (err_w > o.size_tolerance || err_h > o.size_tolerance) {
    const double swapped = std::max(std::abs(ext.y() - size.x()) / size.x(), std::abs(ext.x() - size.y()) / size.y());
    if (why)
      *why = swapped < std::max(err_w, err_h)
                 ? "target rolled by about 90° (its width runs vertically); hold it within ±45° of upright"
                 : "edge outline " + std::to_string(ext.x()) + "×" + std::to_string(ext.y()) +
                       " m does not match the rectangle's " + std::to_string(size.x()) + "×" + std::to_string(size.y()) + " m";
    return std::nullopt;
  }
  Rect2d r;
  r.centre = Eigen::Vector2d(box.center.x, box.center.y);
  r.theta = a;
  r.size = size;
  return r;
}

Rect2d fitKnownRectangle(const RectFitInput& in, Rect2d rect, const LaserTargetOptions& o) {
  std::vector<int> side(in.q.size());
  std::vector<double> sigma(in.q.size());
  for (int round = 0; round < o.rectangle_fit_rounds; ++round) {
    for (std::size_t i = 0; i < in.q.size(); ++i) {
      side[i] = rect.nearestSide(in.q[i]);
      const double width = std::abs(in.bracket[i].dot(rect.outward(side[i])));
      sigma[i] = std::max(width / std::sqrt(12.0), o.edge_sigma_floor_m) * std::sqrt(double(std::max(in.group_size[i], 1)));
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
  if (!(occlusion_margin_m > 0.0)) return fail("occlusion_margin_m must be > 0");
  if (!(plane_tolerance_m > 0.0) || !(edge_sigma_floor_m > 0.0)) return fail("plane_tolerance_m and edge_sigma_floor_m must be > 0");
  if (!(huber_k > 0.0)) return fail("huber_k must be > 0");
  if (rectangle_fit_rounds < 1) return fail("rectangle_fit_rounds must be >= 1");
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
  const auto pair = identifyTarget(segments, spec, o, &why);
  if (!pair)
    return fail("laser: target not found among " + std::to_string(segments.size()) + " planes (" + why + ")");
  const Segment& bg_seg = segments[pair->background];
  const Segment& fg_seg = segments[pair->foreground];

  // 4. Final plane fits.
  result.planes[0] = bg_seg.plane;
  result.planes[1] = refitForeground(points, fg_seg, spec, o);

  // 5. Edge samples of both planes.
  std::vector<signed char> label(points.rows(), kNoPlane);
  for (auto r : bg_seg.members) label[r] = 0;
  for (auto r : fg_seg.members) label[r] = 1;
  const ScanRings rings = buildScanRings(points, o.rings);
  if (rings.rings.empty()) return fail("laser: no scan rings found in the cloud");
  const EdgeContext ctx = makeEdgeContext(points, rings, label, o);

  TargetCorners initial{};
  std::vector<int> groups;
  int next_group = 0;
  for (int rect = 0; rect < 2; ++rect) {
    const LaserPlane& plane = result.planes[rect];
    const auto basis = PlaneBasis::of(plane);
    if (!basis) return fail("laser: the target's plane is nearly horizontal; hold the target upright");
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
      in.q.push_back(basis->to2d(edges[i].point));
      in.bracket.emplace_back(basis->ex.dot(edges[i].bracket), basis->ey.dot(edges[i].bracket));
      in.group_size.push_back(group_count[group[i]]);
    }
    const auto start = initialRectangle(in, rectangleSize(spec, rect), o, &why);
    if (!start) return fail(std::string("laser: ") + name + " rectangle: " + why);
    const Rect2d fitted = fitKnownRectangle(in, *start, o);
    const auto c2 = fitted.corners();
    for (int k = 0; k < 4; ++k) initial[cornerIndex(rect, k)] = basis->to3d(c2[k]);
    for (std::size_t i = 0; i < edges.size(); ++i) {
      edges[i].side = fitted.nearestSide(in.q[i]);
      const Eigen::Vector2d o2 = fitted.outward(edges[i].side);
      const Eigen::Vector3d across = o2.x() * basis->ex + o2.y() * basis->ey;
      edges[i].sigma_m = acrossSigma(edges[i], across, o.edge_sigma_floor_m, in.group_size[i]);
    }
    result.edges.insert(result.edges.end(), edges.begin(), edges.end());
  }
  result.initial_corners = initial;

  // 6. Joint constrained refinement of the eight corners.
  auto measurements = [&](const TargetCorners& c, std::vector<double>& r) {
    for (const LaserEdgePoint& e : result.edges) {
      const Eigen::Vector3d& a = c[cornerIndex(e.rect, e.side)];
      const Eigen::Vector3d& b = c[cornerIndex(e.rect, (e.side + 1) % 4)];
      const Eigen::Vector3d along = (b - a).normalized();
      const Eigen::Vector3d across = along.cross(result.planes[e.rect].normal).normalized();
      r.push_back(huberResidual(across.dot(e.point - a) / e.sigma_m, o.huber_k));
    }
    for (int i = 0; i < kNumCorners; ++i)
      r.push_back(result.planes[i / 4].signedDistance(c[i]) / o.plane_tolerance_m);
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

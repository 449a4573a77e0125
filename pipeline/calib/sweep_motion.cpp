#include "pipeline/calib/sweep_motion.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cassert>
#include <cmath>
#include <cstdint>
#include <unordered_map>
#include <vector>

namespace semmap::calib {
namespace {

struct SeamPoint {
  Eigen::Vector3d p;  // as measured, lidar frame [m]
  double t;           // measurement time relative to facing forward [s]
  double radius;      // neighbour search radius [m]
};

/// The points near the seam, split by side: the sweep's start (azimuth just below +π, t ≈ −T/2)
/// and its end (just above −π, t ≈ +T/2).
struct Seam {
  std::vector<SeamPoint> start, end;
};

Seam seamPoints(const PointMatrix& pts, const SweepMotionOptions& o) {
  Seam seam;
  const double sector = o.seam_sector_deg * M_PI / 180.0;
  for (Eigen::Index i = 0; i < pts.rows(); ++i) {
    const Eigen::Vector3d p(pts(i, 0), pts(i, 1), pts(i, 2));
    if (!p.allFinite()) continue;
    const double r = p.norm();
    if (r < o.min_range_m || r > o.max_range_m) continue;
    const double a = std::atan2(p.y(), p.x());
    if (std::abs(a) < M_PI - sector) continue;
    // Lateral distance from the seam: only points that can have neighbours across it.
    const double lateral = std::hypot(p.x(), p.y()) * (M_PI - std::abs(a));
    const SeamPoint s{p, -a / (2.0 * M_PI) * o.period_s, std::max(o.neighbour_radius_m, o.neighbour_radius_fraction * r)};
    if (a > 0 && lateral <= 2.0 * o.seam_band_m) seam.start.push_back(s);
    if (a < 0 && lateral <= o.seam_band_m) seam.end.push_back(s);
  }
  return seam;
}

/// A hash grid over de-skewed start-side points, cell = the largest search radius.
class StartGrid {
 public:
  StartGrid(const std::vector<SeamPoint>& start, const Eigen::Vector3d& v, double cell) : cell_(cell) {
    q_.reserve(start.size());
    cells_.reserve(start.size());
    for (std::size_t i = 0; i < start.size(); ++i) {
      q_.push_back(start[i].p + v * start[i].t);
      cells_[key(cellOf(q_.back()))].push_back(static_cast<std::uint32_t>(i));
    }
  }

  /// Start-side points within `radius` of q.
  void neighbours(const Eigen::Vector3d& q, double radius, std::vector<std::uint32_t>* out) const {
    out->clear();
    const Eigen::Vector3i c = cellOf(q);
    for (int dx = -1; dx <= 1; ++dx)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dz = -1; dz <= 1; ++dz) {
          const auto it = cells_.find(key(c + Eigen::Vector3i(dx, dy, dz)));
          if (it == cells_.end()) continue;
          for (std::uint32_t j : it->second)
            if ((q_[j] - q).squaredNorm() <= radius * radius) out->push_back(j);
        }
  }

 private:
  Eigen::Vector3i cellOf(const Eigen::Vector3d& q) const {
    return {static_cast<int>(std::floor(q.x() / cell_)), static_cast<int>(std::floor(q.y() / cell_)),
            static_cast<int>(std::floor(q.z() / cell_))};
  }
  static std::int64_t key(const Eigen::Vector3i& c) {
    return (std::int64_t(c.x() & 0x1FFFFF) << 42) | (std::int64_t(c.y() & 0x1FFFFF) << 21) | std::int64_t(c.z() & 0x1FFFFF);
  }

  double cell_;
  std::vector<Eigen::Vector3d> q_;
  std::unordered_map<std::int64_t, std::vector<std::uint32_t>> cells_;
};

/// One end-side point against the plane of its start-side neighbours, linearised in v:
/// residual(v) = n·(p_end − p̄_start) + (t_end − t̄_start) n·v.
struct SeamObservation {
  double e0;
  Eigen::Vector3d J;
};

std::optional<SeamObservation> observe(const SeamPoint& end, const std::vector<SeamPoint>& start, const StartGrid& grid,
                                       const Eigen::Vector3d& v, const SweepMotionOptions& o,
                                       std::vector<std::uint32_t>* scratch) {
  grid.neighbours(end.p + v * end.t, end.radius, scratch);
  if (static_cast<int>(scratch->size()) < o.min_neighbours) return std::nullopt;
  Eigen::Vector3d mean_p = Eigen::Vector3d::Zero();
  double mean_t = 0.0;
  for (std::uint32_t j : *scratch) mean_p += start[j].p, mean_t += start[j].t;
  mean_p /= double(scratch->size());
  mean_t /= double(scratch->size());
  // The patch's shape does not depend on v (its points share t within a few ms): fit it as measured.
  Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
  for (std::uint32_t j : *scratch) {
    const Eigen::Vector3d d = start[j].p - mean_p;
    C += d * d.transpose();
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(C);
  const Eigen::Vector3d lambda = eig.eigenvalues();  // ascending
  if (!(lambda(0) <= o.planarity * lambda(1))) return std::nullopt;
  const Eigen::Vector3d n = eig.eigenvectors().col(0);
  return SeamObservation{n.dot(end.p - mean_p), (end.t - mean_t) * n};
}

double gridCell(const Seam& seam) {
  double cell = 0.0;
  for (const auto& s : seam.end) cell = std::max(cell, s.radius);
  return cell;
}

/// How much an observation sees of the forward speed: n_x², 1 for a wall across the street
/// behind, 0 for the road and the walls along it (which match at any speed).
double forwardWeight(const SeamObservation& obs) {
  const double n2 = obs.J.squaredNorm();
  return n2 > 0.0 ? obs.J.x() * obs.J.x() / n2 : 0.0;
}

/// Truncated-quadratic cost of a forward speed over a subsample of the end side (lower = better).
/// Each point's cost blends its truncated residual and the truncation by forwardWeight: whether a
/// point on the road finds neighbours depends on the speed (its rings are sparse), not on how well
/// the speed fits, so such points must not vote.
double seamCost(const Seam& seam, const std::vector<std::size_t>& sample, const Eigen::Vector3d& v,
                const SweepMotionOptions& o, double cell) {
  const StartGrid grid(seam.start, v, cell);
  std::vector<std::uint32_t> scratch;
  const double tau2 = o.inlier_threshold_m * o.inlier_threshold_m;
  double cost = 0.0;
  for (std::size_t k : sample) {
    const auto obs = observe(seam.end[k], seam.start, grid, v, o, &scratch);
    if (!obs) {
      cost += tau2;
      continue;
    }
    const double e = obs->e0 + obs->J.dot(v), w = forwardWeight(*obs);
    cost += (1.0 - w) * tau2 + w * std::min(e * e, tau2);
  }
  return cost;
}

}  // namespace

bool SweepMotionOptions::isValid(std::string* why) const {
  auto fail = [&](const char* m) {
    if (why) *why = m;
    return false;
  };
  if (!(period_s > 0.0)) return fail("period_s must be > 0");
  if (!(seam_sector_deg > 0.0 && seam_sector_deg <= 90.0)) return fail("seam_sector_deg must be in (0, 90]");
  if (!(min_range_m >= 0.0 && max_range_m > min_range_m)) return fail("min_range_m / max_range_m: need 0 <= min < max");
  if (!(neighbour_radius_m > 0.0 && neighbour_radius_fraction >= 0.0)) return fail("neighbour radius must be > 0");
  if (!(planarity > 0.0 && planarity < 1.0) || min_neighbours < 3) return fail("planarity in (0,1), min_neighbours >= 3");
  if (!(max_speed_mps > 0.0 && speed_step_mps > 0.0 && speed_step_mps <= max_speed_mps))
    return fail("need 0 < speed_step_mps <= max_speed_mps");
  if (!(inlier_threshold_m > 0.0) || !(prior_weight > 0.0) || gauss_newton_iterations < 1)
    return fail("inlier_threshold_m and prior_weight must be > 0, gauss_newton_iterations >= 1");
  if (!(min_forward_points >= 1.0) || !(max_forward_sigma_mps > 0.0))
    return fail("min_forward_points must be >= 1 and max_forward_sigma_mps > 0");
  return true;
}

std::optional<SweepMotionEstimate> estimateSweepMotion(const PointMatrix& points, const SweepMotionOptions& o) {
  assert(o.isValid());
  const Seam seam = seamPoints(points, o);
  if (static_cast<double>(seam.end.size()) < o.min_forward_points || static_cast<int>(seam.start.size()) < o.min_neighbours)
    return std::nullopt;
  const double cell = gridCell(seam);

  // 1. Forward speed by exhaustive search on an evenly spread subsample.
  constexpr std::size_t kSample = 3000;
  std::vector<std::size_t> sample;
  const std::size_t n_sample = std::min(kSample, seam.end.size());
  for (std::size_t k = 0; k < n_sample; ++k) sample.push_back(k * seam.end.size() / n_sample);
  Eigen::Vector3d v = Eigen::Vector3d::Zero();
  double best = seamCost(seam, sample, v, o, cell);
  const int steps = static_cast<int>(std::floor(o.max_speed_mps / o.speed_step_mps));
  for (int s = -steps; s <= steps; ++s) {
    const Eigen::Vector3d cand(s * o.speed_step_mps, 0.0, 0.0);
    const double c = seamCost(seam, sample, cand, o, cell);
    if (c < best) best = c, v = cand;
  }

  // 2. Gauss–Newton with Huber weights over all end-side points, re-associating each time. A weak
  // prior holds the lateral and vertical components near zero (a seam's surfaces — the road, walls
  // across the street behind — rarely see them); the forward one is left to the data, so that a
  // seam which does not see the direction of travel shows up as a large forward σ.
  const double k = o.inlier_threshold_m;
  const double lambda = o.prior_weight * o.period_s * o.period_s;
  const Eigen::Matrix3d prior = Eigen::Vector3d(0.0, lambda, lambda).asDiagonal();
  std::vector<std::uint32_t> scratch;
  Eigen::Matrix3d H = prior;
  double sq_sum = 0.0;
  int inliers = 0;
  double facing = 0.0;  // Σ forwardWeight over the inliers
  for (int it = 0; it < o.gauss_newton_iterations; ++it) {
    const StartGrid grid(seam.start, v, cell);
    H = prior;
    Eigen::Vector3d g = prior * v;
    sq_sum = 0.0;
    inliers = 0;
    facing = 0.0;
    for (const SeamPoint& end : seam.end) {
      const auto obs = observe(end, seam.start, grid, v, o, &scratch);
      if (!obs) continue;
      const double e = obs->e0 + obs->J.dot(v);
      if (std::abs(e) > 3.0 * k) continue;  // another surface
      const double w = std::abs(e) <= k ? 1.0 : k / std::abs(e);
      H += w * obs->J * obs->J.transpose();
      g += w * e * obs->J;
      if (std::abs(e) <= k) sq_sum += e * e, ++inliers, facing += forwardWeight(*obs);
    }
    // Too little seen of the direction of travel: H is (nearly) singular along it.
    if (facing < o.min_forward_points) return std::nullopt;
    v -= H.ldlt().solve(g);
    if (!v.allFinite()) return std::nullopt;
  }
  const double var_x = sq_sum / std::max(1, inliers - 3) * H.inverse()(0, 0);
  if (!(std::isfinite(var_x) && var_x >= 0.0)) return std::nullopt;
  SweepMotionEstimate out;
  out.motion.velocity_lidar_mps = v;
  out.motion.period_s = o.period_s;
  out.forward_sigma_mps = std::sqrt(var_x);
  out.seam_points = inliers;
  out.forward_points = facing;
  if (out.forward_sigma_mps > o.max_forward_sigma_mps) return std::nullopt;
  return out;
}

}  // namespace semmap::calib

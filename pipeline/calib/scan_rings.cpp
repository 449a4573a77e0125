#include "pipeline/calib/scan_rings.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>

namespace semmap::calib {
namespace {

constexpr double kDegToRad = M_PI / 180.0;

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

bool finitePoint(const PointMatrix& p, Eigen::Index i) {
  return std::isfinite(p(i, 0)) && std::isfinite(p(i, 1)) && std::isfinite(p(i, 2)) &&
         (p(i, 0) != 0.0f || p(i, 1) != 0.0f);
}

/// Sorts a run by azimuth and fills its elevation and azimuth step.
ScanRing makeRing(const PointMatrix& points, std::vector<std::uint32_t> idx) {
  ScanRing ring;
  std::vector<double> az(idx.size());
  for (std::size_t i = 0; i < idx.size(); ++i) az[i] = azimuthOf(points, idx[i]);
  std::vector<std::size_t> order(idx.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return az[a] < az[b]; });
  ring.indices.reserve(idx.size());
  std::vector<double> elev, steps;
  for (std::size_t k = 0; k < order.size(); ++k) {
    ring.indices.push_back(idx[order[k]]);
    elev.push_back(elevationOf(points, idx[order[k]]));
    if (k > 0) {
      const double d = az[order[k]] - az[order[k - 1]];
      if (d > 0) steps.push_back(d);
    }
  }
  ring.elevation_rad = median(elev);
  ring.azimuth_step_rad = median(steps);
  return ring;
}

/// Splits the storage order at azimuth wraps. Returns the runs (possibly many tiny ones when
/// the cloud is not ring-ordered).
std::vector<std::vector<std::uint32_t>> storageOrderRuns(const PointMatrix& points, double break_rad) {
  std::vector<std::uint32_t> valid;
  for (Eigen::Index i = 0; i < points.rows(); ++i)
    if (finitePoint(points, i)) valid.push_back(static_cast<std::uint32_t>(i));
  std::vector<std::vector<std::uint32_t>> runs;
  if (valid.empty()) return runs;
  // Direction of rotation: the sign of the typical azimuth increment.
  std::vector<double> diffs;
  for (std::size_t k = 1; k < valid.size(); k += std::max<std::size_t>(1, valid.size() / 2000)) {
    double d = azimuthOf(points, valid[k]) - azimuthOf(points, valid[k - 1]);
    if (std::abs(d) < M_PI) diffs.push_back(d);
  }
  const double sign = median(diffs) >= 0 ? 1.0 : -1.0;
  runs.emplace_back();
  double prev = azimuthOf(points, valid[0]);
  for (std::uint32_t row : valid) {
    const double az = azimuthOf(points, row);
    // Within one laser's revolution the azimuth only advances; a jump back (the wrap +π → −π, or
    // the next laser starting over when parts of the turn returned nothing) starts a new run.
    if (sign * (az - prev) < -break_rad) runs.emplace_back();
    runs.back().push_back(row);
    prev = az;
  }
  return runs;
}

/// Fallback: clusters of sorted elevation angles.
std::vector<std::vector<std::uint32_t>> elevationClusters(const PointMatrix& points, double gap_rad) {
  std::vector<std::pair<double, std::uint32_t>> el;
  for (Eigen::Index i = 0; i < points.rows(); ++i)
    if (finitePoint(points, i)) el.emplace_back(elevationOf(points, static_cast<std::uint32_t>(i)), static_cast<std::uint32_t>(i));
  std::sort(el.begin(), el.end());
  std::vector<std::vector<std::uint32_t>> clusters;
  for (std::size_t k = 0; k < el.size(); ++k) {
    if (k == 0 || el[k].first - el[k - 1].first >= gap_rad) clusters.emplace_back();
    clusters.back().push_back(el[k].second);
  }
  return clusters;
}

/// A storage order is ring-like when most points sit in long runs.
bool looksLikeRings(const std::vector<std::vector<std::uint32_t>>& runs, std::size_t total, int min_points) {
  if (runs.size() < 2 || total == 0) return false;
  std::size_t in_long = 0;
  for (const auto& r : runs)
    if (static_cast<int>(r.size()) >= std::max(min_points, 50)) in_long += r.size();
  return in_long >= 0.9 * static_cast<double>(total);
}

void assignLasers(ScanRings& out, double tolerance_rad) {
  std::vector<std::size_t> order(out.rings.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(),
            [&](std::size_t a, std::size_t b) { return out.rings[a].elevation_rad > out.rings[b].elevation_rad; });
  std::vector<std::vector<double>> members;
  double last = INFINITY;
  for (std::size_t i : order) {
    const double e = out.rings[i].elevation_rad;
    if (members.empty() || last - e >= tolerance_rad) members.emplace_back();
    members.back().push_back(e);
    out.rings[i].laser = static_cast<int>(members.size()) - 1;
    last = e;
  }
  out.laser_elevation_rad.clear();
  for (auto& m : members) out.laser_elevation_rad.push_back(median(m));
}

}  // namespace

bool ScanRingOptions::isValid(std::string* why) const {
  auto fail = [&](const char* m) {
    if (why) *why = m;
    return false;
  };
  if (!(same_laser_tolerance_deg > 0.0 && same_laser_tolerance_deg < 5.0))
    return fail("same_laser_tolerance_deg must be in (0, 5)");
  if (!(elevation_gap_deg > 0.0 && elevation_gap_deg < 5.0)) return fail("elevation_gap_deg must be in (0, 5)");
  if (min_ring_points < 2) return fail("min_ring_points must be >= 2");
  if (!(run_break_deg > 0.0 && run_break_deg <= 180.0)) return fail("run_break_deg must be in (0, 180]");
  return true;
}

double azimuthOf(const PointMatrix& p, std::uint32_t row) { return std::atan2(double(p(row, 1)), double(p(row, 0))); }

double elevationOf(const PointMatrix& p, std::uint32_t row) {
  return std::atan2(double(p(row, 2)), std::hypot(double(p(row, 0)), double(p(row, 1))));
}

ScanRings buildScanRings(const PointMatrix& points, const ScanRingOptions& options) {
  ScanRings out;
  auto runs = storageOrderRuns(points, options.run_break_deg * kDegToRad);
  std::size_t total = 0;
  for (const auto& r : runs) total += r.size();
  out.from_storage_order = looksLikeRings(runs, total, options.min_ring_points);
  if (!out.from_storage_order) runs = elevationClusters(points, options.elevation_gap_deg * kDegToRad);
  for (auto& r : runs)
    if (static_cast<int>(r.size()) >= options.min_ring_points) out.rings.push_back(makeRing(points, std::move(r)));
  assignLasers(out, options.same_laser_tolerance_deg * kDegToRad);
  return out;
}

}  // namespace semmap::calib

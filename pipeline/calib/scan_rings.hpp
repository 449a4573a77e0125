#pragma once
// The scan-line structure of a spinning multi-beam lidar cloud: which points are horizontal
// neighbours (same laser, consecutive azimuth) and which lasers are vertical neighbours.
// Both the target's edge extraction and the drift check's depth discontinuities need it, and
// Frame::points_lidar carries no ring index.
//
// Two ways to recover it: (1) storage order, as KITTI and semmap's simulators write it — one
// laser's revolution after another, azimuth monotonic within each; a run ends where the azimuth
// jumps back. (2) Fallback for unordered clouds: cluster the points' elevation angles. (2) assumes
// all beams start at one origin; multi-laser heads with vertical offsets smear elevations at
// short range, so (1) is preferred whenever the order looks like rings.
#include <cstdint>
#include <string>
#include <vector>

#include "pipeline/frame.hpp"

namespace semmap::calib {

struct ScanRing {
  /// Rows of the cloud, sorted by azimuth (ascending, in (−π, π]).
  std::vector<std::uint32_t> indices;
  double elevation_rad = 0.0;      // median elevation of the ring's points
  double azimuth_step_rad = 0.0;   // median azimuth spacing of consecutive points
  /// Rings of the same laser (several accumulated revolutions) share an id; lasers are numbered
  /// from the top (0 = highest elevation) down.
  int laser = 0;
};

struct ScanRingOptions {
  /// Runs (revolutions of one laser) whose median elevations differ by less than this belong to
  /// the same laser [deg]. Below the HDL-64E's smallest beam spacing (~0.33°).
  double same_laser_tolerance_deg = 0.12;
  /// Fallback clustering: a gap of at least this between sorted elevations starts a new ring [deg].
  double elevation_gap_deg = 0.1;
  /// Storage order: a backward azimuth jump larger than this ends a run [deg]. Small backward
  /// jitter (a few hundredths of a degree) is tolerated.
  double run_break_deg = 1.0;
  /// Runs / clusters with fewer points are dropped (stray returns).
  int min_ring_points = 8;

  bool isValid(std::string* why = nullptr) const;
};

struct ScanRings {
  std::vector<ScanRing> rings;
  /// Median elevation of each laser [rad], index = ScanRing::laser, descending.
  std::vector<double> laser_elevation_rad;
  bool from_storage_order = false;

  int numLasers() const { return static_cast<int>(laser_elevation_rad.size()); }
};

ScanRings buildScanRings(const PointMatrix& points, const ScanRingOptions& options = {});

/// Azimuth atan2(y, x) and elevation atan2(z, √(x²+y²)) of a lidar-frame point [rad].
double azimuthOf(const PointMatrix& points, std::uint32_t row);
double elevationOf(const PointMatrix& points, std::uint32_t row);

}  // namespace semmap::calib

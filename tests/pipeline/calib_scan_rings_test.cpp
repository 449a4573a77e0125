#include "pipeline/calib/scan_rings.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numeric>

namespace semmap::calib {
namespace {

constexpr int kLasers = 16;

/// A spinning lidar inside a cylinder of radius 10 m: `revolutions` turns, laser by laser, azimuth
/// ascending, a gap of missing returns behind the sensor.
PointMatrix cylinderScan(int revolutions) {
  std::vector<float> v;
  for (int rev = 0; rev < revolutions; ++rev)
    for (int l = 0; l < kLasers; ++l) {
      const double el = (2.0 - 1.5 * l) * M_PI / 180.0;
      for (double az = -M_PI + 0.001 * rev; az < M_PI; az += 0.0035) {
        if (std::abs(az) > 2.8) continue;
        v.insert(v.end(), {float(10 * std::cos(az)), float(10 * std::sin(az)), float(10 * std::tan(el)), 0.5f});
      }
    }
  PointMatrix p(static_cast<Eigen::Index>(v.size() / 4), 4);
  std::copy(v.begin(), v.end(), p.data());
  return p;
}

void expectLasers(const ScanRings& rings, int revolutions) {
  ASSERT_EQ(rings.numLasers(), kLasers);
  EXPECT_EQ(static_cast<int>(rings.rings.size()), kLasers * revolutions);
  for (int l = 1; l < kLasers; ++l) EXPECT_GT(rings.laser_elevation_rad[l - 1], rings.laser_elevation_rad[l]);
  for (const auto& ring : rings.rings) EXPECT_NEAR(ring.azimuth_step_rad, 0.0035, 1e-4);
}

TEST(CalibScanRings, StorageOrderGivesLasersAndRevolutions) {
  const PointMatrix p = cylinderScan(3);
  const ScanRings rings = buildScanRings(p);
  EXPECT_TRUE(rings.from_storage_order);
  expectLasers(rings, 3);
  EXPECT_NEAR(rings.laser_elevation_rad[0], 2.0 * M_PI / 180.0, 1e-3);
}

TEST(CalibScanRings, ShuffledCloudFallsBackToElevations) {
  const PointMatrix p = cylinderScan(1);
  std::vector<Eigen::Index> order(static_cast<std::size_t>(p.rows()));
  std::iota(order.begin(), order.end(), 0);
  for (std::size_t i = 0; i < order.size(); ++i) std::swap(order[i], order[(i * 7919) % order.size()]);
  PointMatrix shuffled(p.rows(), 4);
  for (Eigen::Index i = 0; i < p.rows(); ++i) shuffled.row(i) = p.row(order[static_cast<std::size_t>(i)]);
  const ScanRings rings = buildScanRings(shuffled);
  EXPECT_FALSE(rings.from_storage_order);
  expectLasers(rings, 1);
  for (const auto& ring : rings.rings)
    for (std::size_t k = 1; k < ring.indices.size(); ++k)
      EXPECT_LE(azimuthOf(shuffled, ring.indices[k - 1]), azimuthOf(shuffled, ring.indices[k]));
}

TEST(CalibScanRings, EmptyAndInvalidPoints) {
  EXPECT_TRUE(buildScanRings(PointMatrix(0, 4)).rings.empty());
  PointMatrix p(3, 4);
  p.setConstant(NAN);
  EXPECT_TRUE(buildScanRings(p).rings.empty());
  ScanRingOptions o;
  o.min_ring_points = 1;
  std::string why;
  EXPECT_FALSE(o.isValid(&why));
  EXPECT_NE(why.find("min_ring_points"), std::string::npos);
}

}  // namespace
}  // namespace semmap::calib

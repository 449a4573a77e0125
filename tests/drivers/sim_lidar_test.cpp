#include "drivers/sim/lidar.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <utility>

#include "drivers/sim/materials.hpp"

namespace semmap::sim {
namespace {

Eigen::Isometry3d poseAtHeight(double z, double yaw = 0.0) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(0, 0, z);
  return T;
}

TEST(SimLidar, BeamsSpanTheHdl64Field) {
  const LidarParams p;
  const std::vector<double> e = beamElevations_deg(p);
  ASSERT_EQ(e.size(), 64u);
  EXPECT_DOUBLE_EQ(e.front(), 2.0);
  EXPECT_DOUBLE_EQ(e.back(), -24.9);
  for (std::size_t i = 1; i < e.size(); ++i) EXPECT_LT(e[i], e[i - 1]);
  EXPECT_NEAR(e[1] - e[0], -(2.0 + 8.33) / 31.0, 1e-12) << "upper block: about 1/3 degree apart";
  LidarParams one;
  one.beams = 1;
  EXPECT_EQ(beamElevations_deg(one).size(), 1u);
}

/// Over the bare background plane every downward beam returns, at the range geometry predicts.
TEST(SimLidar, NoiselessScanOfFlatGroundIsExact) {
  const Scene scene({});
  LidarParams p;
  p.beams = 16;
  p.azimuth_step_deg = 2.0;
  p.range_noise_m = 0.0;
  p.intensity_noise = 0.0;
  p.dropout = 0.0;
  Rng rng(1);
  const double height = 1.73;
  const LidarScan scan = castLidar(scene, 7, poseAtHeight(height, 0.8), p, rng);
  const double ground_z = -0.02 - height;  // the background plane in the lidar frame
  int downward = 0;
  for (double e : beamElevations_deg(p)) {
    if (e < 0 && std::abs(ground_z / std::sin(e * M_PI / 180.0)) <= p.max_range_m) ++downward;
  }
  ASSERT_EQ(scan.points.rows(), downward * 180);
  ASSERT_EQ(scan.labels.size(), static_cast<std::size_t>(scan.points.rows()));
  for (Eigen::Index i = 0; i < scan.points.rows(); ++i) {
    EXPECT_NEAR(scan.points(i, 2), ground_z, 1e-4);
    EXPECT_GE(scan.points(i, 3), 0.0f);
    EXPECT_LE(scan.points(i, 3), 1.0f);
    EXPECT_EQ(scan.labels[i], materialClass(Material::kField));
  }
}

TEST(SimLidar, RangeNoiseAndDropoutHaveTheirStatistics) {
  // A wall 10 m ahead, high above the background plane so that only the wall returns.
  const double height = 100.0;
  std::vector<Primitive> prims{makeBox({11, 0, height}, {1, 2000, 40}, 0.0, Material::kConcrete)};
  const Scene scene(std::move(prims));
  LidarParams p;
  p.beams = 32;
  p.azimuth_step_deg = 0.5;
  p.range_noise_m = 0.03;
  p.dropout = 0.05;
  Rng rng(2);
  const LidarScan scan = castLidar(scene, 7, poseAtHeight(height), p, rng);
  double sum = 0, sum2 = 0;
  for (Eigen::Index i = 0; i < scan.points.rows(); ++i) {
    const Eigen::Vector3f q = scan.points.row(i).head<3>().transpose();
    ASSERT_EQ(scan.labels[i], materialClass(Material::kConcrete));
    // The wall face is x = 10: the true range along this beam's direction.
    const double r = q.norm() - 10.0 / (q.x() / q.norm());
    sum += r;
    sum2 += r * r;
  }
  const double n = static_cast<double>(scan.points.rows());
  ASSERT_GT(n, 5000);
  EXPECT_NEAR(sum / n, 0.0, 0.002);
  EXPECT_NEAR(std::sqrt(sum2 / n), 0.03, 0.002);
  // Rays that reach the wall within range, from the scan geometry; 5 % of them are lost.
  int reachable = 0;
  const int columns = 720;
  for (double e : beamElevations_deg(p)) {
    for (int c = 0; c < columns; ++c) {
      const double az = M_PI - 2.0 * M_PI * c / columns;
      const double forward = std::cos(az) * std::cos(e * M_PI / 180.0);
      if (forward > 0 && 10.0 / forward <= p.max_range_m) ++reachable;
    }
  }
  EXPECT_NEAR(n / reachable, 0.95, 0.01);
}

TEST(SimLidar, SameRandomStateSameScan) {
  std::vector<Primitive> prims{makeBox({6, 0, 1}, {1, 2, 1}, 0.2, Material::kBrick)};
  const Scene scene(std::move(prims));
  LidarParams p;
  p.beams = 8;
  Rng a(5), b(5);
  const LidarScan x = castLidar(scene, 7, poseAtHeight(1.7), p, a), y = castLidar(scene, 7, poseAtHeight(1.7), p, b);
  EXPECT_EQ(x.points, y.points);
  EXPECT_EQ(x.labels, y.labels);
}

/// Share of `n` draws for which lidarIntensity reports 0, and the mean of the other returns.
std::pair<double, double> zeroShareAndMean(float reflectivity, float mirror, double cos_i, double range, int n = 20000) {
  const LidarParams p;
  int zeros = 0;
  double sum = 0.0;
  for (int i = 0; i < n; ++i) {
    const double v = lidarIntensity(reflectivity, mirror, cos_i, range, (i + 0.5) / n, 0.0, p);
    if (v == 0.0) {
      ++zeros;
    } else {
      sum += v;
    }
  }
  return {static_cast<double>(zeros) / n, zeros == n ? 0.0 : sum / (n - zeros)};
}

/// The intensity law reproduces what SemanticKITTI's HDL-64E reports (docs/sim.md): road
/// remission barely depends on the incidence, far grazing road often reports 0, and so does car
/// paint unless the beam meets it head-on.
TEST(SimLidar, IntensityFollowsTheMeasuredSensor) {
  // Road at 5 m (beam ~20 degrees above the surface) and at 17 m (~6 degrees): within 10 %.
  const auto near_road = zeroShareAndMean(0.32f, 0.0f, 0.33, 5.0);
  const auto mid_road = zeroShareAndMean(0.32f, 0.0f, 0.10, 17.0);
  EXPECT_NEAR(mid_road.second / near_road.second, 0.95, 0.05);
  EXPECT_LT(near_road.first, 0.02);
  EXPECT_LT(mid_road.first, 0.12);
  // Road at 35 m: about half the returns too weak to grade (KITTI: 54 % beyond 25 m).
  const auto far_road = zeroShareAndMean(0.32f, 0.0f, 0.05, 35.0);
  EXPECT_GT(far_road.first, 0.3);
  EXPECT_LT(far_road.first, 0.7);
  // A wall at the same range, facing the sensor, mostly returns (KITTI: 10 % zeros).
  EXPECT_LT(zeroShareAndMean(0.45f, 0.0f, 0.7, 35.0).first, 0.1);
  // Car paint at 8 m seen obliquely: about half the returns mirrored away (KITTI: 51 %);
  // head-on it returns.
  const auto paint = zeroShareAndMean(0.25f, 0.45f, 0.5, 8.0);
  EXPECT_GT(paint.first, 0.35);
  EXPECT_LT(paint.first, 0.6);
  EXPECT_LT(zeroShareAndMean(0.25f, 0.45f, 1.0, 8.0).first, 0.01);
  // Out-of-range inputs are clamped, never NaN.
  const LidarParams p;
  for (double c : {-1.0, 2.0, std::nan("")}) {
    const double v = lidarIntensity(2.0f, -1.0f, c, 0.0, 0.99, 5.0, p);
    EXPECT_GE(v, 0.0);
    EXPECT_LE(v, 1.0);
  }
}

}  // namespace
}  // namespace semmap::sim

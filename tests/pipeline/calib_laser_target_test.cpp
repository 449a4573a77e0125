#include "pipeline/calib/laser_target.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <optional>

namespace semmap::calib {
namespace {

/// A minimal multi-beam lidar ray-cast against the target, a wall behind it and the ground —
/// independent of the drivers' simulator, without mixed returns.
struct Scene {
  TargetSpec spec;
  Eigen::Isometry3d T_lidar_target = Eigen::Isometry3d::Identity();
  bool with_target = true;
  double noise_m = 0.005;

  std::optional<double> rect(const Eigen::Vector3d& d, int which) const {
    const Eigen::Matrix3d R = T_lidar_target.linear();
    const Eigen::Vector3d c = T_lidar_target *
        (which == 0 ? Eigen::Vector3d::Zero() : Eigen::Vector3d(spec.foreground_offset_x_m, spec.foreground_offset_y_m, spec.standoff_m));
    const Eigen::Vector2d half = 0.5 * rectangleSize(spec, which);
    const double t = R.col(2).dot(c) / R.col(2).dot(d);
    if (!(t > 0)) return std::nullopt;
    const Eigen::Vector3d q = R.transpose() * (t * d - c);
    if (std::abs(q.x()) > half.x() || std::abs(q.y()) > half.y()) return std::nullopt;
    return t;
  }
  std::optional<double> cast(const Eigen::Vector3d& d) const {
    std::optional<double> best;
    auto take = [&](std::optional<double> t) {
      if (t && (!best || *t < *best)) best = t;
    };
    if (with_target) take(rect(d, 0)), take(rect(d, 1));
    // A wall 3 m behind the target's centre, facing the lidar (x = const), and the road.
    const double wall_x = T_lidar_target.translation().x() + 3.0;
    if (d.x() > 1e-6) take(wall_x / d.x());
    if (d.z() < -1e-6) take(-1.73 / d.z());
    if (best && *best > 60.0) best.reset();
    return best;
  }
  PointMatrix scan(int revolutions) const {
    std::vector<float> v;
    const double step = 0.1728 * M_PI / 180.0;
    int k = 0;
    for (int rev = 0; rev < revolutions; ++rev)
      for (int l = 0; l < 64; ++l) {
        const double el = (2.0 - 26.9 * l / 63.0) * M_PI / 180.0;
        for (double az = -M_PI + step * (0.37 * rev - std::floor(0.37 * rev)); az < M_PI; az += step) {
          const Eigen::Vector3d d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
          const auto t = cast(d);
          ++k;
          if (!t) continue;
          const Eigen::Vector3d p = (*t + noise_m * std::sin(12.9898 * k) * 1.7) * d;
          v.insert(v.end(), {float(p.x()), float(p.y()), float(p.z()), 0.5f});
        }
      }
    PointMatrix out(static_cast<Eigen::Index>(v.size() / 4), 4);
    std::copy(v.begin(), v.end(), out.data());
    return out;
  }
};

Eigen::Isometry3d targetAt(double x, double y, double z, double yaw_deg, double roll_deg) {
  // Facing the lidar (target z towards −x_lidar), then turned and rolled.
  Eigen::Matrix3d base;
  base << 0, 0, -1, -1, 0, 0, 0, 1, 0;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = base * Eigen::AngleAxisd(yaw_deg * M_PI / 180, Eigen::Vector3d::UnitY()).toRotationMatrix() *
               Eigen::AngleAxisd(roll_deg * M_PI / 180, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(x, y, z);
  return T;
}

TEST(CalibLaserTarget, FindsTheCornersOfARolledTarget) {
  for (const auto& pose : {targetAt(4.5, 0.4, -0.6, 20, 18), targetAt(6.0, -0.8, -0.4, -25, -22)}) {
    Scene scene;
    scene.T_lidar_target = pose;
    const LaserTargetResult r = detectLaserTarget(scene.scan(4), scene.spec);
    ASSERT_TRUE(r.ok) << r.failure;
    const TargetCorners truth = transformCorners(pose, modelCorners(scene.spec));
    double sum = 0.0;
    for (int i = 0; i < kNumCorners; ++i) {
      EXPECT_LT((r.corners[i] - truth[i]).norm(), 0.015) << "corner " << i;
      sum += (r.corners[i] - truth[i]).norm();
    }
    EXPECT_LT(sum / kNumCorners, 0.008);
    EXPECT_GT(r.edges.size(), 200u);
    EXPECT_GT(r.planes[0].normal.dot(-pose.translation()), 0.0);  // normals face the sensor
    EXPECT_LT(std::acos(std::min(1.0, r.planes[0].normal.dot(pose.linear().col(2)))), 0.3 * M_PI / 180);
  }
}

TEST(CalibLaserTarget, NoTargetIsAClearFailure) {
  Scene scene;
  scene.T_lidar_target = targetAt(5.0, 0.0, -0.5, 0, 15);
  scene.with_target = false;
  const LaserTargetResult r = detectLaserTarget(scene.scan(2), scene.spec);
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.failure.find("target not found"), std::string::npos) << r.failure;
}

TEST(CalibLaserTarget, WrongStandOffIsRejected) {
  Scene scene;
  scene.T_lidar_target = targetAt(5.0, 0.0, -0.5, 10, 15);
  TargetSpec wrong = scene.spec;
  wrong.standoff_m = 0.45;
  const LaserTargetResult r = detectLaserTarget(scene.scan(2), wrong);
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.failure.find("stand-off"), std::string::npos) << r.failure;
}

TEST(CalibLaserTarget, OptionsValidationNamesTheField) {
  LaserTargetOptions o;
  std::string why;
  EXPECT_TRUE(o.isValid(&why)) << why;
  o.max_planes = 1;
  EXPECT_FALSE(o.isValid(&why));
  EXPECT_NE(why.find("max_planes"), std::string::npos);
}

}  // namespace
}  // namespace semmap::calib

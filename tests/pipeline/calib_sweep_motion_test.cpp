#include "pipeline/calib/sweep_motion.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

#include "drivers/source.hpp"
#include "pipeline/calib/drift_refine.hpp"
#include "tests/common/test_data.hpp"

namespace semmap::calib {
namespace {

/// Distance along the ray o + s·d to the nearest face of an axis-aligned box, or ∞ (slab method).
double hitBox(const Eigen::Vector3d& o, const Eigen::Vector3d& d, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
  double t0 = 0.0, t1 = std::numeric_limits<double>::infinity();
  for (int k = 0; k < 3; ++k) {
    if (std::abs(d[k]) < 1e-12) {
      if (o[k] < lo[k] || o[k] > hi[k]) return std::numeric_limits<double>::infinity();
      continue;
    }
    double a = (lo[k] - o[k]) / d[k], b = (hi[k] - o[k]) / d[k];
    if (a > b) std::swap(a, b);
    t0 = std::max(t0, a);
    t1 = std::min(t1, b);
  }
  return t0 <= t1 && t0 > 0.0 ? t0 : std::numeric_limits<double>::infinity();
}

struct Street {
  bool back_wall = true;     // a building across the street behind, and a parked car
  double side_walls_m = 8.0; // building fronts at y = ±this
};

/// One sweep of a 32-beam lidar 1.7 m above a street, driving along +x at `speed_mps`: the
/// return at azimuth a is measured at t = −a/ω (SweepMotion) from where the lidar is then, and
/// stored in the lidar frame of that instant — the skew a real, uncompensated scan has.
PointMatrix sweepThrough(const Street& street, double speed_mps, double period_s = 0.1) {
  std::vector<float> rows;
  for (int l = 0; l < 32; ++l) {
    const double el = (-22.0 + 0.85 * l) * M_PI / 180.0;
    for (double az = -M_PI + 1e-4; az <= M_PI; az += 0.2 * M_PI / 180.0) {
      const double t = -az / (2.0 * M_PI) * period_s;
      const Eigen::Vector3d origin(speed_mps * t, 0.0, 1.7);
      const Eigen::Vector3d d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
      double s = std::numeric_limits<double>::infinity();
      if (d.z() < 0) s = std::min(s, -origin.z() / d.z());                                  // road
      if (std::abs(d.y()) > 1e-9) s = std::min(s, (std::copysign(street.side_walls_m, d.y()) - origin.y()) / d.y());
      if (street.back_wall) {
        if (d.x() < 0) s = std::min(s, (-22.0 - origin.x()) / d.x());                       // across the street
        s = std::min(s, hitBox(origin, d, {-11.0, -3.5, 0.0}, {-7.0, -1.7, 1.5}));          // a parked car
      }
      if (!(s < 60.0)) continue;
      const Eigen::Vector3d p_lidar = s * d;  // in the lidar's frame at time t (no rotation)
      rows.insert(rows.end(), {float(p_lidar.x()), float(p_lidar.y()), float(p_lidar.z()), 0.5f});
    }
  }
  PointMatrix P(static_cast<Eigen::Index>(rows.size() / 4), 4);
  std::copy(rows.begin(), rows.end(), P.data());
  return P;
}

TEST(CalibSweepMotion, RecoversTheSpeedOfASkewedSweep) {
  for (double v : {0.0, 4.0, -3.0, 12.0}) {
    const auto est = estimateSweepMotion(sweepThrough(Street{}, v));
    ASSERT_TRUE(est.has_value()) << "v " << v;
    EXPECT_NEAR(est->motion.velocity_lidar_mps.x(), v, 0.3) << "v " << v;
    EXPECT_NEAR(est->motion.velocity_lidar_mps.y(), 0.0, 0.3) << "v " << v;
    EXPECT_NEAR(est->motion.velocity_lidar_mps.z(), 0.0, 0.3) << "v " << v;
    EXPECT_LT(est->forward_sigma_mps, 0.5);
    EXPECT_GE(est->forward_points, 10.0);  // the building behind: ~3 columns × 10 lasers
    EXPECT_GT(est->seam_points, est->forward_points);  // and the road
    EXPECT_DOUBLE_EQ(est->motion.period_s, 0.1);
  }
}

TEST(CalibSweepMotion, OpenSpaceBehindTellsNothing) {
  // Only the road and walls parallel to the direction of travel cross the seam: no speed shows.
  Street open;
  open.back_wall = false;
  EXPECT_FALSE(estimateSweepMotion(sweepThrough(open, 6.0)).has_value());
}

TEST(CalibSweepMotion, EmptyOrNonFiniteCloudsGiveNoEstimate) {
  EXPECT_FALSE(estimateSweepMotion(PointMatrix(0, 4)).has_value());
  PointMatrix nan = PointMatrix::Constant(500, 4, std::numeric_limits<float>::quiet_NaN());
  EXPECT_FALSE(estimateSweepMotion(nan).has_value());
  // Scattered returns (rain, foliage) behind the vehicle: no planar patches, no estimate.
  PointMatrix noise = 20.0f * PointMatrix::Random(20000, 4);
  noise.col(0) = -noise.col(0).cwiseAbs();
  EXPECT_FALSE(estimateSweepMotion(noise).has_value());
}

TEST(CalibSweepMotion, OptionsValidation) {
  std::string why;
  EXPECT_TRUE(SweepMotionOptions{}.isValid(&why)) << why;
  SweepMotionOptions o;
  o.period_s = 0.0;
  EXPECT_FALSE(o.isValid(&why));
  o = {};
  o.speed_step_mps = 0.0;
  EXPECT_FALSE(o.isValid(&why));
  o = {};
  o.planarity = 1.5;
  EXPECT_FALSE(o.isValid(&why));
  o = {};
  o.max_range_m = 1.0;
  EXPECT_FALSE(o.isValid(&why));
}

std::vector<Frame> kittiRawFrames(const std::string& root) {
  const auto source = openSource(root);
  std::vector<Frame> frames;
  for (std::size_t i = 0; i < source->size(); ++i) frames.push_back(source->frame(i));
  return frames;
}

// KITTI's synced scans are motion-compensated by the provider: their seams are still although
// the car drives at ~2.4 m/s; the same scans skewed by a known speed show that speed.
TEST(CalibSweepMotion, KittiRawScansAreCompensatedAndAnAddedSkewIsFound) {
  SEMMAP_SHARED_OR_SKIP(root, "kitti-raw/2011_09_26/2011_09_26_drive_0052_sync");
  const auto frames = kittiRawFrames(root);
  ASSERT_GE(frames.size(), 3u);
  const auto from_poses = sweepMotions(frames, 0.5, 0.1);
  for (std::size_t i = 0; i < 3; ++i) {
    ASSERT_TRUE(from_poses[i].has_value());
    ASSERT_GT(from_poses[i]->velocity_lidar_mps.x(), 2.0);
    const auto still = estimateSweepMotion(frames[i].points_lidar);
    ASSERT_TRUE(still.has_value()) << "frame " << i;
    EXPECT_LT(still->motion.velocity_lidar_mps.norm(), 0.5) << "frame " << i;
    PointMatrix skewed = frames[i].points_lidar;
    for (Eigen::Index k = 0; k < skewed.rows(); ++k) {
      const double t = -std::atan2(skewed(k, 1), skewed(k, 0)) / (2.0 * M_PI) * 0.1;
      skewed(k, 0) -= static_cast<float>(5.0 * t);  // as if measured from a lidar moving at 5 m/s
    }
    const auto moving = estimateSweepMotion(skewed);
    ASSERT_TRUE(moving.has_value()) << "frame " << i;
    EXPECT_NEAR(moving->motion.velocity_lidar_mps.x(), 5.0, 0.4) << "frame " << i;
  }
}

TEST(CalibSweepMotion, AutoDeskewLeavesCompensatedScansAlone) {
  SEMMAP_SHARED_OR_SKIP(root, "kitti-raw/2011_09_26/2011_09_26_drive_0052_sync");
  auto frames = kittiRawFrames(root);
  frames.resize(3);
  EdgeAlignmentOptions o = DriftRefineOptions::sharpScoring();
  o.deskew = EdgeAlignmentOptions::Deskew::kAuto;
  const SweepPlan plan = planDeskew(frames, o);
  ASSERT_TRUE(plan.motion_compensated.has_value());
  EXPECT_TRUE(*plan.motion_compensated);
  for (const auto& m : plan.used) EXPECT_FALSE(m.has_value());
  o.deskew = EdgeAlignmentOptions::Deskew::kPoses;
  const SweepPlan by_poses = planDeskew(frames, o);
  for (std::size_t i = 0; i < frames.size(); ++i) {
    ASSERT_TRUE(by_poses.used[i].has_value());
    EXPECT_FALSE(by_poses.from_scan[i].has_value());  // not examined unless asked
  }
}

TEST(CalibSweepMotion, AutoDeskewUsesTheSeamOfSkewedScans) {
  // Three sweeps at 6 m/s with poses that say so: the seams agree, so the scans are de-skewed,
  // each with its own seam's estimate.
  std::vector<Frame> frames(3);
  for (int i = 0; i < 3; ++i) {
    Frame& f = frames[static_cast<std::size_t>(i)];
    f.points_lidar = sweepThrough(Street{}, 6.0);
    f.stamp_ns = 100'000'000LL * i;
    Pose pose;
    pose.T_world_lidar.translation() = Eigen::Vector3d(0.6 * i, 0, 0);
    f.pose = pose;
  }
  EdgeAlignmentOptions o = DriftRefineOptions::sharpScoring();
  o.deskew = EdgeAlignmentOptions::Deskew::kAuto;
  const SweepPlan plan = planDeskew(frames, o);
  ASSERT_TRUE(plan.motion_compensated.has_value());
  EXPECT_FALSE(*plan.motion_compensated);
  for (std::size_t i = 0; i < frames.size(); ++i) {
    ASSERT_TRUE(plan.used[i].has_value());
    ASSERT_TRUE(plan.from_scan[i].has_value());
    EXPECT_EQ(plan.used[i]->velocity_lidar_mps, plan.from_scan[i]->motion.velocity_lidar_mps);
    EXPECT_NEAR(plan.used[i]->velocity_lidar_mps.x(), 6.0, 0.3);
  }
  o.deskew = EdgeAlignmentOptions::Deskew::kOff;
  for (const auto& m : planDeskew(frames, o, /*examine_scans=*/true).used) EXPECT_FALSE(m.has_value());
}

}  // namespace
}  // namespace semmap::calib

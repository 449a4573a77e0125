#include "pipeline/enu_frame.hpp"

#include <gtest/gtest.h>

#include "pipeline/error.hpp"

namespace semmap {
namespace {

TEST(EnuFrame, RoundTripsWgs84AndEnu) {
  const EnuFrame g({51.75197, -1.25775, 110.0});
  for (const Eigen::Vector3d& p : {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(120.5, -33.25, 4.0), Eigen::Vector3d(30000, 20000, 50)}) {
    const GeoPoint w = g.toWgs84(p);
    EXPECT_LT((g.toEnu(w) - p).norm(), 1e-6) << p.transpose();
  }
  EXPECT_NEAR(g.toWgs84(Eigen::Vector3d::Zero()).lat_deg, 51.75197, 1e-12);
  EXPECT_GT(g.toWgs84(Eigen::Vector3d(1000, 0, 0)).lon_deg, -1.25775);  // east is +lon
}

TEST(EnuFrame, TransformBetweenEnuFramesIsExactAndRigid) {
  const EnuFrame a({48.98, 8.39, 116.0});
  const GeoPoint other{48.99, 8.41, 120.0};
  const Eigen::Isometry3d T = a.T_this_other(other);
  EXPECT_NEAR((T.linear() * T.linear().transpose() - Eigen::Matrix3d::Identity()).norm(), 0.0, 1e-12);
  const EnuFrame b(other);
  for (const Eigen::Vector3d& p_b : {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(250, -80, 3)}) {
    const Eigen::Vector3d via_geodetic = a.toEnu(b.toWgs84(p_b));
    EXPECT_LT((T * p_b - via_geodetic).norm(), 1e-6);
  }
  EXPECT_TRUE(a.T_this_other(a.origin()).isApprox(Eigen::Isometry3d::Identity()));
  Pose local;
  local.T_world_lidar.translation() << 1, 2, 3;
  EXPECT_TRUE(a.T_map_lidar(local).isApprox(local.T_world_lidar));
}

TEST(EnuFrame, RejectsInvalidOrigins) {
  EXPECT_THROW(EnuFrame({91.0, 0.0, 0.0}), Error);
  EXPECT_THROW(EnuFrame({0.0, std::nan(""), 0.0}), Error);
}

}  // namespace
}  // namespace semmap

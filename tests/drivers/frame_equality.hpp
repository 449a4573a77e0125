#pragma once
// Field-by-field, bit-exact comparison of Frames (log replay must reproduce every field).
#include <gtest/gtest.h>

#include <cstring>

#include "pipeline/frame.hpp"

namespace semmap::test {

inline bool sameMat(const cv::Mat& a, const cv::Mat& b) {
  if (a.empty() || b.empty()) return a.empty() && b.empty();
  if (a.size() != b.size() || a.type() != b.type()) return false;
  for (int y = 0; y < a.rows; ++y)
    if (std::memcmp(a.ptr(y), b.ptr(y), a.cols * a.elemSize()) != 0) return false;
  return true;
}

inline void expectFramesIdentical(const Frame& a, const Frame& b) {
  EXPECT_EQ(a.stamp_ns, b.stamp_ns);
  EXPECT_EQ(a.id, b.id);
  EXPECT_TRUE(sameMat(a.image_bgr, b.image_bgr)) << "image of " << a.id;
  ASSERT_EQ(a.points_lidar.rows(), b.points_lidar.rows());
  EXPECT_EQ(std::memcmp(a.points_lidar.data(), b.points_lidar.data(), sizeof(float) * static_cast<std::size_t>(a.points_lidar.size())), 0);
  EXPECT_TRUE(a.camera.K == b.camera.K);
  EXPECT_TRUE(a.camera.distortion == b.camera.distortion);
  EXPECT_EQ(a.camera.width, b.camera.width);
  EXPECT_EQ(a.camera.height, b.camera.height);
  EXPECT_TRUE(a.T_camera_lidar.matrix() == b.T_camera_lidar.matrix());
  ASSERT_EQ(a.pose.has_value(), b.pose.has_value());
  if (a.pose) {
    EXPECT_TRUE(a.pose->T_world_lidar.matrix() == b.pose->T_world_lidar.matrix());
    EXPECT_TRUE(a.pose->covariance == b.pose->covariance);
    EXPECT_EQ(a.pose->source, b.pose->source);
    ASSERT_EQ(a.pose->enu_origin.has_value(), b.pose->enu_origin.has_value());
    if (a.pose->enu_origin) {
      EXPECT_EQ(a.pose->enu_origin->lat_deg, b.pose->enu_origin->lat_deg);
      EXPECT_EQ(a.pose->enu_origin->lon_deg, b.pose->enu_origin->lon_deg);
      EXPECT_EQ(a.pose->enu_origin->alt_m, b.pose->enu_origin->alt_m);
    }
  }
  EXPECT_EQ(a.point_labels, b.point_labels);
  EXPECT_TRUE(sameMat(a.pixel_labels, b.pixel_labels)) << "pixel labels of " << a.id;
}

}  // namespace semmap::test

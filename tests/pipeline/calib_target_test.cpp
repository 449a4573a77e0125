#include "pipeline/calib/target.hpp"

#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

#include "pipeline/error.hpp"
#include "tests/common/test_data.hpp"

namespace semmap::calib {
namespace {

TargetSpec parse(const std::string& text) {
  std::istringstream in(text);
  return parseTargetSpec(in, "test.target");
}

TEST(CalibTarget, ShippedTargetFileIsTheBuiltInDefault) {
  std::ifstream in(test::sourceDir() + "/data/targets/posner.target");
  ASSERT_TRUE(in) << "data/targets/posner.target missing";
  EXPECT_EQ(parseTargetSpec(in, "posner.target"), TargetSpec{});
}

TEST(CalibTarget, FormatParsesBackToTheSameSpec) {
  TargetSpec spec;
  spec.background_width_m = 1.4;
  spec.standoff_m = 0.137;
  spec.foreground_offset_x_m = -0.05;
  spec.surround_colour = {12, 200, 13};
  EXPECT_EQ(parse(formatTargetSpec(spec)), spec);
}

TEST(CalibTarget, ColourNamesAndTriples) {
  const TargetSpec s = parse("foreground_colour 1,2,3\nsurround_colour green\n");
  EXPECT_EQ(s.foreground_colour, (Bgr{1, 2, 3}));
  EXPECT_EQ(s.surround_colour, (Bgr{60, 160, 40}));
}

TEST(CalibTarget, BadFilesNameTheLineAndKey) {
  struct Case {
    std::string text, needle;
  };
  const Case cases[] = {
      {"width 1\n", "unknown key 'width'"},
      {"standoff_m 0.2\nstandoff_m 0.3\n", "repeated"},
      {"standoff_m 0.2x\n", "not a finite number"},
      {"standoff_m\n", "expected 'key value'"},
      {"foreground_colour 1,2\n", "colour name"},
      {"foreground_colour 1,2,300\n", "colour name"},
      {"standoff_m -0.1\n", "standoff_m"},
      {"foreground_width_m 1.3\n", "foreground_width_m"},
      {"background_height_m 1.2\n", "square"},
  };
  for (const auto& c : cases) {
    try {
      parse(c.text);
      ADD_FAILURE() << "accepted: " << c.text;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(c.needle), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("test.target"), std::string::npos) << e.what();
    }
  }
}

TEST(CalibTarget, ModelCornersHaveTheTargetsGeometry) {
  TargetSpec spec;
  spec.foreground_offset_x_m = 0.1;
  const TargetCorners c = modelCorners(spec);
  for (int rect = 0; rect < 2; ++rect) {
    const Eigen::Vector2d size = rectangleSize(spec, rect);
    EXPECT_NEAR((c[cornerIndex(rect, 1)] - c[cornerIndex(rect, 0)]).norm(), size.x(), 1e-12);
    EXPECT_NEAR((c[cornerIndex(rect, 3)] - c[cornerIndex(rect, 0)]).norm(), size.y(), 1e-12);
    // top-left is left (x < centre) and up (y > centre)
    EXPECT_LT(c[cornerIndex(rect, 0)].x(), c[cornerIndex(rect, 1)].x());
    EXPECT_GT(c[cornerIndex(rect, 0)].y(), c[cornerIndex(rect, 3)].y());
  }
  for (int k = 0; k < 4; ++k) {
    EXPECT_DOUBLE_EQ(c[cornerIndex(0, k)].z(), 0.0);
    EXPECT_DOUBLE_EQ(c[cornerIndex(1, k)].z(), spec.standoff_m);
  }
  Eigen::Vector3d fg_centre = Eigen::Vector3d::Zero();
  for (int k = 0; k < 4; ++k) fg_centre += 0.25 * c[cornerIndex(1, k)];
  EXPECT_NEAR(fg_centre.x(), 0.1, 1e-12);
}

TEST(CalibTarget, TransformCornersAppliesThePose) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(1, -2, 5);
  const TargetCorners model = modelCorners(TargetSpec{});
  const TargetCorners moved = transformCorners(T, model);
  for (int i = 0; i < kNumCorners; ++i) EXPECT_TRUE(moved[i].isApprox(T * model[i]));
}

}  // namespace
}  // namespace semmap::calib

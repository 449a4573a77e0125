#include "drivers/sim/target.hpp"

#include <gtest/gtest.h>

#include <fstream>

#include "pipeline/calib/extrinsic_error.hpp"
#include "pipeline/calib/target_calibration.hpp"
#include "pipeline/error.hpp"
#include "tests/common/test_data.hpp"

namespace semmap {
namespace {

// A smaller camera and three turns keep these tests to seconds; the algorithms are the same.
const std::string kSmall = "&width=640&height=360&fx=450&revolutions=3";

template <class F>
void expectError(F f, const std::string& needle) {
  try {
    f();
    ADD_FAILURE() << "no error; expected one mentioning '" << needle << "'";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

TEST(SimTarget, UriParsingAndErrors) {
  const SimTargetParams p = SimTargetParams::fromUri("sim:target?seed=7&poses=3&noise_m=0.02&calib=nominal");
  EXPECT_EQ(p.seed, 7u);
  EXPECT_EQ(p.poses, 3);
  EXPECT_DOUBLE_EQ(p.noise_m, 0.02);
  EXPECT_FALSE(p.frame_extrinsic_is_true);
  EXPECT_EQ(SimTargetParams::fromUri("sim:target").poses, SimTargetParams{}.poses);
  expectError([] { SimTargetParams::fromUri("sim:target?sede=1"); }, "sede");
  expectError([] { SimTargetParams::fromUri("sim:target?noise_m=abc"); }, "noise_m");
  expectError([] { SimTargetParams::fromUri("sim:target?poses=0"); }, "poses");
  expectError([] { SimTargetParams::fromUri("sim:target?min_roll_deg=30&max_roll_deg=10"); }, "max_roll_deg");
  expectError([] { SimTargetParams::fromUri("sim:target?target=a&target=b"); }, "target");
  expectError([] { openSimTarget("sim:target?target=/nonexistent/x.target"); }, "/nonexistent/x.target");
  expectError([] { SimTargetParams::fromUri("sim:street?seed=1"); }, "sim:target");
}

TEST(SimTarget, TargetFileFromTheUri) {
  const std::string dir = test::tempDir("sim-target");
  calib::TargetSpec spec;
  spec.standoff_m = 0.3;
  std::ofstream(dir + "/t.target") << calib::formatTargetSpec(spec);
  SimTargetSource source(SimTargetParams::fromUri("sim:target?poses=1&target=" + dir + "/t.target"));
  EXPECT_DOUBLE_EQ(source.target().standoff_m, 0.3);
}

TEST(SimTarget, DeterministicAndConsistentWithItsTruth) {
  const std::string uri = "sim:target?seed=5&poses=2" + kSmall;
  const auto a = openSource(uri), b = openSource(uri);
  ASSERT_EQ(a->size(), 2u);
  const Frame fa = a->frame(1), fb = b->frame(1);
  ASSERT_EQ(fa.points_lidar.rows(), fb.points_lidar.rows());
  EXPECT_TRUE(fa.points_lidar == fb.points_lidar);
  EXPECT_EQ(cv::norm(fa.image_bgr, fb.image_bgr, cv::NORM_INF), 0.0);

  const auto& sim = dynamic_cast<const SimTargetSource&>(*a);
  ASSERT_TRUE(a->info().true_T_camera_lidar);
  EXPECT_TRUE(fa.T_camera_lidar.isApprox(*a->info().true_T_camera_lidar));
  // Every corner of the true target lies in the image, and the scan samples the background board.
  const auto corners = calib::transformCorners(sim.trueTLidarTarget(1), calib::modelCorners(sim.target()));
  for (const auto& c : corners) EXPECT_TRUE(fa.camera.inFrustum(fa.T_camera_lidar * c));
  const Eigen::Vector3d n = sim.trueTLidarTarget(1).linear().col(2), o = sim.trueTLidarTarget(1).translation();
  int on_board = 0;
  for (Eigen::Index i = 0; i < fa.points_lidar.rows(); ++i) {
    const Eigen::Vector3d p = fa.points_lidar.row(i).head<3>().cast<double>();
    const Eigen::Vector3d q = sim.trueTLidarTarget(1).inverse() * p;
    if (std::abs(n.dot(p - o)) < 0.05 && std::abs(q.x()) < 0.5 && std::abs(q.y()) < 0.4) ++on_board;
  }
  EXPECT_GT(on_board, 500);
  // The truth is offset from the nominal mounting, and calib=nominal hands out the nominal one.
  EXPECT_GT(calib::rotationErrorDeg(*a->info().true_T_camera_lidar, SimTargetSource::nominalTCameraLidar()), 0.1);
  const auto nominal = openSource("sim:target?seed=5&poses=1&calib=nominal" + kSmall);
  EXPECT_TRUE(nominal->frame(0).T_camera_lidar.isApprox(SimTargetSource::nominalTCameraLidar()));
}

struct SweepCase {
  double noise_m;
  int seed;
};

class SimTargetCalibration : public ::testing::TestWithParam<SweepCase> {};

TEST_P(SimTargetCalibration, RecoversTheKnownExtrinsic) {
  const auto source = openSource("sim:target?poses=4&seed=" + std::to_string(GetParam().seed) +
                                 "&noise_m=" + std::to_string(GetParam().noise_m) + kSmall);
  std::vector<Frame> frames;
  for (std::size_t i = 0; i < source->size(); ++i) frames.push_back(source->frame(i));
  const calib::TargetCalibrationResult r = calib::calibrateWithTarget(frames, calib::TargetSpec{});
  ASSERT_TRUE(r.ok) << r.failure;
  EXPECT_EQ(r.poses_used, 4);
  const Eigen::Isometry3d& truth = *source->info().true_T_camera_lidar;
  const double rot = calib::rotationErrorDeg(r.fit.T_camera_lidar, truth);
  const double trans = calib::translationErrorM(r.fit.T_camera_lidar, truth);
  RecordProperty("rotation_error_deg", std::to_string(rot));
  RecordProperty("translation_error_m", std::to_string(trans));
  EXPECT_LT(rot, 0.2);
  EXPECT_LT(trans, 0.01);
  EXPECT_LT(r.fit.rms_reprojection_px, 1.0);
}

INSTANTIATE_TEST_SUITE_P(NoiseAndPoses, SimTargetCalibration,
                         ::testing::Values(SweepCase{0.005, 31}, SweepCase{0.01, 32}, SweepCase{0.01, 33},
                                           SweepCase{0.02, 34}, SweepCase{0.02, 35}));

TEST(SimTarget, NoVisibleTargetIsAClearError) {
  const auto source = openSource("sim:target?poses=1&visible=0" + kSmall);
  const calib::TargetCalibrationResult r = calib::calibrateWithTarget({source->frame(0)}, calib::TargetSpec{});
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.failure.find("target was not found"), std::string::npos) << r.failure;
  EXPECT_NE(r.failure.find("laser:"), std::string::npos) << r.failure;
  EXPECT_NE(r.failure.find("image:"), std::string::npos) << r.failure;
}

TEST(SimTarget, EdgeOnTargetIsAClearError) {
  const auto source = openSource("sim:target?poses=1&yaw_deg=85" + kSmall);
  const calib::PoseObservation o = calib::observeTarget(source->frame(0), calib::TargetSpec{});
  EXPECT_FALSE(o.ok);
  EXPECT_NE(o.failure.find("laser:"), std::string::npos) << o.failure;
  EXPECT_NE(o.failure.find("image:"), std::string::npos) << o.failure;
}

}  // namespace
}  // namespace semmap

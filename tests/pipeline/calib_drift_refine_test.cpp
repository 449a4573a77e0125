#include "pipeline/calib/drift_refine.hpp"

#include <gtest/gtest.h>

#include <opencv2/core.hpp>

#include "drivers/source.hpp"
#include "pipeline/calib/extrinsic_error.hpp"
#include "tests/common/test_data.hpp"

namespace semmap::calib {
namespace {

// Real frames come through the drivers' openSource, as the CLI opens them.
std::vector<Frame> openFrames(const std::string& path) {
  const auto source = openSource(path);
  std::vector<Frame> frames;
  for (std::size_t i = 0; i < source->size(); ++i) frames.push_back(source->frame(i));
  return frames;
}

struct Outcome {
  double start_rot, start_trans, final_rot, final_trans, start_score, final_score;
};

/// Perturbs every frame's own extrinsic on the lidar side, refines, and measures against them.
Outcome refineFromPerturbed(const std::vector<Frame>& frames, const Eigen::Vector3d& rpy, const Eigen::Vector3d& xyz,
                            const DriftRefineOptions& options = {}) {
  std::vector<Eigen::Isometry3d> start;
  for (const auto& f : frames) start.push_back(perturbExtrinsic(f.T_camera_lidar, rpy, xyz));
  const DriftRefineResult r = refineExtrinsic(frames, start, options);
  Outcome o{};
  for (std::size_t i = 0; i < frames.size(); ++i) {
    o.start_rot = std::max(o.start_rot, rotationErrorDeg(start[i], frames[i].T_camera_lidar));
    o.start_trans = std::max(o.start_trans, translationErrorM(start[i], frames[i].T_camera_lidar));
    o.final_rot = std::max(o.final_rot, rotationErrorDeg(r.correction * start[i], frames[i].T_camera_lidar));
    o.final_trans = std::max(o.final_trans, translationErrorM(r.correction * start[i], frames[i].T_camera_lidar));
  }
  o.start_score = r.initial_score;
  o.final_score = r.final_score;
  return o;
}

/// The official calibration against rotations about each lidar axis and shifts along each, of
/// 2° / 10 cm and of 0.5° / 5 cm (the sizes `semmap calibrate --check` compares against).
void expectOfficialBeatsPerturbations(const std::vector<Frame>& frames) {
  std::vector<Eigen::Isometry3d> official;
  for (const auto& f : frames) official.push_back(f.T_camera_lidar);
  const PreparedFrames prepared = prepareEdgeFrames(frames, official, DriftRefineOptions::sharpScoring());
  const double best = correctedScore(prepared, Eigen::Isometry3d::Identity());
  for (const auto& [rot_deg, trans_m] : {std::pair{2.0, 0.1}, std::pair{0.5, 0.05}})
    for (int axis = 0; axis < 6; ++axis)
      for (double sign : {-1.0, 1.0}) {
        Eigen::Vector3d r = Eigen::Vector3d::Zero(), t = Eigen::Vector3d::Zero();
        if (axis < 3) r[axis] = rot_deg * sign;
        else t[axis - 3] = trans_m * sign;
        double sum = 0.0;
        for (std::size_t i = 0; i < prepared.frames.size(); ++i)
          sum += edgeScore(prepared.frames[i], perturbExtrinsic(prepared.T_reference[i], r, t));
        EXPECT_GT(best, sum / prepared.frames.size()) << "axis " << axis << " by " << sign * (axis < 3 ? rot_deg : trans_m);
      }
}

/// Three frames of one still scene — a post before a wall — taken while driving forward at
/// 10 m/s: only their sweep motion differs from a parked car's.
std::vector<Frame> drivingPastAPost() {
  CameraModel camera;
  camera.K << 400, 0, 319.5, 0, 400, 119.5, 0, 0, 1;
  camera.width = 640;
  camera.height = 240;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() << 0, -1, 0, 0, 0, -1, 1, 0, 0;
  std::vector<float> pts;
  for (int l = 0; l < 8; ++l) {
    const double el = (2.0 - 0.5 * l) * M_PI / 180;
    for (double az = -0.6; az < 0.6; az += 0.003) {
      const Eigen::Vector3d d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
      double r = 20.0 / d.x();                             // the wall
      if (std::abs(8.0 * d.y() / d.x()) < 0.5) r = 8.0 / d.x();  // the post
      const Eigen::Vector3d p = r * d;
      pts.insert(pts.end(), {float(p.x()), float(p.y()), float(p.z()), 0.5f});
    }
  }
  std::vector<Frame> frames(3);
  for (int i = 0; i < 3; ++i) {
    Frame& f = frames[static_cast<std::size_t>(i)];
    f.camera = camera;
    f.T_camera_lidar = T;
    f.image_bgr = cv::Mat(camera.height, camera.width, CV_8UC3, cv::Scalar(128, 128, 128));
    f.points_lidar = PointMatrix(static_cast<Eigen::Index>(pts.size() / 4), 4);
    std::copy(pts.begin(), pts.end(), f.points_lidar.data());
    f.stamp_ns = 100'000'000LL * i;
    Pose pose;
    pose.T_world_lidar.translation() = Eigen::Vector3d(1.0 * i, 0, 0);
    f.pose = pose;
  }
  return frames;
}

TEST(CalibDriftRefine, PreparedFramesAreDeskewedFromTheirPoses) {
  const auto frames = drivingPastAPost();
  const std::vector<Eigen::Isometry3d> T(frames.size(), frames[0].T_camera_lidar);
  EdgeAlignmentOptions skewed = DriftRefineOptions::sharpScoring();
  skewed.deskew = EdgeAlignmentOptions::Deskew::kOff;
  const PreparedFrames as_scanned = prepareEdgeFrames(frames, T, skewed);
  const PreparedFrames deskewed = prepareEdgeFrames(frames, T, DriftRefineOptions::sharpScoring());
  ASSERT_EQ(deskewed.frames.size(), 3u);
  const auto& a = as_scanned.frames[1].points;
  const auto& b = deskewed.frames[1].points;
  ASSERT_EQ(a.size(), b.size());
  ASSERT_GT(a.size(), 10u);
  for (std::size_t k = 0; k < a.size(); ++k) {
    // A return at azimuth φ was measured φ / ω before the image (the lidar spins clockwise).
    const double t_s = -std::atan2(a[k].y(), a[k].x()) / (2.0 * M_PI) * 0.1;
    EXPECT_NEAR(b[k].x() - a[k].x(), 10.0 * t_s, 1e-4);
    EXPECT_NEAR(b[k].y(), a[k].y(), 1e-5);
  }
}

TEST(CalibDriftRefine, KittiRawRecoversThePerturbedExtrinsic) {
  SEMMAP_SHARED_OR_SKIP(root, "kitti-raw/2011_09_26/2011_09_26_drive_0052_sync");
  const auto frames = openFrames(root);
  expectOfficialBeatsPerturbations(frames);
  const Outcome o = refineFromPerturbed(frames, {1.2, -1.5, 1.0}, {0.06, -0.07, 0.05});
  RecordProperty("final_rotation_error_deg", std::to_string(o.final_rot));
  RecordProperty("final_translation_error_m", std::to_string(o.final_trans));
  EXPECT_GT(o.start_rot, 2.0);
  EXPECT_GT(o.start_trans, 0.1);
  EXPECT_LT(o.final_rot, 0.5);
  EXPECT_LT(o.final_trans, 0.03);
  EXPECT_GT(o.final_score, o.start_score);
}

// From this start the local search stops in a lower maximum 3.1 cm off; the hops leave it.
TEST(CalibDriftRefine, HopsLeaveALowerLocalMaximumOnKittiRaw) {
  SEMMAP_SHARED_OR_SKIP(root, "kitti-raw/2011_09_26/2011_09_26_drive_0052_sync");
  const auto frames = openFrames(root);
  DriftRefineOptions no_hops;
  no_hops.hop_rounds = 0;
  const Outcome stuck = refineFromPerturbed(frames, {1.0, 1.0, 1.0}, {0.05, 0.05, 0.05}, no_hops);
  const Outcome hopped = refineFromPerturbed(frames, {1.0, 1.0, 1.0}, {0.05, 0.05, 0.05});
  RecordProperty("without_hops_translation_error_m", std::to_string(stuck.final_trans));
  RecordProperty("with_hops_translation_error_m", std::to_string(hopped.final_trans));
  EXPECT_GT(hopped.final_score, stuck.final_score);
  EXPECT_LT(hopped.final_trans, 0.03);
  EXPECT_LT(hopped.final_rot, 0.5);
}

TEST(CalibDriftRefine, KittiObjectRecoversThePerturbedRotation) {
  SEMMAP_SHARED_OR_SKIP(root, "kitti-object/object/training");
  const auto frames = openFrames(root);
  expectOfficialBeatsPerturbations(frames);
  const Outcome o = refineFromPerturbed(frames, {-1.0, -1.0, -1.0}, {-0.05, -0.05, -0.05});
  RecordProperty("final_rotation_error_deg", std::to_string(o.final_rot));
  RecordProperty("final_translation_error_m", std::to_string(o.final_trans));
  EXPECT_GT(o.start_rot, 1.5);
  EXPECT_LT(o.final_rot, 0.5);
  EXPECT_LT(o.final_trans, o.start_trans);
  EXPECT_GT(o.final_score, o.start_score);
}

TEST(CalibDriftRefine, OptionsValidation) {
  DriftRefineOptions o;
  std::string why;
  EXPECT_TRUE(o.isValid(&why)) << why;
  o.stages[0].max_moves = 0;
  EXPECT_FALSE(o.isValid(&why));
  EXPECT_NE(why.find("stages"), std::string::npos);
  o = {};
  o.hop_translations_m = {0.02, -0.01};
  EXPECT_FALSE(o.isValid(&why));
  EXPECT_NE(why.find("hop_translations_m"), std::string::npos);
  o = {};
  o.hop_rounds = -1;
  EXPECT_FALSE(o.isValid(&why));
}

}  // namespace
}  // namespace semmap::calib

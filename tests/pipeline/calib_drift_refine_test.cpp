#include "pipeline/calib/drift_refine.hpp"

#include <gtest/gtest.h>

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
Outcome refineFromPerturbed(const std::vector<Frame>& frames, const Eigen::Vector3d& rpy, const Eigen::Vector3d& xyz) {
  std::vector<Eigen::Isometry3d> start;
  for (const auto& f : frames) start.push_back(perturbExtrinsic(f.T_camera_lidar, rpy, xyz));
  const DriftRefineResult r = refineExtrinsic(frames, start, DriftRefineOptions{});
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

/// The official calibration against rotations of 2° about each axis and shifts of 10 cm across
/// the line of sight (the shift along it is the weak axis of edge alignment, see
/// docs/calibration.md).
void expectOfficialBeatsPerturbations(const std::vector<Frame>& frames) {
  std::vector<Eigen::Isometry3d> official;
  for (const auto& f : frames) official.push_back(f.T_camera_lidar);
  const PreparedFrames prepared = prepareEdgeFrames(frames, official, DriftRefineOptions::sharpScoring());
  const double best = correctedScore(prepared, Eigen::Isometry3d::Identity());
  for (int axis = 0; axis < 6; ++axis) {
    if (axis == 3) continue;  // lidar x ≈ the camera's optical axis
    for (double sign : {-1.0, 1.0}) {
      Eigen::Vector3d r = Eigen::Vector3d::Zero(), t = Eigen::Vector3d::Zero();
      if (axis < 3) r[axis] = 2.0 * sign;
      else t[axis - 3] = 0.1 * sign;
      double sum = 0.0;
      for (std::size_t i = 0; i < prepared.frames.size(); ++i)
        sum += edgeScore(prepared.frames[i], perturbExtrinsic(prepared.T_reference[i], r, t));
      EXPECT_GT(best, sum / prepared.frames.size()) << "axis " << axis << " sign " << sign;
    }
  }
}

TEST(CalibDriftRefine, KittiRawRecoversThePerturbedRotation) {
  SEMMAP_SHARED_OR_SKIP(root, "kitti-raw/2011_09_26/2011_09_26_drive_0052_sync");
  const auto frames = openFrames(root);
  expectOfficialBeatsPerturbations(frames);
  const Outcome o = refineFromPerturbed(frames, {1.2, -1.5, 1.0}, {0.06, -0.07, 0.05});
  RecordProperty("final_rotation_error_deg", std::to_string(o.final_rot));
  RecordProperty("final_translation_error_m", std::to_string(o.final_trans));
  EXPECT_GT(o.start_rot, 2.0);
  EXPECT_LT(o.final_rot, 0.5);
  EXPECT_LT(o.final_trans, o.start_trans);
  EXPECT_GT(o.final_score, o.start_score);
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
}

}  // namespace
}  // namespace semmap::calib

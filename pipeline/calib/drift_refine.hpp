#pragma once
// Targetless refinement of the extrinsic from ordinary street frames: maximise the
// edge-alignment score (edge_alignment.hpp) over several frames, after Levinson & Thrun (RSS
// 2013), who search a grid of small moves.
//
// The sharp score that locates the optimum precisely (full resolution, narrow spread, local edge
// density removed) has a narrow basin in pan and tilt: textured street scenes (foliage) leave
// little gradient half a degree away, while broader, blurrier scores are pulled towards edge-dense
// regions. So the search is in two parts, with the sharp score throughout:
//   1. exhaustive grid scans of blocks of parameters around the current estimate, alternating
//      rotation (tilt and pan finely — they shift the whole image — roll coarsely) and translation,
//      each block with a smaller range and step than the last;
//   2. a coarse-to-fine local search over all six degrees of freedom: at each level every
//      combination of {−step, 0, +step} (3⁶ − 1 = 728 neighbours) is scored, the search moves to
//      the best until none improves, then the steps shrink.
// The search moves the camera: T = exp(δ) · T_start, δ = (rotation vector, translation) in the
// camera frame (x right, y down, z forward), so rotation steps turn the image about its optical
// centre.
#include <Eigen/Geometry>
#include <array>
#include <optional>
#include <string>
#include <vector>

#include "pipeline/calib/edge_alignment.hpp"
#include "pipeline/calib/sweep_motion.hpp"
#include "pipeline/frame.hpp"

namespace semmap::calib {

/// A grid over some of the six parameters (rotation about camera x, y, z [deg], translation
/// along camera x, y, z [m]): each is scanned over ±range in steps of `step`; range 0 = fixed.
struct ScanBlock {
  std::array<double, 6> range{};
  std::array<double, 6> step{};
};

struct DriftStage {
  double rotation_step_deg = 0.25;
  double translation_step_m = 0.02;
  /// Moves allowed at this level before it gives up improving.
  int max_moves = 12;
};

struct DriftRefineOptions {
  /// Score used throughout (full resolution, γ = 0.9, local density removed).
  EdgeAlignmentOptions scoring = sharpScoring();
  /// Part 1, in order (the default covers starts up to ~3° and ~12 cm off): tilt / pan ±3° by
  /// 0.1° with roll ±3° by 1°; tilt with vertical offset, and pan with lateral offset, ±1.5° by
  /// 0.1° × ±12 cm by 1 cm; translation ±12 cm by 2 cm; tilt / pan ±0.6° by 0.05° with roll ±1°
  /// by 0.25°; translation ±3 cm by 1 cm.
  std::vector<ScanBlock> scans = defaultScans();
  /// Part 2, coarse to fine: 0.25° / 2 cm, 0.1° / 1 cm, 0.05° / 5 mm.
  std::vector<DriftStage> stages = {{0.25, 0.02, 12}, {0.1, 0.01, 12}, {0.05, 0.005, 12}};
  /// Part 3, hops out of local optima: the score has several close maxima along the
  /// translation axes (an edge offset by one image texture period, a pixel, trades against
  /// centimetres of shift), and the local search stops at the first. From the result, each
  /// translation axis is shifted by ± each of these, a search at `hop_stage` runs from there, and
  /// the best-scoring hop (if it beats the result) is refined by the last stage; again, up to
  /// hop_rounds times, while a hop improves the score. Empty = no hops.
  std::vector<double> hop_translations_m = {0.02, 0.04};
  DriftStage hop_stage = {0.1, 0.01, 12};
  int hop_rounds = 2;

  static EdgeAlignmentOptions sharpScoring();
  static std::vector<ScanBlock> defaultScans();
  bool isValid(std::string* why = nullptr) const;
};

struct DriftRefineResult {
  /// The correction found, applied on the camera side: T_refined = correction · T_start (for
  /// every frame's own start). The identity when nothing improved.
  Eigen::Isometry3d correction = Eigen::Isometry3d::Identity();
  /// correction · T_start of the first frame (all frames, for one rig).
  Eigen::Isometry3d T_camera_lidar = Eigen::Isometry3d::Identity();
  double initial_score = 0.0;  // at the start, with the last stage's scoring
  double final_score = 0.0;
  int evaluations = 0;         // score evaluations (each over all frames)
  int moves = 0;
  std::vector<Eigen::Isometry3d> stage_corrections;  // after each scan block, then each level, then each hop
  int hops = 0;                                      // hops that improved the score
};

/// Refines the extrinsic of frames taken with one rig. `T_start` holds one start per frame —
/// usually all equal; datasets whose frames carry their own calibrations (KITTI object) keep
/// them, and one common correction is sought. Frames without an image or scan are skipped.
/// Scans are de-skewed with `motion` when given (one entry per frame, e.g. a SweepPlan's `used`
/// that the caller also reports), else as planDeskew(frames, options.scoring).used.
/// Preconditions: T_start.size() == frames.size(); at least one usable frame.
DriftRefineResult refineExtrinsic(const std::vector<Frame>& frames, const std::vector<Eigen::Isometry3d>& T_start,
                                  const DriftRefineOptions& options = {},
                                  const std::vector<std::optional<SweepMotion>>& motion = {});

/// The same with one start for every frame.
DriftRefineResult refineExtrinsic(const std::vector<Frame>& frames, const Eigen::Isometry3d& T_start,
                                  const DriftRefineOptions& options = {});

/// What de-skewing does with each frame of a drive, and why (EdgeAlignmentOptions::deskew).
struct SweepPlan {
  std::vector<std::optional<SweepMotion>> from_poses;         // sweepMotions
  std::vector<std::optional<SweepMotionEstimate>> from_scan;  // estimateSweepMotion, when asked for
  std::vector<std::optional<SweepMotion>> used;               // what prepareEdgeFrames applies
  /// Whether the scans are motion-compensated already, when frames with poses at >= 1 m/s also
  /// show their seam: true when most of them show less than a third of the poses' speed.
  std::optional<bool> motion_compensated;
};

/// Plans the de-skew of `frames` under scoring.deskew. The scans' seams are examined for kScan
/// and kAuto, and for any mode when `examine_scans` (diagnostics: a drift check reports them).
SweepPlan planDeskew(const std::vector<Frame>& frames, const EdgeAlignmentOptions& scoring, bool examine_scans = false);

/// Frames prepared for scoring, each with its own reference extrinsic; frames without an image
/// or scan are skipped (their entries are left out of both outputs). Scans are de-skewed with
/// `motion` when given, else as planDeskew(frames, scoring).used.
struct PreparedFrames {
  std::vector<EdgeFrame> frames;
  std::vector<Eigen::Isometry3d> T_reference;
};
PreparedFrames prepareEdgeFrames(const std::vector<Frame>& frames, const std::vector<Eigen::Isometry3d>& T_reference,
                                 const EdgeAlignmentOptions& scoring, const std::vector<std::optional<SweepMotion>>& motion = {});

/// The lidar's velocity at each frame from its neighbours' poses (central differences), where
/// poses and stamps allow; nullopt elsewhere.
std::vector<std::optional<SweepMotion>> sweepMotions(const std::vector<Frame>& frames, double max_gap_s, double period_s);

/// Mean score of the prepared frames under correction · T_reference_i.
double correctedScore(const PreparedFrames& prepared, const Eigen::Isometry3d& correction);

}  // namespace semmap::calib

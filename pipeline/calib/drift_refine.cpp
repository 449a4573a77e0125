#include "pipeline/calib/drift_refine.hpp"

#include <array>
#include <cassert>
#include <cmath>

#include "pipeline/calib/rigid_fit.hpp"

namespace semmap::calib {
namespace {

constexpr double kDegToRad = M_PI / 180.0;

/// exp(δ) · T with δ in the camera frame (T's target frame).
Eigen::Isometry3d moveCamera(const Eigen::Isometry3d& T, const Eigen::Matrix<double, 6, 1>& delta) {
  return applyIncrement(T.inverse(), -delta).inverse();
}

/// All 3⁶ − 1 sign combinations, as offsets in {−1, 0, 1}⁶.
std::vector<std::array<int, 6>> neighbourhood() {
  std::vector<std::array<int, 6>> out;
  for (int code = 0; code < 729; ++code) {
    std::array<int, 6> d{};
    int c = code;
    bool zero = true;
    for (int k = 0; k < 6; ++k) {
      d[k] = c % 3 - 1;
      c /= 3;
      zero = zero && d[k] == 0;
    }
    if (!zero) out.push_back(d);
  }
  return out;
}

}  // namespace

EdgeAlignmentOptions DriftRefineOptions::sharpScoring() {
  EdgeAlignmentOptions o;
  o.image_scale = 1.0;
  o.idt_gamma = 0.9;
  o.density_sigma_px = 10.0;
  o.max_edge_points = 8000;
  return o;
}

std::vector<ScanBlock> DriftRefineOptions::defaultScans() {
  ScanBlock rotation_wide;
  rotation_wide.range = {3.0, 3.0, 3.0, 0, 0, 0};
  rotation_wide.step = {0.1, 0.1, 1.0, 0, 0, 0};
  // Tilt and vertical offset (pan and lateral offset) shift the image alike for far points and
  // differently for near ones: scanned jointly, or a translation error hides behind a rotation.
  ScanBlock tilt_vertical;
  tilt_vertical.range = {1.5, 0, 0, 0, 0.12, 0};
  tilt_vertical.step = {0.1, 0, 0, 0, 0.01, 0};
  ScanBlock pan_lateral;
  pan_lateral.range = {0, 1.5, 0, 0.12, 0, 0};
  pan_lateral.step = {0, 0.1, 0, 0.01, 0, 0};
  ScanBlock translation_wide;
  translation_wide.range = {0, 0, 0, 0.12, 0.12, 0.12};
  translation_wide.step = {0, 0, 0, 0.02, 0.02, 0.02};
  ScanBlock rotation_narrow;
  rotation_narrow.range = {0.6, 0.6, 1.0, 0, 0, 0};
  rotation_narrow.step = {0.05, 0.05, 0.25, 0, 0, 0};
  ScanBlock translation_narrow;
  translation_narrow.range = {0, 0, 0, 0.03, 0.03, 0.03};
  translation_narrow.step = {0, 0, 0, 0.01, 0.01, 0.01};
  return {rotation_wide, tilt_vertical, pan_lateral, translation_wide, rotation_narrow, translation_narrow};
}

bool DriftRefineOptions::isValid(std::string* why) const {
  auto fail = [&](const char* m) {
    if (why) *why = m;
    return false;
  };
  for (const auto& b : scans)
    for (int k = 0; k < 6; ++k)
      if (!(b.range[k] >= 0.0) || (b.range[k] > 0.0 && !(b.step[k] > 0.0)))
        return fail("scans: ranges must be >= 0 and steps > 0 where a range is set");
  for (const auto& s : stages)
    if (!(s.rotation_step_deg > 0.0) || !(s.translation_step_m > 0.0) || s.max_moves < 1)
      return fail("stages: steps must be > 0 and max_moves >= 1");
  for (const double h : hop_translations_m)
    if (!(h > 0.0)) return fail("hop_translations_m must be > 0");
  if (!(hop_stage.rotation_step_deg > 0.0) || !(hop_stage.translation_step_m > 0.0) || hop_stage.max_moves < 1 ||
      hop_rounds < 0)
    return fail("hop_stage: steps must be > 0 and max_moves >= 1; hop_rounds >= 0");
  return scoring.isValid(why);
}

std::vector<std::optional<SweepMotion>> sweepMotions(const std::vector<Frame>& frames, double max_gap_s, double period_s) {
  std::vector<std::optional<SweepMotion>> out(frames.size());
  auto usable = [&](std::size_t i) { return i < frames.size() && frames[i].pose.has_value(); };
  for (std::size_t i = 0; i < frames.size(); ++i) {
    if (!usable(i)) continue;
    const std::size_t a = (i > 0 && usable(i - 1)) ? i - 1 : i;
    const std::size_t b = usable(i + 1) ? i + 1 : i;
    if (a == b) continue;
    const double dt = 1e-9 * static_cast<double>(frames[b].stamp_ns - frames[a].stamp_ns);
    if (!(dt > 0.0) || dt > 2.0 * max_gap_s) continue;
    const Eigen::Vector3d v_world =
        (frames[b].pose->T_world_lidar.translation() - frames[a].pose->T_world_lidar.translation()) / dt;
    SweepMotion m;
    m.velocity_lidar_mps = frames[i].pose->T_world_lidar.linear().transpose() * v_world;
    m.period_s = period_s;
    out[i] = m;
  }
  return out;
}

SweepPlan planDeskew(const std::vector<Frame>& frames, const EdgeAlignmentOptions& scoring, bool examine_scans) {
  using Deskew = EdgeAlignmentOptions::Deskew;
  SweepPlan plan;
  const std::size_t n = frames.size();
  plan.from_poses = sweepMotions(frames, scoring.max_pose_gap_s, scoring.sweep_period_s);
  plan.from_scan.resize(n);
  plan.used.resize(n);
  if (examine_scans || scoring.deskew == Deskew::kScan || scoring.deskew == Deskew::kAuto) {
    SweepMotionOptions seam;
    seam.period_s = scoring.sweep_period_s;
    for (std::size_t i = 0; i < n; ++i)
      if (frames[i].hasScan()) plan.from_scan[i] = estimateSweepMotion(frames[i].points_lidar, seam);
  }
  int moving = 0, still = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (!plan.from_poses[i] || !plan.from_scan[i]) continue;
    const double pose_speed = plan.from_poses[i]->velocity_lidar_mps.norm();
    if (pose_speed < 1.0) continue;
    (plan.from_scan[i]->motion.velocity_lidar_mps.norm() < pose_speed / 3.0 ? still : moving) += 1;
  }
  if (still + moving > 0) plan.motion_compensated = still > moving;
  for (std::size_t i = 0; i < n; ++i) {
    const auto scan = plan.from_scan[i] ? std::optional<SweepMotion>(plan.from_scan[i]->motion) : std::nullopt;
    switch (scoring.deskew) {
      case Deskew::kOff: break;
      case Deskew::kPoses: plan.used[i] = plan.from_poses[i]; break;
      case Deskew::kScan: plan.used[i] = scan; break;
      case Deskew::kAuto:
        if (plan.motion_compensated.value_or(false)) break;
        plan.used[i] = scan ? scan : plan.from_poses[i];
        break;
    }
  }
  return plan;
}

PreparedFrames prepareEdgeFrames(const std::vector<Frame>& frames, const std::vector<Eigen::Isometry3d>& T_reference,
                                 const EdgeAlignmentOptions& scoring, const std::vector<std::optional<SweepMotion>>& motion) {
  assert(frames.size() == T_reference.size());
  PreparedFrames out;
  const auto& sweeps = !motion.empty() ? motion : planDeskew(frames, scoring).used;
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const Frame& f = frames[i];
    if (!f.hasImage() || !f.hasScan() || !f.camera.isValid()) continue;
    out.frames.push_back(prepareEdgeFrame(f, T_reference[i], scoring, i < sweeps.size() ? sweeps[i] : std::nullopt));
    out.T_reference.push_back(T_reference[i]);
  }
  return out;
}

double correctedScore(const PreparedFrames& prepared, const Eigen::Isometry3d& correction) {
  double sum = 0.0;
  int n = 0;
  for (std::size_t i = 0; i < prepared.frames.size(); ++i) {
    const double s = edgeScore(prepared.frames[i], correction * prepared.T_reference[i]);
    if (std::isfinite(s)) sum += s, ++n;
  }
  return n == 0 ? -1.0 : sum / n;
}

namespace {

/// Part 1, one block: the best grid point around C (exhaustive over the block's parameters).
Eigen::Isometry3d scanBlock(const PreparedFrames& prepared, const Eigen::Isometry3d& C, const ScanBlock& block,
                            int* evaluations) {
  std::array<int, 6> n{};
  std::array<double, 6> unit{};
  for (int k = 0; k < 6; ++k) {
    n[k] = block.range[k] > 0.0 ? static_cast<int>(std::floor(block.range[k] / block.step[k] + 1e-9)) : 0;
    unit[k] = block.step[k] * (k < 3 ? kDegToRad : 1.0);
  }
  Eigen::Isometry3d best_C = C;
  double best = correctedScore(prepared, C);
  ++*evaluations;
  std::array<int, 6> i{};
  for (int k = 0; k < 6; ++k) i[k] = -n[k];
  while (true) {
    Eigen::Matrix<double, 6, 1> delta;
    for (int k = 0; k < 6; ++k) delta[k] = i[k] * unit[k];
    if (!delta.isZero()) {
      const Eigen::Isometry3d candidate = moveCamera(C, delta);
      const double score = correctedScore(prepared, candidate);
      ++*evaluations;
      if (score > best) best = score, best_C = candidate;
    }
    int k = 0;  // odometer increment over the six indices
    while (k < 6 && ++i[k] > n[k]) i[k] = -n[k], ++k;
    if (k == 6) break;
  }
  return best_C;
}

/// Part 2, one level: moves to the best of the 728 neighbours until none improves.
Eigen::Isometry3d localSearch(const PreparedFrames& prepared, Eigen::Isometry3d C, const DriftStage& stage,
                              double* best_score, int* evaluations, int* moves) {
  static const auto offsets = neighbourhood();
  double best = correctedScore(prepared, C);
  ++*evaluations;
  const double rs = stage.rotation_step_deg * kDegToRad, ts = stage.translation_step_m;
  for (int move = 0; move < stage.max_moves; ++move) {
    Eigen::Isometry3d best_C = C;
    for (const auto& d : offsets) {
      Eigen::Matrix<double, 6, 1> delta;
      delta << d[0] * rs, d[1] * rs, d[2] * rs, d[3] * ts, d[4] * ts, d[5] * ts;
      const Eigen::Isometry3d candidate = moveCamera(C, delta);
      const double score = correctedScore(prepared, candidate);
      ++*evaluations;
      if (score > best) best = score, best_C = candidate;
    }
    if (best_C.isApprox(C)) break;
    C = best_C;
    ++*moves;
  }
  *best_score = best;
  return C;
}

/// Part 3, one round: the best of the hops from C (translation axes × ± hop sizes, each refined
/// at the hop stage), refined by the last stage; adopted only if it scores above C.
bool hop(const PreparedFrames& prepared, const DriftRefineOptions& o, Eigen::Isometry3d* C, DriftRefineResult* r) {
  Eigen::Isometry3d best_C = *C;
  double best = r->final_score;
  for (int axis = 3; axis < 6; ++axis)
    for (const double size : o.hop_translations_m)
      for (const double sign : {-1.0, 1.0}) {
        Eigen::Matrix<double, 6, 1> delta = Eigen::Matrix<double, 6, 1>::Zero();
        delta[axis] = sign * size;
        double score = 0.0;
        const Eigen::Isometry3d found = localSearch(prepared, moveCamera(*C, delta), o.hop_stage, &score, &r->evaluations, &r->moves);
        if (score > best) best = score, best_C = found;
      }
  if (!(best > r->final_score)) return false;
  double refined = best;
  if (!o.stages.empty()) best_C = localSearch(prepared, best_C, o.stages.back(), &refined, &r->evaluations, &r->moves);
  *C = best_C;
  r->final_score = refined;
  ++r->hops;
  return true;
}

}  // namespace

DriftRefineResult refineExtrinsic(const std::vector<Frame>& frames, const std::vector<Eigen::Isometry3d>& T_start,
                                  const DriftRefineOptions& options,
                                  const std::vector<std::optional<SweepMotion>>& given_motion) {
  assert(options.isValid());
  assert(frames.size() == T_start.size());
  DriftRefineResult result;
  const auto motion = !given_motion.empty() ? given_motion : planDeskew(frames, options.scoring).used;
  const PreparedFrames at_start = prepareEdgeFrames(frames, T_start, options.scoring, motion);
  assert(!at_start.frames.empty());
  result.initial_score = correctedScore(at_start, Eigen::Isometry3d::Identity());
  for (const ScanBlock& block : options.scans) {
    result.correction = scanBlock(at_start, result.correction, block, &result.evaluations);
    result.stage_corrections.push_back(result.correction);
  }
  // Depth edges are selected again around the scanned estimate, so none are lost at the border.
  std::vector<Eigen::Isometry3d> current;
  for (const auto& T : T_start) current.push_back(result.correction * T);
  const PreparedFrames prepared = prepareEdgeFrames(frames, current, options.scoring, motion);
  Eigen::Isometry3d C = Eigen::Isometry3d::Identity();
  result.final_score = correctedScore(prepared, C);
  for (const DriftStage& stage : options.stages) {
    C = localSearch(prepared, C, stage, &result.final_score, &result.evaluations, &result.moves);
    result.stage_corrections.push_back(C * result.correction);
  }
  for (int round = 0; round < options.hop_rounds && !options.hop_translations_m.empty(); ++round) {
    if (!hop(prepared, options, &C, &result)) break;
    result.stage_corrections.push_back(C * result.correction);
  }
  result.correction = C * result.correction;
  result.T_camera_lidar = result.correction * T_start.front();
  return result;
}

DriftRefineResult refineExtrinsic(const std::vector<Frame>& frames, const Eigen::Isometry3d& T_start,
                                  const DriftRefineOptions& options) {
  return refineExtrinsic(frames, std::vector<Eigen::Isometry3d>(frames.size(), T_start), options);
}

}  // namespace semmap::calib

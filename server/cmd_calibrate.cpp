// `semmap calibrate`: camera–lidar calibration.
//
//   semmap calibrate PATH [--target FILE] --out EXTRINSIC [--json]
//       target calibration (Sec. 5.1): every frame of PATH is one stationary pose of the 3D target;
//   semmap calibrate --check PATH [--perturb R,P,Y,X,Y,Z] [--out EXTRINSIC] [--json]
//       drift check on ordinary street frames: scores the current extrinsic by edge alignment and
//       refines it (optionally from a deliberately perturbed start, to test the refinement).
// Library work is in pipeline/calib/; this file opens sources, prints and writes files.
#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "drivers/extrinsic.hpp"
#include "drivers/source.hpp"
#include "drivers/source_flags.hpp"
#include "pipeline/calib/drift_refine.hpp"
#include "pipeline/calib/extrinsic_error.hpp"
#include "pipeline/calib/target.hpp"
#include "pipeline/calib/target_calibration.hpp"
#include "pipeline/error.hpp"
#include "server/cli.hpp"

namespace semmap {
namespace {

using nlohmann::json;

struct FrameRange {
  std::size_t begin = 0, end = 0;
};

FrameRange frameRange(const std::optional<std::string>& text, std::size_t size) {
  if (!text) return {0, size};
  const auto colon = text->find(':');
  auto number = [&](const std::string& s, std::size_t fallback) -> std::size_t {
    if (s.empty()) return fallback;
    std::size_t used = 0;
    unsigned long long v = 0;
    try {
      v = std::stoull(s, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used != s.size() || s[0] == '-') throw cli::UsageError("--frames: '" + *text + "' is not A:B with whole numbers");
    return static_cast<std::size_t>(v);
  };
  FrameRange r;
  if (colon == std::string::npos) {
    r.begin = number(*text, 0);
    r.end = r.begin + 1;
  } else {
    r.begin = number(text->substr(0, colon), 0);
    r.end = number(text->substr(colon + 1), size);
  }
  r.end = std::min(r.end, size);
  if (r.begin >= r.end)
    throw cli::UsageError("--frames: '" + *text + "' selects no frames (the source has " + std::to_string(size) + ")");
  return r;
}

json matrixJson(const Eigen::Isometry3d& T) {
  json rows = json::array();
  for (int r = 0; r < 4; ++r) {
    json row = json::array();
    for (int c = 0; c < 4; ++c) row.push_back(T.matrix()(r, c));
    rows.push_back(row);
  }
  return rows;
}

std::string matrixText(const Eigen::Isometry3d& T) {
  std::ostringstream out;
  out.setf(std::ios::fixed);
  out.precision(6);
  for (int r = 0; r < 3; ++r) {
    out << "  [";
    for (int c = 0; c < 4; ++c) out << (c ? " " : "") << T.matrix()(r, c);
    out << "]\n";
  }
  return out.str();
}

calib::TargetSpec loadTarget(const std::optional<std::string>& path) {
  if (!path) return calib::TargetSpec{};
  std::ifstream in(*path);
  if (!in) throw Error(ErrorKind::kNotFound, *path, "cannot open target file");
  return calib::parseTargetSpec(in, *path);
}

void writeExtrinsic(const std::string& path, const Eigen::Isometry3d& T) {
  CalibrationFile file;
  file.T_camera_lidar = T;
  writeCalibrationFile(path, file);
}

// ---------------------------------------------------------------------------------------------
// Target calibration

json poseJson(const calib::PoseObservation& p) {
  json j;
  j["frame"] = p.frame_id;
  j["ok"] = p.ok;
  if (!p.ok) j["failure"] = p.failure;
  if (p.laser.ok) {
    j["laser_edge_samples"] = p.laser.edges.size();
    j["laser_edge_rms_m"] = p.laser.edge_rms_m;
    j["laser_planes_extracted"] = p.laser.planes_extracted;
  }
  if (p.image.ok) {
    j["image_edge_samples"] = p.image.edge_samples;
    j["image_line_rms_px"] = p.image.line_rms_px;
  }
  return j;
}

int runTargetCalibration(const cli::ArgParser& args) {
  const std::string path = args.get("PATH");
  if (!args.has("--out")) throw cli::UsageError("--out EXTRINSIC is required for a target calibration");
  const calib::TargetSpec spec = loadTarget(args.maybe("--target"));
  const auto source = openSource(path, sourceOptionsFromFlags(args));
  const FrameRange range = frameRange(args.maybe("--frames"), source->size());
  const bool as_json = args.has("--json");

  const calib::TargetCalibrationOptions options;
  std::vector<calib::PoseObservation> poses;
  std::optional<CameraModel> camera;
  {
    cli::Progress progress("finding the target", range.end - range.begin);
    for (std::size_t i = range.begin; i < range.end; ++i) {
      const Frame frame = source->frame(i);
      if (!camera && frame.hasImage()) camera = frame.camera;
      poses.push_back(calib::observeTarget(frame, spec, options));
      progress.tick();
    }
  }
  for (const auto& p : poses)
    if (!p.ok) std::cerr << "semmap calibrate: " << p.frame_id << ": target not used: " << p.failure << "\n";
  const calib::TargetCalibrationResult result =
      calib::solveTargetCalibration(std::move(poses), camera.value_or(CameraModel{}), options);
  if (!result.ok) throw Error(ErrorKind::kNotFound, path, "calibration failed: " + result.failure);
  writeExtrinsic(args.get("--out"), result.fit.T_camera_lidar);

  const auto& truth = source->info().true_T_camera_lidar;
  const Eigen::Isometry3d& T = result.fit.T_camera_lidar;
  if (as_json) {
    json j;
    j["T_camera_lidar"] = matrixJson(T);
    j["out"] = args.get("--out");
    j["poses_used"] = result.poses_used;
    j["poses"] = json::array();
    for (const auto& p : result.poses) j["poses"].push_back(poseJson(p));
    j["residuals"] = json::array();
    for (const auto& r : result.fit.residuals)
      j["residuals"].push_back({{"pose", result.poses[r.pose].frame_id},
                                {"corner", r.corner},
                                {"residual_m", r.residual_m},
                                {"reprojection_px", std::isfinite(r.reprojection_px) ? json(r.reprojection_px) : json()}});
    j["rms_residual_m"] = result.fit.rms_residual_m;
    j["max_residual_m"] = result.fit.max_residual_m;
    j["rms_reprojection_px"] = result.fit.rms_reprojection_px;
    j["max_reprojection_px"] = result.fit.max_reprojection_px;
    if (truth) {
      j["rotation_error_deg"] = calib::rotationErrorDeg(T, *truth);
      j["translation_error_m"] = calib::translationErrorM(T, *truth);
    }
    std::cout << j.dump(2) << "\n";
    return 0;
  }
  std::printf("target calibration from %d of %zu poses (%zu corner pairs)\n", result.poses_used, result.poses.size(),
              result.fit.residuals.size());
  std::printf("per-corner 3D residual: rms %.1f mm, max %.1f mm\n", 1e3 * result.fit.rms_residual_m,
              1e3 * result.fit.max_residual_m);
  std::printf("back-projection error:  rms %.2f px, max %.2f px\n", result.fit.rms_reprojection_px,
              result.fit.max_reprojection_px);
  std::printf("T_camera_lidar:\n%s", matrixText(T).c_str());
  if (truth)
    std::printf("against the source's true extrinsic: rotation %.3f deg, translation %.1f mm\n",
                calib::rotationErrorDeg(T, *truth), 1e3 * calib::translationErrorM(T, *truth));
  std::printf("wrote %s\n", args.get("--out").c_str());
  return 0;
}

// ---------------------------------------------------------------------------------------------
// Drift check

struct ErrorStats {
  double rotation_deg = 0.0, translation_m = 0.0;  // largest over the frames
};

ErrorStats errorsAgainst(const std::vector<Eigen::Isometry3d>& T, const std::vector<Eigen::Isometry3d>& reference) {
  ErrorStats e;
  for (std::size_t i = 0; i < T.size(); ++i) {
    e.rotation_deg = std::max(e.rotation_deg, calib::rotationErrorDeg(T[i], reference[i]));
    e.translation_m = std::max(e.translation_m, calib::translationErrorM(T[i], reference[i]));
  }
  return e;
}

std::vector<Eigen::Isometry3d> perturbAll(const std::vector<Eigen::Isometry3d>& T, const Eigen::Vector3d& rpy_deg,
                                          const Eigen::Vector3d& xyz_m) {
  std::vector<Eigen::Isometry3d> out;
  for (const auto& t : T) out.push_back(calib::perturbExtrinsic(t, rpy_deg, xyz_m));
  return out;
}

/// Scores of the frames' own extrinsics and of perturbed ones: one perturbation per axis and
/// sign, of the size of the requested start perturbation (at least 0.5° / 5 cm).
json scoreComparison(const std::vector<Frame>& frames, const std::vector<Eigen::Isometry3d>& official,
                     const Eigen::Vector3d& rpy_deg, const Eigen::Vector3d& xyz_m, const calib::DriftRefineOptions& o,
                     const std::vector<std::optional<calib::SweepMotion>>& motion, bool* official_best,
                     double* official_score) {
  const calib::PreparedFrames prepared = calib::prepareEdgeFrames(frames, official, o.scoring, motion);
  auto scoreOf = [&](const std::vector<Eigen::Isometry3d>& T) {
    // Score relative to the frames' own extrinsics: the correction is the same for all frames
    // only for lidar-side perturbations of equal rotations, so score each frame directly.
    double sum = 0.0;
    int n = 0;
    for (std::size_t i = 0; i < prepared.frames.size(); ++i) {
      const double s = calib::edgeScore(prepared.frames[i], T[i]);
      if (std::isfinite(s)) sum += s, ++n;
    }
    return n == 0 ? std::nan("") : sum / n;
  };
  *official_score = scoreOf(official);
  const double rot = std::max(0.5, rpy_deg.cwiseAbs().maxCoeff());
  const double trans = std::max(0.05, xyz_m.cwiseAbs().maxCoeff());
  json list = json::array();
  *official_best = true;
  for (int axis = 0; axis < 6; ++axis)
    for (double sign : {-1.0, 1.0}) {
      Eigen::Vector3d r = Eigen::Vector3d::Zero(), t = Eigen::Vector3d::Zero();
      if (axis < 3) r[axis] = sign * rot;
      else t[axis - 3] = sign * trans;
      const double s = scoreOf(perturbAll(official, r, t));
      if (!(*official_score > s)) *official_best = false;
      list.push_back({{"perturb", {r.x(), r.y(), r.z(), t.x(), t.y(), t.z()}}, {"score", s}});
    }
  if (!rpy_deg.isZero() || !xyz_m.isZero()) {
    const double s = scoreOf(perturbAll(official, rpy_deg, xyz_m));
    if (!(*official_score > s)) *official_best = false;
    list.push_back({{"perturb", {rpy_deg.x(), rpy_deg.y(), rpy_deg.z(), xyz_m.x(), xyz_m.y(), xyz_m.z()}}, {"score", s}});
  }
  return list;
}

calib::EdgeAlignmentOptions::Deskew deskewMode(const std::string& m) {
  using Deskew = calib::EdgeAlignmentOptions::Deskew;
  if (m == "poses") return Deskew::kPoses;
  if (m == "scan") return Deskew::kScan;
  if (m == "auto") return Deskew::kAuto;
  if (m == "off") return Deskew::kOff;
  throw cli::UsageError("--deskew: '" + m + "' is not one of poses, scan, auto, off");
}

json velocityJson(const std::optional<calib::SweepMotion>& m) {
  if (!m) return nullptr;
  const Eigen::Vector3d& v = m->velocity_lidar_mps;
  return {v.x(), v.y(), v.z()};
}

/// Per frame: the lidar's velocity from the poses, the one its scan shows at its seam, and the
/// one the scores used; plus whether the scans look motion-compensated already.
json sweepJson(const std::vector<Frame>& frames, const calib::SweepPlan& plan, const std::string& mode) {
  json list = json::array();
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const auto& seam = plan.from_scan[i];
    list.push_back({{"id", frames[i].id},
                    {"pose_velocity_mps", velocityJson(plan.from_poses[i])},
                    {"seam_velocity_mps", velocityJson(seam ? std::optional(seam->motion) : std::nullopt)},
                    {"seam_forward_sigma_mps", seam ? json(seam->forward_sigma_mps) : json(nullptr)},
                    {"used_velocity_mps", velocityJson(plan.used[i])}});
  }
  json j = {{"mode", mode}, {"frames", list}};
  j["motion_compensated"] = plan.motion_compensated ? json(*plan.motion_compensated) : json(nullptr);
  return j;
}

void printSweepSummary(const calib::SweepPlan& plan, const std::string& mode) {
  std::size_t seams = 0, used = 0;
  for (const auto& s : plan.from_scan) seams += s.has_value();
  for (const auto& u : plan.used) used += u.has_value();
  std::printf("de-skew (%s): %zu of %zu scans de-skewed; the sweep's speed seen at the seam of %zu", mode.c_str(), used,
              plan.used.size(), seams);
  if (plan.motion_compensated)
    std::printf(" — the scans look %s%s",
                *plan.motion_compensated ? "motion-compensated already" : "skewed by the vehicle's motion",
                *plan.motion_compensated && mode == "poses" ? " (--deskew auto leaves them alone)" : "");
  std::printf("\n");
}

std::string formatPerturbation(const Eigen::Vector3d& rpy_deg, const Eigen::Vector3d& xyz_m) {
  char buf[160];
  std::snprintf(buf, sizeof buf, "%g,%g,%g,%g,%g,%g", rpy_deg.x(), rpy_deg.y(), rpy_deg.z(), xyz_m.x(), xyz_m.y(),
                xyz_m.z());
  return buf;
}

/// A drift check is for small errors: perturbations past ±30° or ±2 m per axis are usage errors
/// (a typo or the wrong units); past the search's reach (its widest scan block, ±3° / ±12 cm by
/// default) the run goes ahead with a warning that it is not expected to converge.
void checkPerturbation(const Eigen::Vector3d& rpy_deg, const Eigen::Vector3d& xyz_m) {
  constexpr double kMaxRotationDeg = 30.0, kMaxTranslationM = 2.0;
  if (rpy_deg.cwiseAbs().maxCoeff() > kMaxRotationDeg || xyz_m.cwiseAbs().maxCoeff() > kMaxTranslationM)
    throw cli::UsageError("--perturb: at most ±30° and ±2 m per axis (a drift check corrects small errors; got " +
                          formatPerturbation(rpy_deg, xyz_m) + ")");
  double reach_deg = 0.0, reach_m = 0.0;
  for (const auto& block : calib::DriftRefineOptions::defaultScans())
    for (int k = 0; k < 3; ++k) {
      reach_deg = std::max(reach_deg, block.range[k]);
      reach_m = std::max(reach_m, block.range[k + 3]);
    }
  if (rpy_deg.cwiseAbs().maxCoeff() > reach_deg || xyz_m.cwiseAbs().maxCoeff() > reach_m)
    std::fprintf(stderr,
                 "semmap calibrate: warning: --perturb %s is past the refinement's reach (±%.1f° / ±%.0f cm per "
                 "axis); it is not expected to converge\n",
                 formatPerturbation(rpy_deg, xyz_m).c_str(), reach_deg, reach_m * 100.0);
}

int runDriftCheck(const cli::ArgParser& args) {
  const std::string path = args.get("PATH");
  const auto source = openSource(path, sourceOptionsFromFlags(args));
  const FrameRange range = frameRange(args.maybe("--frames"), source->size());
  Eigen::Vector3d rpy = Eigen::Vector3d::Zero(), xyz = Eigen::Vector3d::Zero();
  if (args.has("--perturb")) {
    const auto v = args.getDoubles("--perturb", 6, 6);
    rpy << v[0], v[1], v[2];
    xyz << v[3], v[4], v[5];
    checkPerturbation(rpy, xyz);
  }
  std::vector<Frame> frames;
  std::vector<Eigen::Isometry3d> official;
  {
    cli::Progress progress("loading frames", range.end - range.begin);
    for (std::size_t i = range.begin; i < range.end; ++i) {
      Frame f = source->frame(i);
      progress.tick();
      if (!f.hasImage() || !f.hasScan()) continue;
      official.push_back(f.T_camera_lidar);
      frames.push_back(std::move(f));
    }
  }
  if (frames.empty()) throw Error(ErrorKind::kUnsupported, path, "the drift check needs frames with both an image and a scan");

  calib::DriftRefineOptions options;
  const std::string deskew = args.maybe("--deskew").value_or("poses");
  options.scoring.deskew = deskewMode(deskew);
  // One plan for the refinement, the official-vs-perturbed scores and the report.
  const calib::SweepPlan sweeps = calib::planDeskew(frames, options.scoring, /*examine_scans=*/true);
  const auto start = perturbAll(official, rpy, xyz);
  const auto t0 = std::chrono::steady_clock::now();
  const calib::DriftRefineResult refined = calib::refineExtrinsic(frames, start, options, sweeps.used);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::vector<Eigen::Isometry3d> final_T;
  for (const auto& T : start) final_T.push_back(refined.correction * T);
  const ErrorStats start_err = errorsAgainst(start, official), final_err = errorsAgainst(final_T, official);
  bool official_best = false;
  double official_score = 0.0;
  const json comparison =
      scoreComparison(frames, official, rpy, xyz, options, sweeps.used, &official_best, &official_score);
  if (args.has("--out")) writeExtrinsic(args.get("--out"), final_T.front());
  const auto& truth = source->info().true_T_camera_lidar;

  if (args.has("--json")) {
    json j;
    j["frames"] = frames.size();
    j["perturb"] = {rpy.x(), rpy.y(), rpy.z(), xyz.x(), xyz.y(), xyz.z()};
    j["start"] = {{"rotation_error_deg", start_err.rotation_deg},
                  {"translation_error_m", start_err.translation_m},
                  {"score", refined.initial_score}};
    j["final"] = {{"rotation_error_deg", final_err.rotation_deg},
                  {"translation_error_m", final_err.translation_m},
                  {"score", refined.final_score}};
    j["T_camera_lidar"] = matrixJson(final_T.front());
    j["official_score"] = official_score;
    j["perturbed_scores"] = comparison;
    j["official_is_best"] = official_best;
    j["deskew"] = sweepJson(frames, sweeps, deskew);
    j["evaluations"] = refined.evaluations;
    j["hops"] = refined.hops;
    j["seconds"] = seconds;
    if (truth) {
      j["final"]["true_rotation_error_deg"] = calib::rotationErrorDeg(final_T.front(), *truth);
      j["final"]["true_translation_error_m"] = calib::translationErrorM(final_T.front(), *truth);
    }
    if (args.has("--out")) j["out"] = args.get("--out");
    std::cout << j.dump(2) << "\n";
    return 0;
  }
  std::printf("drift check on %zu frames of %s\n", frames.size(), path.c_str());
  std::printf("edge-alignment score of the frames' own extrinsic: %.5f (%s every perturbed one tried)\n", official_score,
              official_best ? "above" : "NOT above");
  printSweepSummary(sweeps, deskew);
  std::printf("start: %.3f deg, %.1f mm from it (score %.5f)\n", start_err.rotation_deg, 1e3 * start_err.translation_m,
              refined.initial_score);
  std::printf("refined: %.3f deg, %.1f mm from it (score %.5f), %d evaluations in %.1f s\n", final_err.rotation_deg,
              1e3 * final_err.translation_m, refined.final_score, refined.evaluations, seconds);
  std::printf("T_camera_lidar (frame %s):\n%s", frames.front().id.c_str(), matrixText(final_T.front()).c_str());
  if (args.has("--out")) std::printf("wrote %s\n", args.get("--out").c_str());
  return 0;
}

int runCalibrate(const std::vector<std::string>& argv) {
  cli::ArgParser args("calibrate",
                      "Camera-lidar calibration: with the 3D target of Sec. 5.1 (one frame per stationary target "
                      "pose), or --check: score the current extrinsic on street frames by edge alignment and refine it");
  args.positional("PATH", "dataset, log or sim: URI (e.g. sim:target?seed=1&poses=4)")
      .option("--target", "FILE", "target file (default: the built-in target = data/targets/posner.target)")
      .option("--out", "EXTRINSIC", "write the calibrated extrinsic here (semmap calibration file)")
      .flag("--check", "drift check and targetless refinement instead of a target calibration")
      .option("--perturb", "R,P,Y,X,Y,Z", "with --check: start from the extrinsic perturbed by roll, pitch, yaw [deg] "
                                          "and x, y, z [m] about / along the lidar's axes")
      .option("--frames", "A:B", "0-based half-open range of frames to use (default: all)")
      .option("--deskew", "MODE", "with --check: undo the sweep skew of moving scans with the poses' velocity "
              "(poses, default), the velocity each scan shows at its seam (scan), nothing when the seams show the "
              "scans are motion-compensated already and else the seam's or the poses' velocity (auto), or not at "
              "all (off)")
      .flag("--json", "print the result as JSON");
  addSourceFlags(args);
  args.epilog(
      "examples:\n"
      "  semmap calibrate 'sim:target?seed=3&poses=4' --out rig.calib --json\n"
      "  semmap calibrate --check ../shared/data/kitti-raw/2011_09_26/2011_09_26_drive_0052_sync "
      "--perturb 1.5,-1,1,0.05,-0.05,0.05 --json\n"
      "Apply the result with --extrinsic rig.calib on any command; 'semmap render' shows it.\n");
  if (!args.parse(argv)) return 0;
  if (args.has("--check")) {
    if (args.has("--target")) throw cli::UsageError("--target is for target calibrations, not --check");
    return runDriftCheck(args);
  }
  if (args.has("--perturb")) throw cli::UsageError("--perturb needs --check");
  if (args.has("--deskew")) throw cli::UsageError("--deskew needs --check");
  return runTargetCalibration(args);
}

const cli::Registrar kRegistrar{{"calibrate", "Camera-lidar calibration with the 3D target, or a drift check", runCalibrate}};

}  // namespace
}  // namespace semmap

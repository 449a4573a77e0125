#pragma once
// Synthetic camera–lidar calibration-target scenes: `sim:target?seed=3&poses=4&noise_m=0.01`.
//
// The two-plane target of Sec. 5.1 (pipeline/calib/target.hpp; built in, or `target=FILE`) stands
// on a post in a plain scene — a grey ground plane and a blue backdrop wall behind the target —
// at one pose per frame, drawn from the seed: 3–7 m ahead, facing the sensors within ±35° of yaw
// and ±10° of pitch, rolled by 10–30° either way, fully inside the camera's view and the lidar's
// vertical field.
// Each frame carries:
//   * an accumulated stationary scan: `revolutions` turns of an HDL-64E-like lidar (64 beams
//     over +2.0°..−24.9°, 0.1728° azimuth steps, each turn firing at a fresh azimuth phase), with
//     Gaussian range noise, dropouts, sparse sampling at range (problem (A) of the paper) and
//     mixed returns at depth discontinuities (problem (B)): a beam whose footprint straddles two
//     surfaces returns the mean of their ranges. Points are stored like KITTI's: turn by turn,
//     laser by laser from the top, azimuth ascending;
//   * a rendered pinhole image (anti-aliased edges, slight optical blur, pixel noise);
//   * the extrinsic: the true one (default) or the nominal one (`calib=nominal`); the truth is
//     always in SourceInfo::true_T_camera_lidar. The truth deviates from the nominal KITTI-like
//     mounting by a seed-dependent offset (±calib_offset_deg, ±calib_offset_m per axis).
// Same URI, same frames, bit for bit (own PRNG).
#include <Eigen/Geometry>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "drivers/source.hpp"
#include "pipeline/calib/target.hpp"

namespace semmap {

/// Everything a `sim:target` URI can set; URI keys are the field names.
struct SimTargetParams {
  std::uint64_t seed = 1;
  int poses = 4;                 // frames, one target pose each
  std::optional<std::string> target;  // target file; default: calib::TargetSpec{} (data/targets/posner.target)
  bool visible = true;           // `visible=0`: the same scenes without the target
  // ---- target poses ----
  double distance_min_m = 3.0;   // range of the target's centre from the lidar
  double distance_max_m = 7.0;
  double max_yaw_deg = 35.0;     // turned away from facing the sensors, about its vertical axis
  double max_pitch_deg = 10.0;
  /// Roll about its normal: |roll| uniform in [min, max], either sign. A rolled target's top and
  /// bottom edges cross many scan lines, which is how a lidar locates them (see docs/calibration.md).
  double min_roll_deg = 10.0;
  double max_roll_deg = 30.0;
  std::optional<double> yaw_deg; // fixed yaw for every pose (e.g. 85 for an edge-on, degenerate view)
  // ---- lidar ----
  int revolutions = 5;           // accumulated stationary turns per frame
  int beams = 64;
  double azimuth_step_deg = 0.1728;
  double beam_divergence_mrad = 3.0;  // full angle of the beam footprint
  double noise_m = 0.01;         // range noise, 1σ
  double dropout = 0.01;         // probability that a return is lost
  double mixed = 1.0;            // probability that a straddling beam returns a mixed range
  double lidar_height_m = 1.73;
  // ---- camera ----
  int width = 1280;
  int height = 720;
  double fx = 900.0;             // focal length [px] (fy = fx, principal point at the centre)
  double image_noise = 2.0;      // pixel noise, 1σ in 8-bit levels
  double blur_px = 0.6;          // optical blur, Gaussian σ [px]; 0 = none
  // ---- extrinsic ----
  double calib_offset_deg = 2.0;
  double calib_offset_m = 0.05;
  bool frame_extrinsic_is_true = true;  // `calib=nominal` puts the nominal one in the frames

  /// Parses `sim:target[?key=value&...]`. Throws Error(kInvalidArgument) naming the key on an
  /// unknown or repeated key or a malformed / out-of-range value; kUnsupported when the URI is
  /// not sim:target; kNotFound / kCorrupt from the target file.
  static SimTargetParams fromUri(const std::string& uri);
};

/// The sim:target frame source. frame(i) renders on demand and is thread-safe.
class SimTargetSource : public FrameSource {
 public:
  /// Draws the poses and the extrinsic (cheap); throws Error on invalid parameters or when no
  /// pose satisfying the visibility constraints can be drawn.
  explicit SimTargetSource(const SimTargetParams& params, std::string uri = "sim:target");
  ~SimTargetSource() override;

  const SourceInfo& info() const override { return info_; }
  Frame frame(std::size_t i) const override;

  const calib::TargetSpec& target() const { return spec_; }
  /// True pose of the target (target frame of target.hpp) in the lidar frame for frame i.
  const Eigen::Isometry3d& trueTLidarTarget(std::size_t i) const;
  const Eigen::Isometry3d& trueTCameraLidar() const { return T_camera_lidar_true_; }
  static Eigen::Isometry3d nominalTCameraLidar();
  const SimTargetParams& params() const { return params_; }

 private:
  SimTargetParams params_;
  calib::TargetSpec spec_;
  SourceInfo info_;
  CameraModel camera_;
  Eigen::Isometry3d T_camera_lidar_true_;
  std::vector<Eigen::Isometry3d> T_lidar_target_;
};

/// Opens `sim:target?...` (see SimTargetParams).
std::unique_ptr<FrameSource> openSimTarget(const std::string& uri);

}  // namespace semmap

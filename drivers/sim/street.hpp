#pragma once
// Synthetic urban street scenes with full ground truth: `sim:street?frames=20&seed=3`.
//
// A procedural street (tarmac road with lane markings, raised paved pavements, grass verges, a
// dirt path, buildings of the paper's four wall materials, bushes, trees and parked vehicles) is
// built from analytic primitives for a seed. A car drives along it at 10 Hz carrying an
// HDL-64E-like lidar and a KITTI-like forward camera; every frame carries a ray-cast scan, a
// rendered image, per-point and per-pixel ground truth, the true camera–lidar extrinsic and a
// noisy GPS/INS pose. docs/sim.md lists every URI parameter and what is simplified.
//
// Determinism: the same URI gives bit-identical frames (own PRNG, no std distributions).
// Frames are generated lazily: opening a 1000-frame drive builds only the scene and the poses
// (and casts one scan to report SourceInfo::points_per_scan unless `lidar=0`).
#include <Eigen/Geometry>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "drivers/source.hpp"
#include "pipeline/geo.hpp"

namespace semmap {

namespace sim {
class StreetScene;
struct LidarScan;
}

/// Everything a `sim:street` URI can set. URI keys are the field names unless noted.
struct SimStreetParams {
  // ---- drive ----
  std::size_t frames = 20;    // number of frames (10 Hz)
  std::uint64_t seed = 1;     // scene, extrinsic offset and all noise derive from it
  /// Street length [m]. Unset: just long enough for the drive. Set without speed_mps: the car
  /// spreads the frames evenly over the whole street (so `frames=100&length_m=1000` is a 1 km drive).
  std::optional<double> length_m;
  /// Car speed [m/s]. Unset: derived from length_m as above, else 8 m/s (~29 km/h, urban).
  std::optional<double> speed_mps;
  double frame_period_s = 0.1;  // URI key `period_s`; 10 Hz like KITTI
  /// Bends: probability that a new street section is an arc rather than a straight, in [0,1].
  double curviness = 0.5;

  // ---- sensors ----
  int width = 1242;                 // image width [px]
  int height = 375;                 // image height [px]
  /// Focal length [px]. Unset: 721.5 × width / 1242 (KITTI's horizontal field of view).
  std::optional<double> fx_px;      // URI key `fx`
  int beams = 64;                   // lidar lasers, spread over +2.0° .. -24.9°
  double azimuth_step_deg = 0.1728; // ~2083 columns per revolution, like an HDL-64E at 10 Hz
  double max_range_m = 100.0;       // lidar returns beyond are dropped
  double lidar_height_m = 1.73;     // lidar origin above the road surface
  /// Magnitude of the seed-dependent deviation of the true extrinsic from nominal (per axis,
  /// uniform in ±value). Nominal: KITTI-like, camera 0.27 m ahead of and 0.08 m below the lidar.
  double calib_offset_deg = 0.5;
  double calib_offset_m = 0.02;
  /// Which extrinsic Frame::T_camera_lidar carries: the true one (default) or the nominal one
  /// (URI `calib=nominal`), for calibration tools that must find the truth themselves.
  bool frame_extrinsic_is_true = true;
  /// Generate images / scans (URI `camera=0` or `lidar=0` skips one, e.g. for fast mapping drives).
  bool camera = true;
  bool lidar = true;
  /// Lidar intensity model (sim::LidarParams, docs/sim.md; defaults: KITTI's HDL-64E).
  double intensity_incidence = 0.2;   // share of the intensity that follows |cos(incidence)|
  double weak_return_energy = 0.0008; // energy at which half the returns read 0; 0 = never
  bool specular = true;               // car paint and glass mirror the beam away (read 0)

  // ---- noise ----
  double noise = 1.0;               // multiplies every noise source below; 0 = noiseless
  double range_noise_m = 0.02;      // lidar range, 1σ
  double intensity_noise = 0.03;    // lidar intensity [0,1], 1σ
  double dropout = 0.01;            // probability a return is lost
  double image_noise = 3.0;         // pixel noise, 1σ in 8-bit levels
  double gps_sigma_m = 0.05;        // horizontal position, 1σ (vertical is 1.5×); 0.02..0.5 typical
  double heading_sigma_deg = 0.1;   // yaw, 1σ (roll and pitch: a fifth of it)
  double gps_tau_s = 2.0;           // correlation time of the Gauss–Markov pose error; 0 = white

  // ---- world ----
  /// ENU origin of the poses. Default: Carfax, Oxford (51.75197 N, 1.25775 W, 110 m ellipsoidal).
  GeoPoint origin{51.75197, -1.25775, 110.0};
  /// Sun direction: azimuth from east towards north and elevation [deg].
  double sun_azimuth_deg = 135.0;
  double sun_elevation_deg = 40.0;

  /// Checks ranges; on failure names the URI key in `*key` and says why in `*why`.
  bool isValid(std::string* key = nullptr, std::string* why = nullptr) const;

  /// Parses `sim:street[?key=value&...]`. Throws Error(kInvalidArgument) naming the key on an
  /// unknown key, a malformed or out-of-range value or a repeated key; kUnsupported if the URI
  /// is not a sim:street URI.
  static SimStreetParams fromUri(const std::string& uri);
};

/// The sim:street frame source. frame(i) is computed on demand and is thread-safe.
class SimStreetSource : public FrameSource {
 public:
  /// Builds the scene and the trajectory (fast: no rays are cast). Throws Error on invalid params.
  explicit SimStreetSource(const SimStreetParams& params, std::string uri = "sim:street");
  ~SimStreetSource() override;

  const SourceInfo& info() const override { return info_; }
  /// Frame i: scan, image, labels, extrinsic and the *measured* (noisy) pose. Throws
  /// Error(kNotFound) for i >= size().
  Frame frame(std::size_t i) const override;
  /// Cheap (no rendering): measuredPose(i) and the frame's stamp.
  std::optional<Pose> pose(std::size_t i) const override { return measuredPose(i); }
  std::int64_t stamp(std::size_t i) const override;

  /// The true pose of the lidar in the world (ENU at params().origin) at frame i — for fusion
  /// accuracy tests. Cheap (no rendering). Throws Error(kNotFound) for i >= size().
  Eigen::Isometry3d trueTWorldLidar(std::size_t i) const;
  /// The GPS/INS measurement of it that frame(i).pose carries. Cheap.
  Pose measuredPose(std::size_t i) const;
  /// The true extrinsic (also SourceInfo::true_T_camera_lidar) and the nominal one.
  const Eigen::Isometry3d& trueTCameraLidar() const { return T_camera_lidar_true_; }
  static Eigen::Isometry3d nominalTCameraLidar();

  const SimStreetParams& params() const { return params_; }
  /// Arc length of the drive [m] (first to last frame) and of the street.
  double driveLength_m() const;
  double streetLength_m() const;
  /// Read-only scene access (for tools that want to ray-cast it themselves).
  const sim::StreetScene& scene() const { return *scene_; }

 private:
  void checkIndex(std::size_t i) const;
  sim::LidarScan frameScan(std::size_t i) const;

  SimStreetParams params_;
  SourceInfo info_;
  double speed_mps_ = 0.0;
  double street_length_m_ = 0.0;
  Eigen::Isometry3d T_camera_lidar_true_;
  std::unique_ptr<const sim::StreetScene> scene_;
  std::vector<Eigen::Isometry3d> T_world_lidar_true_;
  std::vector<Pose> measured_;
};

/// Opens a `sim:street?...` URI (see SimStreetParams). Throws Error as fromUri() does.
std::unique_ptr<FrameSource> openSimStreet(const std::string& uri);

}  // namespace semmap

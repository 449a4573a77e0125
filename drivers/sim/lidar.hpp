#pragma once
// A ray-cast spinning multi-beam lidar, HDL-64E-like by default.
//
// Geometry: like the HDL-64E the beams come in two blocks, the upper half spread evenly over
// +2.0°..-8.33° and the lower half over -8.87°..-24.9°; one full revolution in
// `azimuth_step_deg` steps. The scan is instantaneous (no motion during the revolution).
// Returns: range noise along the beam, random dropouts, no return beyond max_range_m or into
// the sky; intensity as lidarIntensity() below (calibrated against SemanticKITTI's HDL-64E).
// Lidar frame: x forward, y left, z up. Points are ordered column by column (azimuth from the
// back, turning clockwise seen from above as a Velodyne does), beams top to bottom in a column.
#include <Eigen/Geometry>
#include <vector>

#include "drivers/sim/random.hpp"
#include "drivers/sim/scene.hpp"
#include "pipeline/class_set.hpp"
#include "pipeline/frame.hpp"

namespace semmap::sim {

struct LidarParams {
  int beams = 64;
  double upper_fov_deg = 2.0;        // elevation of the top beam
  double block_split_deg[2] = {-8.33, -8.87};  // last beam of the upper block, first of the lower
  double lower_fov_deg = -24.9;      // elevation of the bottom beam
  double azimuth_step_deg = 0.1728;  // 2083 columns per revolution
  double min_range_m = 0.5;
  double max_range_m = 100.0;
  double range_noise_m = 0.02;       // 1σ along the beam
  double intensity_noise = 0.03;     // 1σ, intensity in [0,1]
  double dropout = 0.01;             // probability that a return is lost
  /// Share of the reported intensity that follows |cos(incidence)|: KITTI's remission of road
  /// barely falls with range (median 0.28 within 10 m, 0.26 at 10-25 m, where the beam meets
  /// the road at a third of the angle), so it is mostly incidence-compensated.
  double incidence_weight = 0.2;
  /// Return "energy" ρ·|cos(incidence)|·(10 m / range)² at which half the returns report an
  /// intensity of 0 (too weak to grade): KITTI road beyond 25 m reports 0 in 54 % of returns,
  /// walls there in 10 %. 0: no return is too weak.
  double weak_return_energy = 0.0008;
  /// Specular surfaces (SurfaceSample::mirror) mirror the beam away; false ignores `mirror`.
  bool specular = true;
};

/// Intensity in [0,1] that the lidar reports for a return off a surface (its reflectivity and
/// mirror share, SurfaceSample) at `range_m` with |cos(incidence)| `cos_incidence`; `u` is
/// uniform in [0,1) and `noise` a N(0, intensity_noise) draw. A specular surface (car paint, car
/// glass) mirrors the beam away unless it meets it head-on, and such returns report 0 — like the
/// 51 % of SemanticKITTI's car points within 10 m (23-62 % farther, KITTI object frames alike);
/// so do weak returns (above). Otherwise: reflectivity × (1 - w + w·cos) + noise, w =
/// incidence_weight. Non-finite inputs count as 0. docs/sim.md has the measurement.
double lidarIntensity(float reflectivity, float mirror, double cos_incidence, double range_m, double u, double noise,
                      const LidarParams& params);

/// Elevation of every beam [deg], top to bottom.
std::vector<double> beamElevations_deg(const LidarParams& params);

struct LidarScan {
  PointMatrix points;               // x, y, z [m] in the lidar frame, intensity [0,1]
  std::vector<ClassId> labels;      // one per point: class of the surface hit
};

/// Casts one revolution from the pose T_world_lidar. Deterministic for a given `rng` state.
LidarScan castLidar(const Scene& scene, std::uint64_t texture_seed, const Eigen::Isometry3d& T_world_lidar,
                    const LidarParams& params, Rng& rng);

}  // namespace semmap::sim

#pragma once
// A ray-cast spinning multi-beam lidar, HDL-64E-like by default.
//
// Geometry: like the HDL-64E the beams come in two blocks, the upper half spread evenly over
// +2.0°..-8.33° and the lower half over -8.87°..-24.9°; one full revolution in
// `azimuth_step_deg` steps. The scan is instantaneous (no motion during the revolution).
// Returns: range noise along the beam, random dropouts, no return beyond max_range_m or into
// the sky; intensity = material reflectivity × (0.35 + 0.65·|cos(incidence)|) + noise.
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
};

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

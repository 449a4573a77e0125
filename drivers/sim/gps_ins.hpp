#pragma once
// A GPS/INS error model for synthetic drives: each of x, y, z, roll, pitch, yaw carries a
// stationary first-order Gauss–Markov error (exponentially correlated noise, the usual model of
// GNSS/INS drift): e[k+1] = φ·e[k] + sqrt(1 − φ²)·σ·w[k], φ = exp(−Δt / τ), e[0] ~ N(0, σ²).
// Every epoch's error is therefore N(0, σ²), and neighbouring epochs are correlated over τ.
// τ = 0 gives white noise.
#include <Eigen/Geometry>
#include <cstddef>
#include <vector>

#include "drivers/sim/random.hpp"
#include "pipeline/frame.hpp"
#include "pipeline/geo.hpp"

namespace semmap::sim {

using Vector6d = Eigen::Matrix<double, 6, 1>;

struct GpsInsNoiseParams {
  double horizontal_sigma_m = 0.05;  // x and y (east, north), 1σ
  double vertical_sigma_m = 0.075;   // z, 1σ
  double heading_sigma_deg = 0.1;    // yaw about world up, 1σ
  double tilt_sigma_deg = 0.02;      // roll and pitch, 1σ
  double tau_s = 2.0;                // correlation time; 0 = white
  double period_s = 0.1;             // time between epochs
};

/// Errors (x, y, z [m], roll, pitch, yaw [rad]) for `epochs` consecutive epochs.
std::vector<Vector6d> drawPoseErrors(std::size_t epochs, const GpsInsNoiseParams& params, Rng& rng);

/// The 6×6 covariance of (x, y, z, roll, pitch, yaw) the model implies (diagonal). A floor of
/// (1 mm)² and (0.001°)² keeps it positive definite for noiseless drives.
Eigen::Matrix<double, 6, 6> poseCovariance(const GpsInsNoiseParams& params);

/// Applies an error: translation offset in the world frame, rotation error
/// Rz(yaw)·Ry(pitch)·Rx(roll) applied on the world side, so the heading error is a pure yaw.
Eigen::Isometry3d perturbPose(const Eigen::Isometry3d& T_world_lidar, const Vector6d& error);

/// Heading (yaw of the x axis, from east towards north) of a pose [rad].
double headingOf(const Eigen::Isometry3d& T_world_body);

}  // namespace semmap::sim

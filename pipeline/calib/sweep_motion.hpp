#pragma once
// The lidar's velocity during one sweep, estimated from the scan alone — for frames without poses
// (KITTI object frames, a robot without GPS/INS), whose scans the drift check must still de-skew.
//
// A spinning lidar measures the azimuth a at t = −a / ω relative to the instant it faces forward
// (SweepMotion, edge_alignment.hpp), so the sweep starts and ends behind the vehicle, at a = ±π,
// one period T apart. A static surface that crosses that seam is seen at its start side at
// t ≈ −T/2 and at its end side at t ≈ +T/2: if the lidar moved by v·T in between, the two halves
// of the surface are displaced by exactly that in the sensor frame. De-skewed with the right v
// (q = p + v·t), the points on both sides of the seam lie on common surfaces again.
//
// The estimate: a 1-D search over the forward speed (the seam's surfaces — cars, walls, the road
// behind — mostly constrain the direction of travel) maximising the number of end-side points
// that lie on a planar patch of start-side points (a truncated quadratic, as in MLESAC), then
// Gauss–Newton with a Huber loss over all three components, re-associating points at each step,
// with a weak prior holding the lateral and vertical ones near zero. The result says how well the
// forward component is determined (`forward_sigma_mps`); a seam with too few surfaces facing the
// direction of travel (open space behind) gives nullopt.
//
// It also tells whether a dataset's scans are motion-compensated already: KITTI's are (its raw
// devkit says so; measured here: 0.0–0.2 m/s at the seam where the OXTS says 2.4 m/s, while a 3 m/s
// skew added to the same scans is found at 2.9–3.2 m/s).
//
// Independent of the camera and the extrinsic: it cannot absorb an extrinsic error, which is
// what made estimating the speed jointly with the extrinsic fail (docs/calibration.md).
#include <optional>
#include <string>

#include "pipeline/calib/edge_alignment.hpp"
#include "pipeline/frame.hpp"

namespace semmap::calib {

struct SweepMotionOptions {
  double period_s = 0.1;            // one revolution [s] (KITTI's HDL-64E: 10 Hz)
  /// Points within this azimuth of the seam (a = ±π) are used, on each side [deg].
  double seam_sector_deg = 25.0;
  /// ... and within this lateral distance of it (start side: twice that, for neighbours) [m].
  double seam_band_m = 1.0;
  /// Points nearer than this (the vehicle itself) or farther are not used [m].
  double min_range_m = 3.0;
  double max_range_m = 40.0;
  /// Start-side neighbours of an end-side point are searched within
  /// max(neighbour_radius_m, neighbour_radius_fraction · range) [m].
  double neighbour_radius_m = 0.3;
  double neighbour_radius_fraction = 0.02;
  /// A neighbourhood is a plane when its smallest eigenvalue is below this fraction of the
  /// middle one (and it has at least min_neighbours points).
  double planarity = 0.05;
  int min_neighbours = 6;
  /// Forward-speed search: ±max_speed_mps in steps of speed_step_mps [m/s].
  double max_speed_mps = 25.0;
  double speed_step_mps = 0.25;
  /// Residuals above this are outliers (truncation of the search's cost, Huber's k) [m].
  double inlier_threshold_m = 0.06;
  /// Weak prior holding the lateral and vertical components near zero, as a pseudo-observation count.
  double prior_weight = 5.0;
  int gauss_newton_iterations = 5;
  /// Less forward information than this many walls-across-the-street points (Σ n_x² over the
  /// inliers, see SweepMotionEstimate::forward_points), or a forward σ above
  /// max_forward_sigma_mps, = no estimate.
  double min_forward_points = 3.0;
  double max_forward_sigma_mps = 0.5;

  bool isValid(std::string* why = nullptr) const;
};

struct SweepMotionEstimate {
  SweepMotion motion;                // velocity in the lidar frame, period
  double forward_sigma_mps = 0.0;    // 1-σ of the x component
  int seam_points = 0;               // end-side points on planar start-side patches (inliers)
  double forward_points = 0.0;       // Σ n_x² over them: how many "walls across the street" they amount to
};

/// Precondition: options.isValid(). Returns nullopt when the seam shows too few surfaces to tell.
std::optional<SweepMotionEstimate> estimateSweepMotion(const PointMatrix& points_lidar,
                                                       const SweepMotionOptions& options = {});

}  // namespace semmap::calib

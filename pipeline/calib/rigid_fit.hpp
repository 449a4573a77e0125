#pragma once
// The lidar→camera extrinsic from 3D corner correspondences p_C ≈ R p_L + t (Sec. 5.1).
//
// A closed-form start (Kabsch / Horn: SVD of the cross-covariance) is refined by
// Levenberg–Marquardt on the Mahalanobis distance of each corner pair, using the covariances the
// two corner refinements propagate (a laser corner is uncertain along the target's poorly
// sampled edges, a camera corner along the line of sight). A Huber loss keeps one bad corner from
// dragging the solution. The back-projection error of Sec. 5.1 — both points projected into the
// image — is reported, not minimised.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <optional>
#include <string>
#include <vector>

#include "pipeline/calib/least_squares.hpp"
#include "pipeline/camera.hpp"

namespace semmap::calib {

/// Weighted least-squares rigid transform T with to_i ≈ T · from_i (rotation proper, det +1).
/// Returns nullopt when fewer than 3 points are given, sizes differ, or the points are
/// (nearly) collinear so the rotation about their line is undetermined.
std::optional<Eigen::Isometry3d> kabsch(const std::vector<Eigen::Vector3d>& from, const std::vector<Eigen::Vector3d>& to,
                                        const std::vector<double>& weights = {});

/// One target corner seen by both sensors.
struct CornerCorrespondence {
  Eigen::Vector3d p_lidar = Eigen::Vector3d::Zero();   // [m], lidar frame
  Eigen::Vector3d p_camera = Eigen::Vector3d::Zero();  // [m], camera frame
  /// Covariances of the two corners in their own frames [m²]; zero when unknown.
  Eigen::Matrix3d cov_lidar = Eigen::Matrix3d::Zero();
  Eigen::Matrix3d cov_camera = Eigen::Matrix3d::Zero();
  int pose = 0;    // which target pose (frame) it came from
  int corner = 0;  // corner index 0..7 (see target.hpp)
};

struct RigidFitOptions {
  /// Added to every pair's covariance as σ² I [m]: what the propagated covariances miss
  /// (systematic edge effects, target manufacturing). With no covariances given, the fit
  /// weights all corners alike.
  double sigma_floor_m = 0.002;
  /// Huber threshold in units of σ: residuals beyond it count linearly.
  double huber_k = 3.0;
  /// Points closer than this to the camera are not back-projected (behind / degenerate) [m].
  double min_depth_m = 0.2;
  /// The correspondences' spread: the third singular value of the centred lidar points divided
  /// by √N [m] must exceed this, otherwise the rotation is ill-conditioned (one flat pose seen
  /// edge-on, or all corners on a line).
  double min_spread_m = 0.02;
  LmOptions lm;

  bool isValid(std::string* why = nullptr) const;
};

struct CornerResidual {
  int pose = 0, corner = 0;
  double residual_m = 0.0;        // |R p_L + t − p_C|
  double reprojection_px = 0.0;   // |π(R p_L + t) − π(p_C)|, NaN when either is not in front
};

struct RigidFitResult {
  bool ok = false;
  std::string failure;  // why not ok
  Eigen::Isometry3d T_camera_lidar = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d T_camera_lidar_closed_form = Eigen::Isometry3d::Identity();  // Kabsch start
  std::vector<CornerResidual> residuals;
  double rms_residual_m = 0.0, max_residual_m = 0.0;
  double rms_reprojection_px = 0.0, max_reprojection_px = 0.0;
  double spread_m = 0.0;  // see RigidFitOptions::min_spread_m
  LmSummary summary;
};

/// Fits T_camera_lidar to the correspondences. Failures (too few points, degenerate layout)
/// come back in `failure`; the camera model must be valid.
RigidFitResult fitExtrinsic(const std::vector<CornerCorrespondence>& correspondences, const CameraModel& camera,
                            const RigidFitOptions& options = {});

/// Residuals of given correspondences under T (fills rms / max fields of a RigidFitResult).
void evaluateResiduals(const std::vector<CornerCorrespondence>& correspondences, const CameraModel& camera,
                       const Eigen::Isometry3d& T_camera_lidar, double min_depth_m, RigidFitResult* result);

/// Small-motion parameterisation shared by the refinements: T · exp([ω, v]) with ω a rotation
/// vector [rad] and v a translation [m], both in T's source frame.
Eigen::Isometry3d applyIncrement(const Eigen::Isometry3d& T, const Eigen::Matrix<double, 6, 1>& delta);

}  // namespace semmap::calib

#pragma once
// How far one lidar→camera extrinsic is from another, and how to perturb one — the common
// vocabulary of `semmap calibrate`'s reports, the drift check and the tests.
//
// Both are defined through the relative transform E = T_ref⁻¹ · T (lidar frame):
//   rotation_error_deg  = angle of E's rotation,
//   translation_error_m = |E's translation| = |t − t_ref| (the lidar origin's displacement in the
//                         camera frame).
// A perturbation (roll, pitch, yaw, x, y, z) is applied on the lidar side, T = T_ref · δ with
// δ = [Rz(yaw) Ry(pitch) Rx(roll) | (x, y, z)] about the lidar's axes (x forward, y left, z up),
// so a perturbation of 2° about one axis and 10 cm along another starts exactly 2° and 10 cm off.
#include <Eigen/Geometry>

namespace semmap::calib {

double rotationErrorDeg(const Eigen::Isometry3d& T, const Eigen::Isometry3d& T_ref);
double translationErrorM(const Eigen::Isometry3d& T, const Eigen::Isometry3d& T_ref);

/// δ from roll, pitch, yaw [deg] and x, y, z [m].
Eigen::Isometry3d perturbation(const Eigen::Vector3d& rpy_deg, const Eigen::Vector3d& xyz_m);

/// T_ref · perturbation(rpy_deg, xyz_m).
Eigen::Isometry3d perturbExtrinsic(const Eigen::Isometry3d& T_ref, const Eigen::Vector3d& rpy_deg,
                                   const Eigen::Vector3d& xyz_m);

}  // namespace semmap::calib

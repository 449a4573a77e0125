#include "pipeline/calib/extrinsic_error.hpp"

#include <cmath>

namespace semmap::calib {

double rotationErrorDeg(const Eigen::Isometry3d& T, const Eigen::Isometry3d& T_ref) {
  const Eigen::Matrix3d E = T_ref.linear().transpose() * T.linear();
  // The angle from the trace is ill-conditioned near 0; the axis-angle of E is not.
  return Eigen::AngleAxisd(E).angle() * 180.0 / M_PI;
}

double translationErrorM(const Eigen::Isometry3d& T, const Eigen::Isometry3d& T_ref) {
  return (T.translation() - T_ref.translation()).norm();
}

Eigen::Isometry3d perturbation(const Eigen::Vector3d& rpy_deg, const Eigen::Vector3d& xyz_m) {
  const Eigen::Vector3d r = rpy_deg * (M_PI / 180.0);
  Eigen::Isometry3d d = Eigen::Isometry3d::Identity();
  d.linear() = (Eigen::AngleAxisd(r.z(), Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(r.y(), Eigen::Vector3d::UnitY()) *
                Eigen::AngleAxisd(r.x(), Eigen::Vector3d::UnitX()))
                   .toRotationMatrix();
  d.translation() = xyz_m;
  return d;
}

Eigen::Isometry3d perturbExtrinsic(const Eigen::Isometry3d& T_ref, const Eigen::Vector3d& rpy_deg,
                                   const Eigen::Vector3d& xyz_m) {
  return T_ref * perturbation(rpy_deg, xyz_m);
}

}  // namespace semmap::calib

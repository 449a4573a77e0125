#include "drivers/sim/gps_ins.hpp"

#include <cmath>

namespace semmap::sim {
namespace {
constexpr double kDegToRad = M_PI / 180.0;

Vector6d sigmas(const GpsInsNoiseParams& p) {
  Vector6d s;
  s << p.horizontal_sigma_m, p.horizontal_sigma_m, p.vertical_sigma_m, p.tilt_sigma_deg * kDegToRad,
      p.tilt_sigma_deg * kDegToRad, p.heading_sigma_deg * kDegToRad;
  return s;
}
}  // namespace

std::vector<Vector6d> drawPoseErrors(std::size_t epochs, const GpsInsNoiseParams& params, Rng& rng) {
  const Vector6d sigma = sigmas(params);
  const double phi = params.tau_s > 0.0 ? std::exp(-params.period_s / params.tau_s) : 0.0;
  const double innovation = std::sqrt(1.0 - phi * phi);
  std::vector<Vector6d> errors;
  errors.reserve(epochs);
  Vector6d e;
  for (int a = 0; a < 6; ++a) e[a] = sigma[a] * rng.gaussian();  // stationary start
  for (std::size_t k = 0; k < epochs; ++k) {
    if (k > 0) {
      for (int a = 0; a < 6; ++a) e[a] = phi * e[a] + innovation * sigma[a] * rng.gaussian();
    }
    errors.push_back(e);
  }
  return errors;
}

Eigen::Matrix<double, 6, 6> poseCovariance(const GpsInsNoiseParams& params) {
  Vector6d var = sigmas(params).array().square();
  const double floor_m2 = 1e-6, floor_rad2 = std::pow(0.001 * kDegToRad, 2);
  for (int a = 0; a < 6; ++a) var[a] = std::max(var[a], a < 3 ? floor_m2 : floor_rad2);
  return var.asDiagonal();
}

Eigen::Isometry3d perturbPose(const Eigen::Isometry3d& T, const Vector6d& e) {
  const Eigen::Matrix3d dR = (Eigen::AngleAxisd(e[5], Eigen::Vector3d::UnitZ()) *
                              Eigen::AngleAxisd(e[4], Eigen::Vector3d::UnitY()) *
                              Eigen::AngleAxisd(e[3], Eigen::Vector3d::UnitX()))
                                 .toRotationMatrix();
  Eigen::Isometry3d out = Eigen::Isometry3d::Identity();
  out.linear() = dR * T.linear();
  out.translation() = T.translation() + e.head<3>();
  return out;
}

double headingOf(const Eigen::Isometry3d& T) {
  const Eigen::Vector3d x = T.linear().col(0);
  return std::atan2(x.y(), x.x());
}

}  // namespace semmap::sim

#include "pipeline/calib/rigid_fit.hpp"

#include <Eigen/Cholesky>
#include <Eigen/SVD>
#include <cassert>
#include <cmath>
#include <limits>

namespace semmap::calib {
namespace {

/// Huber in residual form: the returned value squared is Huber's ρ (times 2), so ordinary
/// least squares on it is the robust fit.
double huberResidual(double r, double k) {
  const double a = std::abs(r);
  if (a <= k) return r;
  return std::copysign(std::sqrt(2.0 * k * a - k * k), r);
}

/// Third singular value of the centred points divided by sqrt(N): the RMS thickness of the set.
double pointSpread(const std::vector<CornerCorrespondence>& c) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& x : c) mean += x.p_lidar;
  mean /= static_cast<double>(c.size());
  Eigen::MatrixXd A(c.size(), 3);
  for (std::size_t i = 0; i < c.size(); ++i) A.row(static_cast<Eigen::Index>(i)) = (c[i].p_lidar - mean).transpose();
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(A);
  return svd.singularValues()[2] / std::sqrt(static_cast<double>(c.size()));
}

}  // namespace

bool RigidFitOptions::isValid(std::string* why) const {
  auto fail = [&](const char* m) {
    if (why) *why = m;
    return false;
  };
  if (!(sigma_floor_m > 0.0)) return fail("sigma_floor_m must be > 0");
  if (!(huber_k > 0.0)) return fail("huber_k must be > 0");
  if (!(min_depth_m >= 0.0)) return fail("min_depth_m must be >= 0");
  if (!(min_spread_m >= 0.0)) return fail("min_spread_m must be >= 0");
  return lm.isValid(why);
}

std::optional<Eigen::Isometry3d> kabsch(const std::vector<Eigen::Vector3d>& from, const std::vector<Eigen::Vector3d>& to,
                                        const std::vector<double>& weights) {
  const std::size_t n = from.size();
  if (n < 3 || to.size() != n || (!weights.empty() && weights.size() != n)) return std::nullopt;
  double wsum = 0.0;
  Eigen::Vector3d mf = Eigen::Vector3d::Zero(), mt = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < n; ++i) {
    const double w = weights.empty() ? 1.0 : weights[i];
    if (!(w >= 0.0) || !from[i].allFinite() || !to[i].allFinite()) return std::nullopt;
    wsum += w;
    mf += w * from[i];
    mt += w * to[i];
  }
  if (!(wsum > 0.0)) return std::nullopt;
  mf /= wsum;
  mt /= wsum;
  Eigen::Matrix3d H = Eigen::Matrix3d::Zero();
  for (std::size_t i = 0; i < n; ++i) {
    const double w = weights.empty() ? 1.0 : weights[i];
    H += w * (from[i] - mf) * (to[i] - mt).transpose();
  }
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(H, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Vector3d s = svd.singularValues();
  // Collinear points leave two singular values at zero: the rotation about the line is free.
  if (!(s[1] > 1e-9 * std::max(s[0], 1e-300))) return std::nullopt;
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  if ((svd.matrixV() * svd.matrixU().transpose()).determinant() < 0) D(2, 2) = -1.0;  // no reflections
  const Eigen::Matrix3d R = svd.matrixV() * D * svd.matrixU().transpose();
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = R;
  T.translation() = mt - R * mf;
  return T;
}

Eigen::Isometry3d applyIncrement(const Eigen::Isometry3d& T, const Eigen::Matrix<double, 6, 1>& delta) {
  Eigen::Isometry3d D = Eigen::Isometry3d::Identity();
  const Eigen::Vector3d w = delta.head<3>();
  const double angle = w.norm();
  if (angle > 0.0) D.linear() = Eigen::AngleAxisd(angle, w / angle).toRotationMatrix();
  D.translation() = delta.tail<3>();
  return T * D;
}

void evaluateResiduals(const std::vector<CornerCorrespondence>& correspondences, const CameraModel& camera,
                       const Eigen::Isometry3d& T_camera_lidar, double min_depth_m, RigidFitResult* result) {
  result->residuals.clear();
  double sum3 = 0.0, sumpx = 0.0;
  int npx = 0;
  result->max_residual_m = 0.0;
  result->max_reprojection_px = 0.0;
  for (const auto& c : correspondences) {
    CornerResidual r;
    r.pose = c.pose;
    r.corner = c.corner;
    const Eigen::Vector3d p = T_camera_lidar * c.p_lidar;
    r.residual_m = (p - c.p_camera).norm();
    Eigen::Vector2d uv_l, uv_c;
    if (camera.project(p, &uv_l, min_depth_m) && camera.project(c.p_camera, &uv_c, min_depth_m)) {
      r.reprojection_px = (uv_l - uv_c).norm();
      sumpx += r.reprojection_px * r.reprojection_px;
      ++npx;
      result->max_reprojection_px = std::max(result->max_reprojection_px, r.reprojection_px);
    } else {
      r.reprojection_px = std::numeric_limits<double>::quiet_NaN();
    }
    sum3 += r.residual_m * r.residual_m;
    result->max_residual_m = std::max(result->max_residual_m, r.residual_m);
    result->residuals.push_back(r);
  }
  result->rms_residual_m = correspondences.empty() ? 0.0 : std::sqrt(sum3 / correspondences.size());
  result->rms_reprojection_px = npx == 0 ? 0.0 : std::sqrt(sumpx / npx);
}

RigidFitResult fitExtrinsic(const std::vector<CornerCorrespondence>& correspondences, const CameraModel& camera,
                            const RigidFitOptions& options) {
  assert(options.isValid());
  assert(camera.isValid());
  RigidFitResult result;
  if (correspondences.size() < 4) {
    result.failure = "need at least 4 corner correspondences, got " + std::to_string(correspondences.size());
    return result;
  }
  result.spread_m = pointSpread(correspondences);
  if (result.spread_m < options.min_spread_m) {
    result.failure = "degenerate corner layout: the corners are nearly coplanar or collinear (spread " +
                     std::to_string(result.spread_m) + " m < " + std::to_string(options.min_spread_m) +
                     " m); add target poses at different distances and angles";
    return result;
  }
  std::vector<Eigen::Vector3d> from, to;
  for (const auto& c : correspondences) {
    from.push_back(c.p_lidar);
    to.push_back(c.p_camera);
  }
  const auto T0 = kabsch(from, to);
  if (!T0) {
    result.failure = "closed-form fit failed: corners collinear or not finite";
    return result;
  }
  result.T_camera_lidar_closed_form = *T0;

  // Whitening of each pair's difference (camera frame): Σ = R Σ_L Rᵀ + Σ_C + σ_floor² I = L Lᵀ,
  // with R from the closed-form start (the covariance barely changes over the refinement).
  std::vector<Eigen::Matrix3d> whiten;
  for (const auto& c : correspondences) {
    const Eigen::Matrix3d R = T0->linear();
    const Eigen::Matrix3d cov = R * c.cov_lidar * R.transpose() + c.cov_camera +
                                options.sigma_floor_m * options.sigma_floor_m * Eigen::Matrix3d::Identity();
    whiten.push_back(cov.llt().matrixL().solve(Eigen::Matrix3d::Identity()));
  }
  // Refine in the camera frame (T = exp(δ) · T0, via the inverse's right increment) so that a
  // rotation increment turns image points about the optical centre, decoupled from translation.
  const Eigen::Isometry3d T0_inv = T0->inverse();
  auto transformOf = [&](const Eigen::VectorXd& x) { return applyIncrement(T0_inv, x.head<6>()).inverse(); };
  auto residuals = [&](const Eigen::VectorXd& x, Eigen::VectorXd& r) {
    const Eigen::Isometry3d T = transformOf(x);
    r.resize(static_cast<Eigen::Index>(correspondences.size() * 3));
    for (std::size_t i = 0; i < correspondences.size(); ++i) {
      const Eigen::Vector3d d = whiten[i] * (T * correspondences[i].p_lidar - correspondences[i].p_camera);
      const double n = d.norm();
      const double scale = n > 0 ? huberResidual(n, options.huber_k) / n : 1.0;
      r.segment<3>(static_cast<Eigen::Index>(3 * i)) = d * scale;
    }
  };
  Eigen::VectorXd x = Eigen::VectorXd::Zero(6);
  result.summary = solveLevenbergMarquardt(residuals, x, options.lm);
  result.T_camera_lidar = transformOf(x);
  evaluateResiduals(correspondences, camera, result.T_camera_lidar, options.min_depth_m, &result);
  result.ok = true;
  return result;
}

}  // namespace semmap::calib

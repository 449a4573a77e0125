#include "pipeline/calib/corner_refine.hpp"

#include <Eigen/Cholesky>
#include <Eigen/SVD>
#include <algorithm>
#include <cassert>
#include <cmath>

namespace semmap::calib {
namespace {

constexpr double kRadToDeg = 180.0 / M_PI;

const Eigen::Vector3d& corner(const TargetCorners& c, int rect, int k) { return c[cornerIndex(rect, k)]; }

Eigen::Vector3d safeNormalized(const Eigen::Vector3d& v) {
  const double n = v.norm();
  return n > 1e-12 ? Eigen::Vector3d(v / n) : Eigen::Vector3d::UnitX();
}

TargetCorners cornersFromVector(const Eigen::VectorXd& x) {
  TargetCorners c;
  for (int i = 0; i < kNumCorners; ++i) c[i] = x.segment<3>(3 * i);
  return c;
}

}  // namespace

bool GeometryTolerances::isValid(std::string* why) const {
  if (!(length_m > 0.0)) {
    if (why) *why = "length_m must be > 0";
    return false;
  }
  if (!(angle_rad > 0.0)) {
    if (why) *why = "angle_rad must be > 0";
    return false;
  }
  return true;
}

Eigen::Isometry3d rectangleFrame(const TargetCorners& c, int rect) {
  const Eigen::Vector3d& tl = corner(c, rect, 0);
  const Eigen::Vector3d& tr = corner(c, rect, 1);
  const Eigen::Vector3d& br = corner(c, rect, 2);
  const Eigen::Vector3d& bl = corner(c, rect, 3);
  const Eigen::Vector3d x = safeNormalized((tr - tl) + (br - bl));
  Eigen::Vector3d y = (tl - bl) + (tr - br);
  y = safeNormalized(y - y.dot(x) * x);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear().col(0) = x;
  T.linear().col(1) = y;
  T.linear().col(2) = x.cross(y);
  T.translation() = 0.25 * (tl + tr + br + bl);
  return T;
}

void appendGeometryResiduals(const TargetCorners& c, const TargetSpec& spec, const GeometryTolerances& tol,
                             std::vector<double>& r) {
  for (int rect = 0; rect < 2; ++rect) {
    const Eigen::Vector2d size = rectangleSize(spec, rect);
    const Eigen::Vector3d& tl = corner(c, rect, 0);
    const Eigen::Vector3d& tr = corner(c, rect, 1);
    const Eigen::Vector3d& br = corner(c, rect, 2);
    const Eigen::Vector3d& bl = corner(c, rect, 3);
    r.push_back(((tr - tl).norm() - size.x()) / tol.length_m);
    r.push_back(((br - bl).norm() - size.x()) / tol.length_m);
    r.push_back(((tl - bl).norm() - size.y()) / tol.length_m);
    r.push_back(((tr - br).norm() - size.y()) / tol.length_m);
    // A parallelogram closes: tl − tr + br − bl = 0 (also forces the four corners coplanar).
    const Eigen::Vector3d closure = tl - tr + br - bl;
    for (int i = 0; i < 3; ++i) r.push_back(closure[i] / tol.length_m);
    r.push_back(safeNormalized(tr - tl).dot(safeNormalized(bl - tl)) / tol.angle_rad);
    r.push_back(safeNormalized(tr - br).dot(safeNormalized(bl - br)) / tol.angle_rad);
  }
  const Eigen::Isometry3d bg = rectangleFrame(c, 0);
  const Eigen::Isometry3d fg = rectangleFrame(c, 1);
  const Eigen::Vector3d offset = bg.linear().transpose() * (fg.translation() - bg.translation());
  r.push_back((offset.x() - spec.foreground_offset_x_m) / tol.length_m);
  r.push_back((offset.y() - spec.foreground_offset_y_m) / tol.length_m);
  r.push_back((offset.z() - spec.standoff_m) / tol.length_m);
  const Eigen::Matrix3d Rb = bg.linear(), Rf = fg.linear();
  r.push_back(Rf.col(0).dot(Rb.col(1)) / tol.angle_rad);
  r.push_back(Rf.col(0).dot(Rb.col(2)) / tol.angle_rad);
  r.push_back(Rf.col(1).dot(Rb.col(2)) / tol.angle_rad);
}

GeometryDeviation geometryDeviation(const TargetCorners& c, const TargetSpec& spec) {
  GeometryDeviation d;
  for (int rect = 0; rect < 2; ++rect) {
    const Eigen::Vector2d size = rectangleSize(spec, rect);
    for (int k = 0; k < 4; ++k) {
      const Eigen::Vector3d& a = corner(c, rect, k);
      const Eigen::Vector3d& next = corner(c, rect, (k + 1) % 4);
      const Eigen::Vector3d& prev = corner(c, rect, (k + 3) % 4);
      const double nominal = (k % 2 == 0) ? size.x() : size.y();  // tl→tr, tr→br, br→bl, bl→tl
      d.max_side_error_m = std::max(d.max_side_error_m, std::abs((next - a).norm() - nominal));
      const double cosang = std::clamp(safeNormalized(next - a).dot(safeNormalized(prev - a)), -1.0, 1.0);
      d.max_angle_error_deg = std::max(d.max_angle_error_deg, std::abs(std::acos(cosang) * kRadToDeg - 90.0));
    }
  }
  const Eigen::Isometry3d bg = rectangleFrame(c, 0);
  const Eigen::Isometry3d fg = rectangleFrame(c, 1);
  const double standoff = bg.linear().col(2).dot(fg.translation() - bg.translation());
  d.standoff_error_m = std::abs(standoff - spec.standoff_m);
  return d;
}

CornerRefineResult refineCorners(const TargetCorners& initial, const TargetSpec& spec,
                                 const CornerMeasurements& measurements, const CornerRefineOptions& options) {
  assert(spec.isValid());
  assert(options.geometry.isValid());
  CornerRefineResult result;
  result.before = geometryDeviation(initial, spec);
  Eigen::VectorXd x(3 * kNumCorners);
  for (int i = 0; i < kNumCorners; ++i) x.segment<3>(3 * i) = initial[i];
  std::vector<double> buffer;
  auto residuals = [&](const Eigen::VectorXd& params, Eigen::VectorXd& r) {
    const TargetCorners c = cornersFromVector(params);
    buffer.clear();
    measurements(c, buffer);
    appendGeometryResiduals(c, spec, options.geometry, buffer);
    r = Eigen::Map<const Eigen::VectorXd>(buffer.data(), static_cast<Eigen::Index>(buffer.size()));
  };
  result.summary = solveLevenbergMarquardt(residuals, x, options.lm);
  result.corners = cornersFromVector(x);
  const Eigen::MatrixXd J = numericJacobian(residuals, x, options.lm.jacobian_step);
  const Eigen::MatrixXd H = J.transpose() * J;
  const double dof = std::max<double>(static_cast<double>(J.rows() - J.cols()), 1.0);
  const double chi2_red = std::max(1.0, 2.0 * result.summary.final_cost / dof);
  const Eigen::MatrixXd cov = H.ldlt().solve(Eigen::MatrixXd::Identity(H.rows(), H.cols())) * chi2_red;
  for (int i = 0; i < kNumCorners; ++i) result.covariance[i] = cov.block<3, 3>(3 * i, 3 * i);
  result.after = geometryDeviation(result.corners, spec);
  return result;
}

}  // namespace semmap::calib

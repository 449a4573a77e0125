#include "pipeline/camera.hpp"

#include <cmath>

namespace semmap {

bool CameraModel::isValid(std::string* why) const {
  auto fail = [&](const char* m) {
    if (why) *why = m;
    return false;
  };
  if (!K.allFinite() || !distortion.allFinite()) return fail("camera matrix or distortion not finite");
  if (K(0, 0) <= 0 || K(1, 1) <= 0) return fail("focal lengths must be positive");
  if (width <= 0 || height <= 0) return fail("image size must be positive");
  return true;
}

bool CameraModel::project(const Eigen::Vector3d& p, Eigen::Vector2d* uv, double min_depth_m) const {
  if (!(p.z() > min_depth_m) || !p.allFinite()) return false;
  double x = p.x() / p.z();
  double y = p.y() / p.z();
  if (!distortion.isZero()) {
    const double k1 = distortion[0], k2 = distortion[1], p1 = distortion[2], p2 = distortion[3], k3 = distortion[4];
    const double r2 = x * x + y * y;
    const double radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3));
    const double xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x);
    const double yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y;
    x = xd;
    y = yd;
  }
  (*uv)[0] = K(0, 0) * x + K(0, 1) * y + K(0, 2);
  (*uv)[1] = K(1, 1) * y + K(1, 2);
  return true;
}

Eigen::Vector3d CameraModel::unproject(const Eigen::Vector2d& uv, double depth_m) const {
  const double y = (uv[1] - K(1, 2)) / K(1, 1);
  const double x = (uv[0] - K(0, 2) - K(0, 1) * y) / K(0, 0);
  return {x * depth_m, y * depth_m, depth_m};
}

bool CameraModel::inFrustum(const Eigen::Vector3d& p, double margin_px, double min_depth_m) const {
  Eigen::Vector2d uv;
  if (!project(p, &uv, min_depth_m)) return false;
  return uv[0] >= -0.5 + margin_px && uv[0] < width - 0.5 - margin_px && uv[1] >= -0.5 + margin_px &&
         uv[1] < height - 0.5 - margin_px;
}

}  // namespace semmap

#include "drivers/sim/primitives.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>

namespace semmap::sim {

Eigen::Vector3d Primitive::toLocal(const Eigen::Vector3d& p_world) const {
  return dirToLocal(p_world - centre);
}

Eigen::Vector3d Primitive::dirToLocal(const Eigen::Vector3d& d) const {
  return {cos_yaw * d.x() + sin_yaw * d.y(), -sin_yaw * d.x() + cos_yaw * d.y(), d.z()};
}

Eigen::Vector3d Primitive::dirToWorld(const Eigen::Vector3d& d) const {
  return {cos_yaw * d.x() - sin_yaw * d.y(), sin_yaw * d.x() + cos_yaw * d.y(), d.z()};
}

Eigen::Vector3d Primitive::boundsMin() const {
  if (shape == Shape::kQuad) {
    Eigen::Vector3d lo = vertex[0];
    for (const auto& v : vertex) lo = lo.cwiseMin(v);
    return lo;
  }
  // Extent of a yaw-rotated box (an ellipsoid lies inside its box).
  const double ex = std::abs(cos_yaw) * half.x() + std::abs(sin_yaw) * half.y();
  const double ey = std::abs(sin_yaw) * half.x() + std::abs(cos_yaw) * half.y();
  return centre - Eigen::Vector3d(ex, ey, half.z());
}

Eigen::Vector3d Primitive::boundsMax() const {
  if (shape == Shape::kQuad) {
    Eigen::Vector3d hi = vertex[0];
    for (const auto& v : vertex) hi = hi.cwiseMax(v);
    return hi;
  }
  const double ex = std::abs(cos_yaw) * half.x() + std::abs(sin_yaw) * half.y();
  const double ey = std::abs(sin_yaw) * half.x() + std::abs(cos_yaw) * half.y();
  return centre + Eigen::Vector3d(ex, ey, half.z());
}

namespace {

Primitive makeOriented(Shape shape, const Eigen::Vector3d& centre, const Eigen::Vector3d& half, double yaw_rad,
                       Material material) {
  assert((half.array() > 0.0).all());
  Primitive p;
  p.shape = shape;
  p.material = material;
  p.centre = centre;
  p.half = half;
  p.cos_yaw = std::cos(yaw_rad);
  p.sin_yaw = std::sin(yaw_rad);
  return p;
}

/// Where a ray (local origin o, direction d) enters and leaves a box's three slabs.
struct Slabs {
  double t_near = -std::numeric_limits<double>::infinity();
  double t_far = std::numeric_limits<double>::infinity();
  int near_axis = -1;  // the axis of the face it enters through
};

std::optional<Slabs> boxSlabs(const Eigen::Vector3d& half, const Eigen::Vector3d& o, const Eigen::Vector3d& d) {
  Slabs s;
  for (int a = 0; a < 3; ++a) {
    if (std::abs(d[a]) < 1e-12) {
      if (std::abs(o[a]) > half[a]) return std::nullopt;  // parallel and outside the slab
      continue;
    }
    double t0 = (-half[a] - o[a]) / d[a];
    double t1 = (half[a] - o[a]) / d[a];
    if (t0 > t1) std::swap(t0, t1);
    if (t0 > s.t_near) {
      s.t_near = t0;
      s.near_axis = a;
    }
    s.t_far = std::min(s.t_far, t1);
    if (s.t_near > s.t_far) return std::nullopt;
  }
  if (s.near_axis < 0) return std::nullopt;
  return s;
}

/// Local normal of the box face a ray with local direction `d` enters through across `axis`.
Eigen::Vector3d entryNormal(const Eigen::Vector3d& d, int axis) {
  Eigen::Vector3d n = Eigen::Vector3d::Zero();
  n[axis] = d[axis] > 0 ? -1.0 : 1.0;
  return n;
}

/// Where a ray (origin o, direction d, both scaled so that the ellipsoid is the unit sphere)
/// enters and leaves it; t is unchanged by the scaling.
struct SphereSpan {
  double t_in, t_out;
};
std::optional<SphereSpan> unitSphereSpan(const Eigen::Vector3d& o, const Eigen::Vector3d& d) {
  const double a = d.squaredNorm(), b = o.dot(d), c = o.squaredNorm() - 1.0;
  const double disc = b * b - a * c;
  if (disc < 0.0) return std::nullopt;
  const double root = std::sqrt(disc);
  return SphereSpan{(-b - root) / a, (-b + root) / a};
}

/// Texture coordinates of a box's local point `p` on the face across `axis`.
Eigen::Vector2d boxUv(const Primitive& box, const Eigen::Vector3d& p, int axis) {
  const double z_world = box.centre.z() + p.z();
  switch (axis) {
    case 0: return {p.y(), z_world};
    case 1: return {p.x() + box.u_offset, z_world};
    default: return {p.x() + box.u_offset, p.y()};
  }
}

std::optional<Hit> intersectBox(const Primitive& box, const Ray& ray, double t_min, double t_max) {
  const Eigen::Vector3d o = box.toLocal(ray.origin);
  const Eigen::Vector3d d = box.dirToLocal(ray.dir);
  const auto slabs = boxSlabs(box.half, o, d);
  if (!slabs || slabs->t_near <= t_min || slabs->t_near >= t_max) return std::nullopt;
  const int axis = slabs->near_axis;
  Hit hit;
  hit.t = slabs->t_near;
  const Eigen::Vector3d n_local = entryNormal(d, axis);
  hit.face = 2 * axis + (n_local[axis] > 0 ? 0 : 1);
  hit.normal = box.dirToWorld(n_local);
  hit.uv = boxUv(box, o + hit.t * d, axis);
  return hit;
}

std::optional<Hit> intersectEllipsoid(const Primitive& e, const Ray& ray, double t_min, double t_max) {
  // Scale the local frame so the ellipsoid becomes the unit sphere; t is unchanged by it.
  const Eigen::Vector3d o = e.toLocal(ray.origin).cwiseQuotient(e.half);
  const Eigen::Vector3d d = e.dirToLocal(ray.dir).cwiseQuotient(e.half);
  if (o.squaredNorm() <= 1.0) return std::nullopt;  // origin inside
  const auto span = unitSphereSpan(o, d);
  if (!span) return std::nullopt;
  const double t = span->t_in;
  if (t <= t_min || t >= t_max) return std::nullopt;
  Hit hit;
  hit.t = t;
  const Eigen::Vector3d p_unit = o + t * d;
  hit.normal = e.dirToWorld(p_unit.cwiseQuotient(e.half)).normalized();
  hit.uv = {std::atan2(p_unit.y(), p_unit.x()) * e.half.x(), p_unit.z() * e.half.z()};
  return hit;
}

/// Box ∩ ellipsoid: the ray enters at the later of the two entries if that is before both exits.
std::optional<Hit> intersectRoundedBox(const Primitive& rb, const Ray& ray, double t_min, double t_max) {
  const Eigen::Vector3d o = rb.toLocal(ray.origin);
  const Eigen::Vector3d d = rb.dirToLocal(ray.dir);
  const auto slabs = boxSlabs(rb.half, o, d);
  if (!slabs) return std::nullopt;
  const double t_near = slabs->t_near, t_far = slabs->t_far;
  const Eigen::Vector3d radii = rb.rounding * rb.half;
  const auto sphere = unitSphereSpan(o.cwiseQuotient(radii), d.cwiseQuotient(radii));
  if (!sphere) return std::nullopt;
  const double e0 = sphere->t_in;
  const double t_in = std::max(t_near, e0), t_out = std::min(t_far, sphere->t_out);
  if (t_in > t_out || t_in <= t_min || t_in >= t_max) return std::nullopt;
  Hit hit;
  hit.t = t_in;
  const Eigen::Vector3d p = o + t_in * d;
  Eigen::Vector3d n_local;
  int axis = slabs->near_axis;
  if (t_near >= e0) {
    n_local = entryNormal(d, axis);
  } else {
    n_local = p.cwiseQuotient(radii.cwiseProduct(radii)).normalized();
    axis = 0;  // the box face whose plane the point is nearest, relative to the half extents
    for (int a = 1; a < 3; ++a)
      if (std::abs(p[a]) / rb.half[a] > std::abs(p[axis]) / rb.half[axis]) axis = a;
  }
  hit.face = 2 * axis + (p[axis] > 0 ? 0 : 1);
  hit.normal = rb.dirToWorld(n_local);
  hit.uv = boxUv(rb, p, axis);
  return hit;
}

std::optional<Hit> intersectQuad(const Primitive& q, const Ray& ray, double t_min, double t_max) {
  const double denom = q.normal.dot(ray.dir);
  if (std::abs(denom) < 1e-12) return std::nullopt;
  const double t = q.normal.dot(q.vertex[0] - ray.origin) / denom;
  if (t <= t_min || t >= t_max) return std::nullopt;
  const Eigen::Vector3d p = ray.at(t);
  for (int k = 0; k < 4; ++k) {
    const Eigen::Vector3d& a = q.vertex[k];
    const Eigen::Vector3d& b = q.vertex[(k + 1) % 4];
    if ((b - a).cross(p - a).dot(q.normal) < 0.0) return std::nullopt;
  }
  Hit hit;
  hit.t = t;
  hit.normal = denom < 0.0 ? q.normal : Eigen::Vector3d(-q.normal);
  const Eigen::Vector3d r = p - q.vertex[0];
  hit.uv = q.uv0 + Eigen::Vector2d(r.dot(q.u_axis), r.dot(q.v_axis));
  return hit;
}

}  // namespace

Primitive makeBox(const Eigen::Vector3d& centre, const Eigen::Vector3d& half, double yaw_rad, Material material) {
  return makeOriented(Shape::kBox, centre, half, yaw_rad, material);
}

Primitive makeEllipsoid(const Eigen::Vector3d& centre, const Eigen::Vector3d& radii, double yaw_rad,
                        Material material) {
  return makeOriented(Shape::kEllipsoid, centre, radii, yaw_rad, material);
}

Primitive makeRoundedBox(const Eigen::Vector3d& centre, const Eigen::Vector3d& half, double yaw_rad, Material material,
                         double rounding) {
  assert(rounding > 1.0);
  Primitive p = makeOriented(Shape::kRoundedBox, centre, half, yaw_rad, material);
  p.rounding = rounding;
  return p;
}

Primitive makeQuad(const std::array<Eigen::Vector3d, 4>& vertices, Material material, const Eigen::Vector3d& u_axis,
                   const Eigen::Vector3d& v_axis, const Eigen::Vector2d& uv0) {
  Primitive q;
  q.shape = Shape::kQuad;
  q.material = material;
  q.vertex = vertices;
  // Newell's normal: robust for any planar polygon, oriented by the vertex order.
  Eigen::Vector3d n = Eigen::Vector3d::Zero();
  for (int k = 0; k < 4; ++k) n += vertices[k].cross(vertices[(k + 1) % 4]);
  assert(n.norm() > 1e-12);
  q.normal = n.normalized();
  q.u_axis = u_axis;
  q.v_axis = v_axis;
  q.uv0 = uv0;
  const Eigen::Vector3d lo = q.boundsMin(), hi = q.boundsMax();
  q.centre = 0.5 * (lo + hi);
  return q;
}

std::optional<Hit> intersect(const Primitive& primitive, const Ray& ray, double t_min, double t_max) {
  switch (primitive.shape) {
    case Shape::kQuad: return intersectQuad(primitive, ray, t_min, t_max);
    case Shape::kBox: return intersectBox(primitive, ray, t_min, t_max);
    case Shape::kEllipsoid: return intersectEllipsoid(primitive, ray, t_min, t_max);
    case Shape::kRoundedBox: return intersectRoundedBox(primitive, ray, t_min, t_max);
  }
  return std::nullopt;
}

}  // namespace semmap::sim

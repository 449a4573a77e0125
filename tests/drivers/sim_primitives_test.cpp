#include "drivers/sim/primitives.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "drivers/sim/random.hpp"

namespace semmap::sim {
namespace {

Ray rayFrom(const Eigen::Vector3d& origin, const Eigen::Vector3d& towards) {
  return {origin, (towards - origin).normalized()};
}

TEST(SimPrimitives, AxisAlignedBoxEntryPointNormalAndFace) {
  const Primitive box = makeBox({10, 0, 1}, {1, 2, 1}, 0.0, Material::kBrick);
  const auto hit = intersect(box, rayFrom({0, 0, 1}, {10, 0, 1}), 0.0, 100.0);
  ASSERT_TRUE(hit);
  EXPECT_NEAR(hit->t, 9.0, 1e-12);
  EXPECT_TRUE(hit->normal.isApprox(Eigen::Vector3d(-1, 0, 0)));
  EXPECT_EQ(hit->face, 1);  // -x face
  EXPECT_FALSE(intersect(box, rayFrom({0, 0, 1}, {-10, 0, 1}), 0.0, 100.0)) << "behind the ray";
  EXPECT_FALSE(intersect(box, rayFrom({0, 0, 1}, {10, 0, 1}), 0.0, 8.5)) << "beyond t_max";
  EXPECT_FALSE(intersect(box, rayFrom({10, 0, 1}, {20, 0, 1}), 0.0, 100.0)) << "origin inside";
}

TEST(SimPrimitives, RotatedBoxMatchesItsLocalFrame) {
  const double yaw = 0.7;
  const Primitive box = makeBox({5, 5, 2}, {3, 1, 2}, yaw, Material::kConcrete);
  // A ray along the box's local -y axis towards its centre enters through the +y face at
  // distance (start - half.y).
  const Eigen::Vector3d local_y(-std::sin(yaw), std::cos(yaw), 0.0);
  const Eigen::Vector3d origin = Eigen::Vector3d(5, 5, 2) + 10.0 * local_y;
  const auto hit = intersect(box, {origin, -local_y}, 0.0, 100.0);
  ASSERT_TRUE(hit);
  EXPECT_NEAR(hit->t, 9.0, 1e-9);
  EXPECT_TRUE(hit->normal.isApprox(local_y, 1e-9));
  EXPECT_EQ(hit->face, 2);
  // Bounds enclose every corner.
  const Eigen::Vector3d lo = box.boundsMin(), hi = box.boundsMax();
  for (double sx : {-1.0, 1.0}) {
    for (double sy : {-1.0, 1.0}) {
      const Eigen::Vector3d c = box.centre + box.dirToWorld(Eigen::Vector3d(3 * sx, 1 * sy, 0));
      EXPECT_TRUE((c.array() >= lo.array() - 1e-9).all() && (c.array() <= hi.array() + 1e-9).all());
    }
  }
}

TEST(SimPrimitives, LocalFrameRoundTrip) {
  const Primitive box = makeBox({1, 2, 3}, {1, 1, 1}, -2.1, Material::kBrick);
  const Eigen::Vector3d d(0.3, -0.8, 0.2);
  EXPECT_TRUE(box.dirToWorld(box.dirToLocal(d)).isApprox(d, 1e-12));
  EXPECT_TRUE(box.toLocal(box.centre).isZero(1e-12));
}

TEST(SimPrimitives, EllipsoidHitLiesOnItsSurface) {
  const Primitive e = makeEllipsoid({0, 0, 1}, {2, 1, 0.5}, 0.4, Material::kFoliage);
  Rng rng(3);
  int hits = 0;
  for (int i = 0; i < 500; ++i) {
    const Eigen::Vector3d origin(rng.uniform(-10, 10), rng.uniform(-10, 10), rng.uniform(-3, 5));
    const Eigen::Vector3d target(rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(0.5, 1.5));
    const Ray ray = rayFrom(origin, target);
    const auto hit = intersect(e, ray, 0.0, 100.0);
    if (!hit) continue;
    ++hits;
    const Eigen::Vector3d q = e.toLocal(ray.at(hit->t)).cwiseQuotient(e.half);
    EXPECT_NEAR(q.norm(), 1.0, 1e-9);
    EXPECT_LT(hit->normal.dot(ray.dir), 0.0) << "normal faces the ray";
  }
  EXPECT_GT(hits, 100);
}

/// Box ∩ ellipsoid: flat where the ellipsoid contains the face, on the ellipsoid at the edges
/// and corners, never outside either; a ray that would clip a corner of the box misses.
TEST(SimPrimitives, RoundedBoxIsFlatInTheMiddleAndCurvedAtItsEdges) {
  const Eigen::Vector3d half(2.0, 0.9, 0.4);
  const double k = 1.25;
  const Primitive car = makeRoundedBox({0, 0, 1}, half, 0.3, Material::kVehicleBody, k);
  const Primitive box = makeBox({0, 0, 1}, half, 0.3, Material::kVehicleBody);
  // Face centre: as the box.
  const Eigen::Vector3d side = car.centre + car.dirToWorld({0, 5, 0});
  const auto flat = intersect(car, rayFrom(side, car.centre), 0.0, 100.0);
  const auto flat_box = intersect(box, rayFrom(side, car.centre), 0.0, 100.0);
  ASSERT_TRUE(flat && flat_box);
  EXPECT_NEAR(flat->t, flat_box->t, 1e-9);
  EXPECT_EQ(flat->face, flat_box->face);
  EXPECT_TRUE(flat->normal.isApprox(flat_box->normal, 1e-9));
  // Rays aimed at points near the top edge of the side: entered later than the box, on the
  // ellipsoid, inside the box, with a normal tilted up from the side's; the face is the side's or,
  // nearer the top, the roof's.
  Rng rng(3);
  int curved = 0;
  for (int i = 0; i < 500; ++i) {
    const Eigen::Vector3d target_local(rng.uniform(-1.0, 1.0), 0.0, rng.uniform(0.2, 0.39));
    const Eigen::Vector3d target = car.centre + car.dirToWorld(target_local);
    const Ray ray = rayFrom(target + car.dirToWorld({0, 5, 0}), target);
    const auto hr = intersect(car, ray, 0.0, 100.0);
    const auto hb = intersect(box, ray, 0.0, 100.0);
    ASSERT_TRUE(hb);
    if (!hr) continue;
    EXPECT_GE(hr->t, hb->t - 1e-9);
    const Eigen::Vector3d p = car.toLocal(ray.at(hr->t));
    EXPECT_TRUE((p.cwiseAbs().array() <= half.array() + 1e-9).all());
    const double e = p.cwiseQuotient(k * half).squaredNorm();
    EXPECT_LE(e, 1.0 + 1e-9);
    if (hr->t > hb->t + 1e-6) {
      ++curved;
      EXPECT_NEAR(e, 1.0, 1e-9) << "a point not on the box's face lies on the ellipsoid";
      EXPECT_GT(car.dirToLocal(hr->normal).z(), 0.0);
      EXPECT_TRUE(hr->face == 2 || hr->face == 4) << hr->face;  // +y, or +z high on the curve
    }
  }
  EXPECT_GT(curved, 100);
  // Straight at a box corner: the rounding cut it off.
  const Eigen::Vector3d corner = car.centre + car.dirToWorld(half * 0.99);
  const Eigen::Vector3d outside = corner + car.dirToWorld({0, 5, 0});
  const auto at_corner = intersect(car, rayFrom(outside, corner), 0.0, 100.0);
  EXPECT_TRUE(intersect(box, rayFrom(outside, corner), 0.0, 100.0));
  EXPECT_FALSE(at_corner && at_corner->t < (outside - corner).norm()) << "the corner is outside the ellipsoid";
}

TEST(SimPrimitives, QuadInsideTestAndTextureFrame) {
  // A trapezoid on z = 0.1, counter-clockwise from above.
  const Primitive q = makeQuad({Eigen::Vector3d(0, 0, 0.1), Eigen::Vector3d(4, 0, 0.1), Eigen::Vector3d(4, 3, 0.1),
                                Eigen::Vector3d(0, 2, 0.1)},
                               Material::kPavement, Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY(), {100.0, 5.0});
  EXPECT_TRUE(q.normal.isApprox(Eigen::Vector3d::UnitZ()));
  const auto hit = intersect(q, {{1, 1, 5}, {0, 0, -1}}, 0.0, 100.0);
  ASSERT_TRUE(hit);
  EXPECT_NEAR(hit->t, 4.9, 1e-12);
  EXPECT_TRUE(hit->uv.isApprox(Eigen::Vector2d(101.0, 6.0)));
  EXPECT_FALSE(intersect(q, {{1, 2.5, 5}, {0, 0, -1}}, 0.0, 100.0)) << "outside the slanted edge";
  EXPECT_TRUE(intersect(q, {{3.5, 2.5, 5}, {0, 0, -1}}, 0.0, 100.0)) << "inside near the wide end";
  const auto below = intersect(q, {{1, 1, -5}, {0, 0, 1}}, 0.0, 100.0);
  ASSERT_TRUE(below) << "quads are two-sided";
  EXPECT_TRUE(below->normal.isApprox(Eigen::Vector3d(0, 0, -1)));
}

}  // namespace
}  // namespace semmap::sim

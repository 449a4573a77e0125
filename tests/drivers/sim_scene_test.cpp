#include "drivers/sim/scene.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "drivers/sim/random.hpp"
#include "drivers/sim/street_scene.hpp"

namespace semmap::sim {
namespace {

TEST(SimScene, EmptySceneStillHasTheBackgroundPlane) {
  const Scene scene({});
  ASSERT_EQ(scene.size(), 1u);
  RayScratch scratch;
  const auto down = scene.intersect({{0, 0, 2}, {0, 0, -1}}, 0.0, 100.0, scratch);
  ASSERT_TRUE(down);
  EXPECT_EQ(down->primitive, scene.fieldIndex());
  EXPECT_EQ(scene.primitive(down->primitive).material, Material::kField);
  EXPECT_FALSE(scene.intersect({{0, 0, 2}, {0, 0, 1}}, 0.0, 100.0, scratch)) << "up into the sky";
}

TEST(SimScene, SplitsFlatGroundFromObjects) {
  std::vector<Primitive> prims;
  prims.push_back(makeQuad({Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(4, 0, 0), Eigen::Vector3d(4, 4, 0),
                            Eigen::Vector3d(0, 4, 0)},
                           Material::kTarmac, Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY(), {0, 0}));
  prims.push_back(makeBox({2, 2, 5}, {1, 1, 5}, 0.0, Material::kBrick));
  const Scene scene(std::move(prims));
  EXPECT_EQ(scene.groundLayerSize(), 1u);
  EXPECT_NEAR(scene.topZ(), 10.0, 1e-12);
}

/// The index must find exactly what testing every primitive finds, for rays of every kind
/// (lidar-like from a car, camera-like, steep, grazing, from outside the grid).
TEST(SimScene, IndexAgreesWithBruteForceOnAStreet) {
  StreetSceneParams params;
  params.seed = 11;
  params.s_begin_m = -60;
  params.s_end_m = 120;
  const StreetScene street(params);
  const Scene& scene = street.scene();
  Rng rng(5);
  RayScratch scratch;
  int hits = 0;
  for (int i = 0; i < 6000; ++i) {
    const CentrelinePoint c = street.centreline().at(rng.uniform(-60, 120));
    Eigen::Vector3d origin;
    if (i % 3 == 2) {  // from anywhere, including far outside
      origin = Eigen::Vector3d(c.position.x() + rng.uniform(-150, 150), c.position.y() + rng.uniform(-150, 150),
                               rng.uniform(0.2, 40));
    } else {
      const Eigen::Vector2d xy = c.offset(rng.uniform(-5, 5));
      origin = Eigen::Vector3d(xy.x(), xy.y(), rng.uniform(0.3, 3.0));
    }
    const double az = rng.uniform(-M_PI, M_PI), el = rng.uniform(-0.6, 0.3);
    const Ray ray{origin, Eigen::Vector3d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el))};
    const auto fast = scene.intersect(ray, 0.0, 150.0, scratch);
    const auto slow = scene.intersectBruteForce(ray, 0.0, 150.0);
    ASSERT_EQ(fast.has_value(), slow.has_value()) << "ray " << i;
    if (!fast) continue;
    ++hits;
    // The same distance; the primitive may differ only where two surfaces touch (equal t).
    EXPECT_NEAR(fast->t, slow->t, 1e-9) << "ray " << i;
  }
  EXPECT_GT(hits, 3000);
}

}  // namespace
}  // namespace semmap::sim

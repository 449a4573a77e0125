#include "drivers/sim/materials.hpp"

#include <gtest/gtest.h>

#include <set>

#include "drivers/sim/random.hpp"
#include "drivers/sim/street_scene.hpp"

namespace semmap::sim {
namespace {

TEST(SimMaterials, EveryLeafClassHasAMaterialAndEveryMaterialALeaf) {
  const ClassSet& set = ClassSet::defaultSet();
  std::set<ClassId> produced;
  for (int m = 0; m < kNumMaterials; ++m) {
    const ClassId id = materialClass(static_cast<Material>(m));
    ASSERT_TRUE(set.contains(id));
    EXPECT_TRUE(set.info(id).is_leaf) << set.info(id).name;
    produced.insert(id);
  }
  for (ClassId leaf : set.leaves()) EXPECT_TRUE(produced.count(leaf)) << set.info(leaf).name;
  EXPECT_EQ(materialClass(Material::kKerb), *set.find("pavement"));
  EXPECT_EQ(materialClass(Material::kBark), *set.find("foliage"));
  EXPECT_EQ(materialClass(Material::kField), *set.find("grass"));
}

/// Samples every surface a few hundred rays see in a street: colours and reflectivities in
/// range, and the per-class mean colours ordered the way real ones are.
TEST(SimMaterials, SurfacesOfAStreetAreInRangeAndDistinct) {
  StreetSceneParams params;
  params.seed = 4;
  params.s_begin_m = -50;
  params.s_end_m = 300;
  const StreetScene street(params);
  const Scene& scene = street.scene();
  Rng rng(8);
  RayScratch scratch;
  std::vector<Eigen::Vector3d> sum(kNumMaterials, Eigen::Vector3d::Zero());
  std::vector<int> count(kNumMaterials, 0);
  for (int i = 0; i < 40000; ++i) {
    const Eigen::Vector2d xy = street.centreline().at(rng.uniform(-40, 290)).offset(rng.uniform(-3, 3));
    const double az = rng.uniform(-M_PI, M_PI), el = rng.uniform(-0.5, 0.25);
    const Ray ray{{xy.x(), xy.y(), 1.7}, {std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el)}};
    const auto hit = scene.intersect(ray, 0.0, 80.0, scratch);
    if (!hit) continue;
    const Primitive& prim = scene.primitive(hit->primitive);
    const SurfaceSample s = sampleSurface(prim, *hit, ray.at(hit->t), hit->t / 720.0, street.textureSeed());
    ASSERT_TRUE((s.albedo.array() >= 0.0f).all() && (s.albedo.array() <= 1.0f).all());
    ASSERT_GE(s.reflectivity, 0.0f);
    ASSERT_LE(s.reflectivity, 1.0f);
    ASSERT_GE(s.gloss, 0.0f);
    ASSERT_LE(s.gloss, 1.0f);
    sum[static_cast<int>(prim.material)] += s.albedo.cast<double>();
    ++count[static_cast<int>(prim.material)];
  }
  auto mean = [&](Material m) {
    EXPECT_GT(count[static_cast<int>(m)], 20) << "material " << static_cast<int>(m) << " rarely seen";
    return Eigen::Vector3d(sum[static_cast<int>(m)] / std::max(1, count[static_cast<int>(m)]));
  };
  const Eigen::Vector3d tarmac = mean(Material::kTarmac), pavement = mean(Material::kPavement),
                        grass = mean(Material::kGrass), brick = mean(Material::kBrick),
                        concrete = mean(Material::kConcrete), render = mean(Material::kRender);
  EXPECT_LT(tarmac.sum(), pavement.sum()) << "tarmac is darker than paving";
  EXPECT_GT(grass.y(), grass.x() + 0.05) << "grass is green";
  EXPECT_GT(brick.x(), brick.z() + 0.15) << "brick is red";
  EXPECT_LT(std::abs(concrete.x() - concrete.z()), 0.08) << "concrete is grey";
  EXPECT_GT(render.sum(), concrete.sum()) << "render is pale";
}

TEST(SimMaterials, LaneMarkingsAreBrightAndReflective) {
  Primitive road = makeQuad({Eigen::Vector3d(0, -5, 0), Eigen::Vector3d(20, -5, 0), Eigen::Vector3d(20, 5, 0),
                             Eigen::Vector3d(0, 5, 0)},
                            Material::kTarmac, Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY(), {0.0, -5.0});
  road.tint = Eigen::Vector3f::Constant(0.3f);
  road.material_params = {3.2f, 0.0f, 3.0f, 6.0f};  // bay line at d = 3.2, dashes 3 m every 9 m
  auto sampleAt = [&](double s, double d) {
    const Ray ray{{s, d, 2.0}, {0, 0, -1}};
    const auto hit = intersect(road, ray, 0.0, 10.0);
    EXPECT_TRUE(hit);
    return sampleSurface(road, *hit, ray.at(hit->t), 0.005, 1);
  };
  const SurfaceSample dash = sampleAt(1.5, 0.0), gap = sampleAt(6.0, 0.0), bay = sampleAt(12.0, 3.2),
                      plain = sampleAt(12.0, 1.5);
  EXPECT_GT(dash.albedo.mean(), 0.55f);
  EXPECT_LT(gap.albedo.mean(), 0.45f);
  EXPECT_GT(bay.albedo.mean(), 0.55f);
  EXPECT_LT(plain.albedo.mean(), 0.45f);
  EXPECT_GT(dash.reflectivity, plain.reflectivity + 0.2f);
}

/// Far away (a large footprint) a texture shows its average instead of aliasing: the filtered
/// value matches the mean of the fine pattern over the same area.
TEST(SimMaterials, FootprintFilteringPreservesTheMean) {
  Primitive wall = makeBox({0, 5, 5}, {10, 0.5, 5}, 0.0, Material::kBrick);
  wall.tint = Eigen::Vector3f(0.56f, 0.26f, 0.18f);
  wall.u_offset = 10.0;
  wall.material_params = {3.0f, 0.0f, 0.0f, 0.0f};  // no windows
  Eigen::Vector3d fine = Eigen::Vector3d::Zero(), coarse = Eigen::Vector3d::Zero();
  int n = 0;
  for (double x = -4.0; x < 4.0; x += 0.0173) {
    for (double z = 2.0; z < 4.0; z += 0.0131, ++n) {
      const Ray ray{{x, 0, z}, {0, 1, 0}};
      const auto hit = intersect(wall, ray, 0.0, 10.0);
      ASSERT_TRUE(hit);
      fine += sampleSurface(wall, *hit, ray.at(hit->t), 0.0, 3).albedo.cast<double>();
      coarse += sampleSurface(wall, *hit, ray.at(hit->t), 1.0, 3).albedo.cast<double>();
    }
  }
  fine /= n;
  coarse /= n;
  EXPECT_LT((fine - coarse).norm(), 0.05) << "fine " << fine.transpose() << " vs filtered " << coarse.transpose();
}

}  // namespace
}  // namespace semmap::sim

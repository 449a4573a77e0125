#include "drivers/sim/street_scene.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <set>

namespace semmap::sim {
namespace {

StreetSceneParams streetParams(std::uint64_t seed, double length_m = 400.0) {
  StreetSceneParams p;
  p.seed = seed;
  p.s_begin_m = -100;
  p.s_end_m = length_m;
  p.start_heading_rad = 0.4;
  return p;
}

/// Road coordinates (s, d) of a world point, by dense search along the centreline.
Eigen::Vector2d roadCoordinates(const Centreline& line, const Eigen::Vector2d& p) {
  double best_s = line.begin_m(), best = 1e18;
  for (double s = line.begin_m(); s <= line.end_m(); s += 0.25) {
    const double d2 = (line.at(s).position - p).squaredNorm();
    if (d2 < best) {
      best = d2;
      best_s = s;
    }
  }
  const CentrelinePoint c = line.at(best_s);
  return {best_s, (p - c.position).dot(c.left())};
}

bool samePrimitives(const Scene& a, const Scene& b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i) {
    const Primitive &x = a.primitive(i), &y = b.primitive(i);
    if (x.shape != y.shape || x.material != y.material || x.instance != y.instance || x.tint != y.tint ||
        x.centre != y.centre || x.half != y.half || x.vertex != y.vertex || x.material_params != y.material_params) {
      return false;
    }
  }
  return true;
}

class SimStreetScene : public ::testing::TestWithParam<std::uint64_t> {};

TEST_P(SimStreetScene, IsDeterministicForASeed) {
  const StreetScene a(streetParams(GetParam(), 150)), b(streetParams(GetParam(), 150));
  EXPECT_TRUE(samePrimitives(a.scene(), b.scene()));
  EXPECT_EQ(a.textureSeed(), b.textureSeed());
  const StreetScene c(streetParams(GetParam() + 1000, 150));
  EXPECT_FALSE(samePrimitives(a.scene(), c.scene()));
}

TEST_P(SimStreetScene, HasEveryMaterialWithinAFewHundredMetres) {
  const StreetScene street(streetParams(GetParam()));
  std::set<Material> seen;
  for (const Primitive& p : street.scene().primitives()) seen.insert(p.material);
  EXPECT_EQ(seen.size(), static_cast<std::size_t>(kNumMaterials)) << "materials present: " << seen.size();
  const StreetStats& s = street.stats();
  EXPECT_GT(s.buildings, 10u);
  EXPECT_GT(s.vehicles, 10u);
  EXPECT_GT(s.bushes, 3u);
  EXPECT_GT(s.ground_strips, 100u);
}

TEST_P(SimStreetScene, ObjectsStayOffTheCarriagewayAndCarsStayOnIt) {
  const StreetScene street(streetParams(GetParam(), 250));
  const RoadProfile& road = street.road();
  for (const Primitive& p : street.scene().primitives()) {
    if (p.shape == Shape::kQuad) continue;
    const Eigen::Vector2d sd = roadCoordinates(street.centreline(), p.centre.head<2>());
    if (sd.x() <= street.centreline().begin_m() + 1 || sd.x() >= street.centreline().end_m() - 1) continue;
    const int side = sd.y() > 0 ? 1 : -1;
    const double d = std::abs(sd.y());
    const bool is_vehicle = p.material == Material::kVehicleBody || p.material == Material::kVehicleCabin ||
                            p.material == Material::kTyre;
    if (is_vehicle) {
      // Parked in the parking strip of a side that has one, clear of the driving lanes.
      EXPECT_GT(side > 0 ? road.parking_left_m : road.parking_right_m, 0.0);
      EXPECT_GT(d, road.lane_width_m);
      EXPECT_LT(d, road.kerbOffset_m(side));
      if (p.material == Material::kVehicleBody) {
        EXPECT_GE(d - p.half.y(), road.lane_width_m) << "reaches into the lane at s=" << sd.x();
        EXPECT_LE(d + p.half.y(), road.kerbOffset_m(side)) << "overlaps the kerb at s=" << sd.x();
      }
    } else if (p.boundsMin().z() > 1.9) {
      // Tree crowns may overhang the pavement and parking strips (people and cars pass below),
      // never our driving lane.
      if (side > 0) {
        EXPECT_GT(d - std::max(p.half.x(), p.half.y()), road.lane_width_m) << "over our lane";
      }
    } else {
      // Buildings, walls and plants stand behind the kerb and at least part of the pavement;
      // street trees' trunks stand in the pavement. Boxes lie along the street (local y across
      // it); plants are round-ish.
      const double extent = p.shape == Shape::kBox ? p.half.y() : std::max(p.half.x(), p.half.y());
      const double behind_kerb = p.material == Material::kBark ? 0.3 : 1.0;
      EXPECT_GT(d - extent, road.kerbOffset_m(side) + behind_kerb)
          << "material " << static_cast<int>(p.material) << " at s=" << sd.x() << " d=" << sd.y();
    }
  }
}

TEST(SimStreetSceneRoad, CrossSectionIsPlausible) {
  for (std::uint64_t seed = 1; seed <= 20; ++seed) {
    const StreetScene street(streetParams(seed, 50));
    const RoadProfile& r = street.road();
    EXPECT_GE(r.lane_width_m, 2.8);
    EXPECT_LE(r.lane_width_m, 3.7);
    EXPECT_GT(r.parking_left_m, 0.0) << "our side always has parked cars";
    EXPECT_GT(r.kerb_height_m, 0.05);
    EXPECT_LT(r.kerb_height_m, 0.2);
    EXPECT_DOUBLE_EQ(street.drivingLaneOffset_m(), 0.5 * r.lane_width_m);
  }
}

INSTANTIATE_TEST_SUITE_P(Seeds, SimStreetScene, ::testing::Values(1u, 2u, 9u));

}  // namespace
}  // namespace semmap::sim

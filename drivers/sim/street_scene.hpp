#pragma once
// The procedural street: centreline, road cross-section, road-side bands and objects, built
// into a ray-castable Scene for a seed.
//
// Road coordinates: s [m] along the centreline, d [m] to its left. Traffic keeps left (the
// default origin is in Oxford), so the driving lane is d ∈ (0, lane_width). Cross-section on
// each side, from the centreline out:
//   tarmac lane | parking strip (parked cars) | kerb (raised by kerb_height) | pavement |
//   verge: none, grass or a dirt path between grass margins | frontage lots
// The road-side bands change every 25–60 m ("sections"); frontages are lots of 9–24 m: a
// building of brick, natural stone, concrete and glass or render, or a garden (lawn, bushes,
// trees, a hedge or low wall, maybe a building set back). Section and lot kinds are dealt from
// shuffled decks, so every kind recurs within a short distance on each side.
#include <cstdint>
#include <memory>

#include "drivers/sim/centreline.hpp"
#include "drivers/sim/scene.hpp"

namespace semmap::sim {

struct StreetSceneParams {
  std::uint64_t seed = 1;
  double s_begin_m = -100.0;          // street extent in arc length [m]; the drive starts at s = 0
  double s_end_m = 100.0;
  double start_heading_rad = 0.0;     // heading of the street at s = 0 (from east towards north)
  double curviness = 0.5;             // probability that a centreline section bends, [0, 1]
  double chunk_m = 4.0;               // ground strips are at most this long along s [m]
};

/// The road's cross-section (constant along a street).
struct RoadProfile {
  double lane_width_m = 3.2;
  double parking_left_m = 2.1;   // 0: no parking strip on that side
  double parking_right_m = 0.0;
  double gutter_m = 0.25;        // tarmac between the parking strip (or lane) and the kerb
  double kerb_height_m = 0.12;
  /// |d| of the kerb on side +1 (left) or -1 (right).
  double kerbOffset_m(int side) const {
    return lane_width_m + (side > 0 ? parking_left_m : parking_right_m) + gutter_m;
  }
};

struct StreetStats {
  std::size_t buildings = 0, vehicles = 0, bushes = 0, trees = 0, low_walls = 0, ground_strips = 0;
};

class StreetScene {
 public:
  /// Generates the street. Precondition: s_begin_m <= 0 <= s_end_m, s_begin_m < s_end_m.
  explicit StreetScene(const StreetSceneParams& params);

  const Centreline& centreline() const { return *centreline_; }
  const Scene& scene() const { return *scene_; }
  const RoadProfile& road() const { return road_; }
  const StreetStats& stats() const { return stats_; }
  /// Seed of the procedural textures (per-object variation derives from it).
  std::uint64_t textureSeed() const { return texture_seed_; }
  /// Lateral offset of the centre of the driving lane [m] (left of the centreline).
  double drivingLaneOffset_m() const { return 0.5 * road_.lane_width_m; }

 private:
  std::unique_ptr<Centreline> centreline_;
  std::unique_ptr<Scene> scene_;
  RoadProfile road_;
  StreetStats stats_;
  std::uint64_t texture_seed_ = 0;
};

}  // namespace semmap::sim

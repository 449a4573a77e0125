#pragma once
// The street's centreline: straights and circular arcs joined with continuous heading,
// parameterised by arc length s [m]. Everything in a street scene is placed in road
// coordinates (s along the centreline, d to its left) and mapped to the world through it.
#include <Eigen/Core>
#include <vector>

#include "drivers/sim/random.hpp"

namespace semmap::sim {

struct CentrelineParams {
  double s_begin_m = -100.0;  // arc length of the street's first point [m]
  double s_end_m = 100.0;     // ... and of its last point; s = 0 is at the world origin
  double start_heading_rad = 0.0;     // heading at s = 0, from world x (east) towards y (north)
  double curviness = 0.5;             // probability that a section is an arc, in [0, 1]
  double min_section_m = 40.0;        // section length range [m]
  double max_section_m = 140.0;
  /// Arc radii [m]. The minimum keeps the road-side bands (up to ~50 m off the centreline)
  /// from folding over on the inside of a bend.
  double min_radius_m = 90.0;
  double max_radius_m = 350.0;
  double max_turn_deg = 50.0;          // largest heading change of one arc
  /// Arcs turn back when the heading would leave start ± this, so a long street never
  /// loops onto itself.
  double max_heading_drift_deg = 70.0;
};

struct CentrelinePoint {
  Eigen::Vector2d position = Eigen::Vector2d::Zero();  // world x, y [m]
  double heading_rad = 0.0;  // direction of increasing s
  double curvature = 0.0;    // [1/m], positive turning left
  Eigen::Vector2d tangent() const;
  Eigen::Vector2d left() const;  // unit normal, to the left of the direction of travel
  /// World position of road coordinates (this s, lateral offset d).
  Eigen::Vector2d offset(double d_m) const { return position + d_m * left(); }
};

class Centreline {
 public:
  /// Draws the sections from `rng`. Precondition: s_begin_m <= 0 <= s_end_m, s_begin_m < s_end_m.
  Centreline(const CentrelineParams& params, Rng& rng);

  /// The centreline at arc length s (clamped to [begin, end]).
  CentrelinePoint at(double s_m) const;
  double begin_m() const { return s_begin_m_; }
  double end_m() const { return s_end_m_; }
  std::size_t sections() const { return sections_.size(); }
  /// Smallest absolute radius of any arc [m] (infinity when all straight).
  double minRadius_m() const;

 private:
  struct Section {
    double s0 = 0.0, length = 0.0, curvature = 0.0;
    Eigen::Vector2d p0 = Eigen::Vector2d::Zero();
    double heading0 = 0.0;
  };
  static CentrelinePoint evaluate(const Section& section, double ds);
  std::vector<Section> sections_;
  double s_begin_m_ = 0.0, s_end_m_ = 0.0;
};

}  // namespace semmap::sim

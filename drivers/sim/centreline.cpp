#include "drivers/sim/centreline.hpp"

#include <Eigen/Geometry>

#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>

namespace semmap::sim {
namespace {
constexpr double kDegToRad = M_PI / 180.0;
}

Eigen::Vector2d CentrelinePoint::tangent() const { return {std::cos(heading_rad), std::sin(heading_rad)}; }
Eigen::Vector2d CentrelinePoint::left() const { return {-std::sin(heading_rad), std::cos(heading_rad)}; }

CentrelinePoint Centreline::evaluate(const Section& section, double ds) {
  CentrelinePoint p;
  p.curvature = section.curvature;
  if (section.curvature == 0.0) {
    p.heading_rad = section.heading0;
    p.position = section.p0 + ds * Eigen::Vector2d(std::cos(section.heading0), std::sin(section.heading0));
    return p;
  }
  const double k = section.curvature;
  p.heading_rad = section.heading0 + k * ds;
  p.position = section.p0 + Eigen::Vector2d((std::sin(p.heading_rad) - std::sin(section.heading0)) / k,
                                            (std::cos(section.heading0) - std::cos(p.heading_rad)) / k);
  return p;
}

Centreline::Centreline(const CentrelineParams& params, Rng& rng)
    : s_begin_m_(params.s_begin_m), s_end_m_(params.s_end_m) {
  assert(params.s_begin_m <= 0.0 && params.s_end_m >= 0.0 && params.s_begin_m < params.s_end_m);
  // Draw sections from s_begin in a provisional frame, then move the whole curve rigidly so
  // that s = 0 sits at the world origin with the requested heading.
  const double max_drift = params.max_heading_drift_deg * kDegToRad;
  double s = s_begin_m_, heading = 0.0;
  Eigen::Vector2d p = Eigen::Vector2d::Zero();
  while (s < s_end_m_) {
    Section section;
    section.s0 = s;
    section.p0 = p;
    section.heading0 = heading;
    section.length = rng.uniform(params.min_section_m, params.max_section_m);
    if (rng.bernoulli(params.curviness)) {
      const double radius = rng.uniform(params.min_radius_m, params.max_radius_m);
      double turn = rng.uniform(0.2, 1.0) * params.max_turn_deg * kDegToRad * (rng.bernoulli(0.5) ? 1.0 : -1.0);
      if (std::abs(heading + turn) > max_drift) turn = -turn;  // bend back towards the start heading
      section.curvature = (turn > 0 ? 1.0 : -1.0) / radius;
      section.length = std::abs(turn) * radius;
    }
    const CentrelinePoint end = evaluate(section, section.length);
    sections_.push_back(section);
    s += section.length;
    p = end.position;
    heading = end.heading_rad;
  }
  const CentrelinePoint zero = at(0.0);
  const double rotate = params.start_heading_rad - zero.heading_rad;
  const Eigen::Rotation2Dd R(rotate);
  for (auto& section : sections_) {
    section.p0 = R * (section.p0 - zero.position);
    section.heading0 += rotate;
  }
}

CentrelinePoint Centreline::at(double s_m) const {
  const double s = std::clamp(s_m, s_begin_m_, s_end_m_);
  // Sections are sorted by s0: binary search for the last one starting at or before s.
  auto it = std::upper_bound(sections_.begin(), sections_.end(), s,
                             [](double value, const Section& section) { return value < section.s0; });
  const Section& section = it == sections_.begin() ? sections_.front() : *std::prev(it);
  return evaluate(section, s - section.s0);
}

double Centreline::minRadius_m() const {
  double r = std::numeric_limits<double>::infinity();
  for (const auto& section : sections_) {
    if (section.curvature != 0.0) r = std::min(r, 1.0 / std::abs(section.curvature));
  }
  return r;
}

}  // namespace semmap::sim

#include "drivers/sim/street_scene.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <vector>

#include "drivers/sim/random.hpp"

namespace semmap::sim {
namespace {

using Colour = Eigen::Vector3f;

/// Car body and cabin: box ∩ ellipsoid of these radii / half extents (Shape::kRoundedBox). With
/// 1.25 a body's sides are flat only in their middle third; the cabin's windscreens and roof
/// edges curve more (1.15).
constexpr double kBodyRounding = 1.25;
constexpr double kCabinRounding = 1.15;

enum class Verge { kNone, kGrass, kDirtPath };
/// What stands on a lot: a building of one wall material, a garden, or a public footpath
/// (a dirt track between the lots, leading away from the street).
enum class LotKind { kBrick, kStone, kConcrete, kRender, kGarden, kFootpath };

struct Lot {
  double s0 = 0.0, s1 = 0.0;
  LotKind kind = LotKind::kGarden;
  // Gardens: lawn depth, whether a house stands behind it, and a gravel path from the pavement
  // to the house across s ∈ [path_s0, path_s1] (none when equal). Footpaths: the track's extent.
  double lawn_m = 0.0;
  bool has_house = false;
  double path_s0 = 0.0, path_s1 = 0.0;
  bool onPath(double s, double margin = 0.0) const { return s > path_s0 - margin && s < path_s1 + margin; }
  double pathLength_m() const { return lawn_m + (has_house ? 4.0 : 0.0); }
};

/// A stretch of one side of the street with constant bands.
struct SideSection {
  double s0 = 0.0, s1 = 0.0;
  double pavement_m = 2.5;
  Verge verge = Verge::kNone;
  double verge_m = 0.0;        // total verge width (dirt path: margins included)
  double path_m = 0.0;         // dirt path width
  double slab_m = 0.6;         // paving slab length along the street
  double tree_pitch_m = 0.0;   // street trees on the pavement every so many metres; 0: none
  Colour pavement_tint, grass_tint;
  std::vector<Lot> lots;
};

/// Draws items from shuffled rounds of a fixed list: every item recurs at least once per round.
template <typename T>
class Deck {
 public:
  Deck(std::vector<T> items, Rng& rng) : items_(std::move(items)), rng_(rng) {}
  T next() {
    if (pos_ == order_.size()) shuffle();
    return order_[pos_++];
  }

 private:
  void shuffle() {
    order_ = items_;
    for (std::size_t i = order_.size(); i > 1; --i) {
      std::swap(order_[i - 1], order_[static_cast<std::size_t>(rng_.uniformInt(0, static_cast<int>(i) - 1))]);
    }
    pos_ = 0;
  }
  std::vector<T> items_, order_;
  std::size_t pos_ = 0;
  Rng& rng_;
};

Colour jitter(Rng& rng, const Colour& base, float amount) {
  return (base + Colour(static_cast<float>(rng.uniform(-amount, amount)), static_cast<float>(rng.uniform(-amount, amount)),
                        static_cast<float>(rng.uniform(-amount, amount))))
      .cwiseMax(0.0f)
      .cwiseMin(1.0f);
}

Material wallMaterial(LotKind kind) {
  switch (kind) {
    case LotKind::kBrick: return Material::kBrick;
    case LotKind::kStone: return Material::kStone;
    case LotKind::kConcrete: return Material::kConcrete;
    case LotKind::kRender: return Material::kRender;
    case LotKind::kGarden:
    case LotKind::kFootpath: break;
  }
  return Material::kRender;
}

Colour wallTint(Rng& rng, Material m) {
  switch (m) {
    case Material::kBrick: return jitter(rng, Colour(0.56f, 0.26f, 0.18f), 0.05f);
    case Material::kStone: return jitter(rng, Colour(0.66f, 0.60f, 0.49f), 0.04f);  // Oxford limestone
    case Material::kConcrete: return jitter(rng, Colour(0.60f, 0.60f, 0.58f), 0.04f);
    default: {
      static const Colour palette[] = {{0.90f, 0.86f, 0.74f}, {0.92f, 0.92f, 0.89f}, {0.92f, 0.82f, 0.78f},
                                       {0.93f, 0.88f, 0.66f}, {0.80f, 0.86f, 0.90f}, {0.84f, 0.84f, 0.81f}};
      return jitter(rng, palette[rng.uniformInt(0, 5)], 0.03f);
    }
  }
}

Colour paintColour(Rng& rng) {
  // Roughly the mix of car colours on European streets: many greys, whites and blacks.
  static const Colour palette[] = {{0.88f, 0.88f, 0.87f}, {0.70f, 0.71f, 0.73f}, {0.08f, 0.08f, 0.09f},
                                   {0.32f, 0.33f, 0.35f}, {0.62f, 0.07f, 0.07f}, {0.12f, 0.20f, 0.52f},
                                   {0.10f, 0.30f, 0.18f}, {0.85f, 0.70f, 0.12f}, {0.55f, 0.47f, 0.36f}};
  static const double weights[] = {0.2, 0.18, 0.16, 0.14, 0.1, 0.1, 0.05, 0.03, 0.04};
  double u = rng.uniform();
  int i = 0;
  while (i < 8 && u > weights[i]) u -= weights[i++];
  return jitter(rng, palette[i], 0.03f);
}

class StreetBuilder {
 public:
  StreetBuilder(const StreetSceneParams& params, Rng& rng, const Centreline& line, const RoadProfile& road)
      : p_(params), rng_(rng), line_(line), road_(road) {}

  std::vector<Primitive> build(StreetStats* stats) {
    planSide(left_);
    planSide(right_);
    buildGround();
    for (int side : {+1, -1}) {
      for (const auto& section : sectionsOf(side)) {
        for (const auto& lot : section.lots) buildLot(side, section, lot);
      }
      buildParkedVehicles(side);
      buildStreetTrees(side);
    }
    *stats = stats_;
    return std::move(prims_);
  }

 private:
  std::vector<SideSection>& sectionsOf(int side) { return side > 0 ? left_ : right_; }

  double frontage_m(int side, const SideSection& section) const {
    return road_.kerbOffset_m(side) + section.pavement_m + section.verge_m;
  }

  // ---------------------------------------------------------------- planning

  /// The sections of one side, dealt outwards from the start of the drive (s = 0) — ahead and
  /// behind, each with fresh decks — so every kind of verge and lot occurs within one round
  /// of the start on both sides, in view of the first frames.
  void planSide(std::vector<SideSection>& out) {
    std::vector<SideSection> behind, ahead;
    planDirection(0.0, p_.s_begin_m, behind);
    planDirection(0.0, p_.s_end_m, ahead);
    out.assign(behind.rbegin(), behind.rend());
    out.insert(out.end(), ahead.begin(), ahead.end());
  }

  void planDirection(double from, double to, std::vector<SideSection>& out) {
    Deck<Verge> verges({Verge::kNone, Verge::kGrass, Verge::kDirtPath}, rng_);
    Deck<LotKind> lots({LotKind::kBrick, LotKind::kStone, LotKind::kConcrete, LotKind::kRender, LotKind::kGarden,
                        LotKind::kFootpath},
                       rng_);
    const double dir = to >= from ? 1.0 : -1.0;
    for (double s = from; dir * (to - s) > 1e-6;) {
      double next = s + dir * rng_.uniform(25.0, 60.0);
      if (dir * (to - next) < 12.0) next = to;  // no slivers at the street's ends
      out.push_back(drawSection(std::min(s, next), std::max(s, next), verges, lots));
      s = next;
    }
  }

  SideSection drawSection(double s0, double s1, Deck<Verge>& verges, Deck<LotKind>& lots) {
    SideSection section;
    section.s0 = s0;
    section.s1 = s1;
    section.pavement_m = rng_.uniform(1.8, 3.6);
    section.verge = verges.next();
    if (section.verge == Verge::kGrass) section.verge_m = rng_.uniform(1.0, 3.0);
    if (section.verge == Verge::kDirtPath) {
      section.path_m = rng_.uniform(1.2, 2.2);
      section.verge_m = section.path_m + 1.0;  // 0.5 m of grass either side
    }
    section.slab_m = rng_.bernoulli(0.5) ? 0.6 : 0.9;
    section.tree_pitch_m = rng_.bernoulli(0.35) ? rng_.uniform(8.0, 15.0) : 0.0;
    section.pavement_tint = jitter(rng_, Colour(0.60f, 0.58f, 0.54f), 0.03f);
    section.grass_tint = jitter(rng_, Colour(0.22f, 0.40f, 0.13f), 0.025f);
    for (double t = s0; t < s1 - 1e-6;) {
      Lot lot;
      lot.kind = lots.next();
      lot.s0 = t;
      lot.s1 = t + lotLength(lot.kind);
      if (s1 - lot.s1 < 6.0) lot.s1 = s1;
      if (lot.kind == LotKind::kGarden) planGarden(lot);
      if (lot.kind == LotKind::kFootpath) {  // the track, with a strip of grass either side
        const double margin = std::min(0.6, 0.25 * (lot.s1 - lot.s0));
        lot.path_s0 = lot.s0 + margin;
        lot.path_s1 = lot.s1 - margin;
      }
      section.lots.push_back(lot);
      t = lot.s1;
    }
    return section;
  }

  double lotLength(LotKind kind) {
    switch (kind) {
      case LotKind::kGarden: return rng_.uniform(10.0, 22.0);
      case LotKind::kFootpath: return rng_.uniform(2.8, 4.5);
      default: return rng_.uniform(9.0, 24.0);
    }
  }

  void planGarden(Lot& lot) {
    lot.lawn_m = rng_.uniform(4.0, 10.0);
    lot.has_house = rng_.bernoulli(0.7);
    const double width = rng_.uniform(1.0, 1.6);
    if (lot.s1 - lot.s0 > width + 4.0 && rng_.bernoulli(0.8)) {
      lot.path_s0 = rng_.uniform(lot.s0 + 2.0, lot.s1 - 2.0 - width);
      lot.path_s1 = lot.path_s0 + width;
    }
  }

  static const SideSection& sectionAt(const std::vector<SideSection>& sections, double s) {
    auto it = std::upper_bound(sections.begin(), sections.end(), s,
                               [](double v, const SideSection& x) { return v < x.s0; });
    return it == sections.begin() ? sections.front() : *std::prev(it);
  }

  static const Lot& lotAt(const SideSection& section, double s) {
    auto it = std::upper_bound(section.lots.begin(), section.lots.end(), s,
                               [](double v, const Lot& x) { return v < x.s0; });
    return it == section.lots.begin() ? section.lots.front() : *std::prev(it);
  }

  /// Strip boundaries along s: every section and lot boundary, plus at most chunk_m apart.
  std::vector<double> stripBoundaries() const {
    std::vector<double> s;
    for (const auto* sections : {&left_, &right_}) {
      for (const auto& section : *sections) {
        s.push_back(section.s0);
        for (const auto& lot : section.lots) {
          s.push_back(lot.s0);
          if (lot.path_s1 > lot.path_s0) {
            s.push_back(lot.path_s0);
            s.push_back(lot.path_s1);
          }
        }
      }
    }
    s.push_back(p_.s_end_m);
    std::sort(s.begin(), s.end());
    std::vector<double> out;
    for (double b : s) {
      if (!out.empty() && b - out.back() < 0.25) continue;
      while (!out.empty() && b - out.back() > p_.chunk_m) {
        const int n = static_cast<int>(std::ceil((b - out.back()) / p_.chunk_m));
        out.push_back(out.back() + (b - out.back()) / n);
      }
      out.push_back(b);
    }
    return out;
  }

  // ---------------------------------------------------------------- primitives

  std::uint32_t newInstance() { return next_instance_++; }

  Primitive& add(Primitive prim, std::uint32_t instance, const Colour& tint) {
    prim.instance = instance;
    prim.tint = tint;
    prims_.push_back(prim);
    return prims_.back();
  }

  /// Horizontal strip [d0, d1] between the cross-sections at A and B, at height z.
  void groundStrip(const CentrelinePoint& A, const CentrelinePoint& B, double sA, double d0, double d1, double z,
                   Material m, const Colour& tint, std::array<float, 4> params = {}) {
    if (d1 - d0 < 1e-3) return;
    auto P = [&](const CentrelinePoint& c, double d) {
      const Eigen::Vector2d xy = c.offset(d);
      return Eigen::Vector3d(xy.x(), xy.y(), z);
    };
    Eigen::Vector3d u(B.position.x() - A.position.x(), B.position.y() - A.position.y(), 0.0);
    u.normalize();
    const Eigen::Vector3d v(-u.y(), u.x(), 0.0);
    Primitive& q = add(makeQuad({P(A, d0), P(B, d0), P(B, d1), P(A, d1)}, m, u, v, Eigen::Vector2d(sA, d0)),
                       ground_instance_, tint);
    q.material_params = params;
    ++stats_.ground_strips;
  }

  /// Vertical kerb face at lateral offset d from z = 0 to the kerb height.
  void kerbFace(const CentrelinePoint& A, const CentrelinePoint& B, double sA, double d) {
    auto P = [&](const CentrelinePoint& c, double z) {
      const Eigen::Vector2d xy = c.offset(d);
      return Eigen::Vector3d(xy.x(), xy.y(), z);
    };
    Eigen::Vector3d u(B.position.x() - A.position.x(), B.position.y() - A.position.y(), 0.0);
    u.normalize();
    const double h = road_.kerb_height_m;
    Primitive& q = add(makeQuad({P(A, 0.0), P(B, 0.0), P(B, h), P(A, h)}, Material::kKerb, u, Eigen::Vector3d::UnitZ(),
                                Eigen::Vector2d(sA, 0.0)),
                       ground_instance_, kerb_tint_);
    q.material_params = {0.9f, 0.f, 0.f, 0.f};
  }

  void buildGround() {
    ground_instance_ = newInstance();
    tarmac_tint_ = jitter(rng_, Colour(0.29f, 0.29f, 0.31f), 0.02f);
    kerb_tint_ = jitter(rng_, Colour(0.56f, 0.56f, 0.54f), 0.02f);
    const float dash = static_cast<float>(rng_.uniform(2.0, 4.0));
    const std::array<float, 4> markings{road_.parking_left_m > 0 ? static_cast<float>(road_.lane_width_m) : 0.0f,
                                        road_.parking_right_m > 0 ? -static_cast<float>(road_.lane_width_m) : 0.0f,
                                        dash, 2.0f * dash};
    const std::vector<double> s = stripBoundaries();
    for (std::size_t k = 0; k + 1 < s.size(); ++k) {
      const double sa = s[k], sb = s[k + 1], sm = 0.5 * (sa + sb);
      const CentrelinePoint A = line_.at(sa), B = line_.at(sb);
      groundStrip(A, B, sa, -road_.kerbOffset_m(-1), road_.kerbOffset_m(+1), 0.0, Material::kTarmac, tarmac_tint_,
                  markings);
      for (int side : {+1, -1}) sideStrips(side, A, B, sa, sm);
    }
  }

  /// The raised bands of one side for one strip: kerb, pavement, verge, frontage ground.
  void sideStrips(int side, const CentrelinePoint& A, const CentrelinePoint& B, double sa, double sm) {
    const SideSection& section = sectionAt(sectionsOf(side), sm);
    const Lot& lot = lotAt(section, sm);
    const double h = road_.kerb_height_m;
    const double kerb = road_.kerbOffset_m(side);
    const double kerb_top = 0.15;
    auto band = [&](double from, double to, Material m, const Colour& tint, std::array<float, 4> params = {}) {
      // from/to are distances from the centreline on this side; strips want d0 < d1.
      const double d0 = side > 0 ? from : -to, d1 = side > 0 ? to : -from;
      groundStrip(A, B, sa, d0, d1, h, m, tint, params);
    };
    kerbFace(A, B, sa, side * kerb);
    band(kerb, kerb + kerb_top, Material::kKerb, kerb_tint_, {0.9f, 0.f, 0.f, 0.f});
    const double pave_end = kerb + section.pavement_m;
    const std::array<float, 4> slabs{static_cast<float>(section.slab_m), 0.6f, 0.f, 0.f};
    band(kerb + kerb_top, pave_end, Material::kPavement, section.pavement_tint, slabs);
    double d = pave_end;
    const bool footpath = lot.kind == LotKind::kFootpath && lot.onPath(sm);
    if (footpath) {  // the track crosses the verge too
      band(d, d + 32.0 + section.verge_m, Material::kDirt, dirt_tint_);
      return;
    }
    if (section.verge == Verge::kGrass) {
      band(d, d + section.verge_m, Material::kGrass, section.grass_tint);
      d += section.verge_m;
    } else if (section.verge == Verge::kDirtPath) {
      band(d, d + 0.5, Material::kGrass, section.grass_tint);
      band(d + 0.5, d + 0.5 + section.path_m, Material::kDirt, dirt_tint_);
      band(d + 0.5 + section.path_m, d + section.verge_m, Material::kGrass, section.grass_tint);
      d += section.verge_m;
    }
    const double outer = d + 32.0;
    if (lot.kind == LotKind::kFootpath) {
      band(d, outer, Material::kGrass, section.grass_tint);
    } else if (lot.kind == LotKind::kGarden) {
      const double path = lot.onPath(sm) ? lot.pathLength_m() : 0.0;
      band(d, d + path, Material::kDirt, dirt_tint_);
      band(d + path, outer, Material::kGrass, section.grass_tint);
    } else {
      band(d, outer, Material::kPavement, yard_tint_, {0.6f, 0.6f, 0.f, 0.f});
    }
  }

  /// Places a box along the street on `side` whose street-facing face is at least `front_m`
  /// from the centreline over its whole length (on the inside of a bend a straight box must
  /// sit further back than the curved frontage line at its middle).
  Primitive placedBox(int side, double s0, double s1, double front_m, double depth_m, double z0, double height_m,
                      Material m) {
    const double sc = 0.5 * (s0 + s1);
    const CentrelinePoint c = line_.at(sc);
    const Eigen::Vector2d away = side * c.left();
    double front = front_m;
    for (int k = 0; k <= 8; ++k) {
      const double s = s0 + (s1 - s0) * k / 8.0;
      const Eigen::Vector2d p = line_.at(s).offset(side * front_m);
      front = std::max(front, (p - c.position).dot(away));
    }
    const Eigen::Vector2d centre = c.position + away * (front + 0.5 * depth_m);
    return makeBox(Eigen::Vector3d(centre.x(), centre.y(), z0 + 0.5 * height_m),
                   Eigen::Vector3d(0.5 * (s1 - s0), 0.5 * depth_m, 0.5 * height_m), c.heading_rad, m);
  }

  void building(int side, double s0, double s1, double front_m, Material m) {
    if (s1 - s0 < 4.0) return;
    const double storey = m == Material::kConcrete ? rng_.uniform(3.3, 3.8) : rng_.uniform(2.8, 3.2);
    int storeys = 2;
    switch (m) {
      case Material::kConcrete: storeys = rng_.uniformInt(3, 6); break;
      case Material::kStone: storeys = rng_.uniformInt(1, 3); break;
      default: storeys = rng_.uniformInt(2, 4); break;
    }
    const double height = storeys * storey + rng_.uniform(0.6, 1.2);
    // Terraced neighbours overlap a little: straight boxes on a bend would otherwise leave
    // wedge-shaped slits between them that light and rays leak through.
    const double overlap = 0.25;
    Primitive box = placedBox(side, s0 - overlap, s1 + overlap, front_m, rng_.uniform(8.0, 14.0), road_.kerb_height_m,
                              height, m);
    box.u_offset = box.half.x();
    const double length = 2.0 * box.half.x();
    const double window_h = std::min(storey - 1.0, rng_.uniform(1.3, 1.8));
    box.material_params = {static_cast<float>(storey),
                           static_cast<float>(std::max(1.0, std::round(length / rng_.uniform(2.6, 3.6)))),
                           static_cast<float>(rng_.uniform(0.9, 1.5)), static_cast<float>(window_h)};
    add(box, newInstance(), wallTint(rng_, m));
    ++stats_.buildings;
  }

  void bush(const Eigen::Vector2d& xy, double radius, double height, double yaw) {
    const Eigen::Vector3d radii(radius * rng_.uniform(0.8, 1.25), radius * rng_.uniform(0.8, 1.25), height);
    add(makeEllipsoid(Eigen::Vector3d(xy.x(), xy.y(), road_.kerb_height_m + 0.7 * height), radii, yaw, Material::kFoliage),
        newInstance(), jitter(rng_, Colour(0.11f, 0.24f, 0.07f), 0.025f));
    ++stats_.bushes;
  }

  /// A tree: a trunk box and an ellipsoid crown whose lowest point is at 0.3 × its half-height
  /// below the trunk top.
  void tree(const Eigen::Vector2d& xy, double trunk_min_m, double trunk_max_m, double crown_min_m, double crown_max_m) {
    const std::uint32_t id = newInstance();
    const double trunk_h = rng_.uniform(trunk_min_m, trunk_max_m), crown_r = rng_.uniform(crown_min_m, crown_max_m);
    const double crown_h = crown_r * rng_.uniform(0.85, 0.95);
    const double z0 = road_.kerb_height_m;
    add(makeBox(Eigen::Vector3d(xy.x(), xy.y(), z0 + 0.5 * (trunk_h + 0.5)), Eigen::Vector3d(0.16, 0.16, 0.5 * (trunk_h + 0.5)),
                rng_.uniform(0.0, M_PI), Material::kBark),
        id, jitter(rng_, Colour(0.30f, 0.25f, 0.19f), 0.03f));
    add(makeEllipsoid(Eigen::Vector3d(xy.x(), xy.y(), z0 + trunk_h + 0.7 * crown_h),
                      Eigen::Vector3d(crown_r, crown_r * rng_.uniform(0.85, 1.15), crown_h), rng_.uniform(0.0, M_PI),
                      Material::kFoliage),
        id, jitter(rng_, Colour(0.12f, 0.25f, 0.08f), 0.03f));
    ++stats_.trees;
  }

  void garden(int side, const SideSection& section, const Lot& lot) {
    const double f = frontage_m(side, section);
    const double lawn = lot.lawn_m;
    auto at = [&](double s, double d) { return line_.at(s).offset(side * d); };
    const double boundary = rng_.uniform();
    if (boundary < 0.4) {  // hedge, open where the path comes through
      const double pitch = rng_.uniform(1.0, 1.4);
      for (double s = lot.s0 + 0.7; s < lot.s1 - 0.5; s += pitch) {
        if (lot.onPath(s, 0.8)) continue;
        bush(at(s, f + 0.7), rng_.uniform(0.6, 0.8), rng_.uniform(0.55, 0.8), line_.at(s).heading_rad);
      }
    } else if (boundary < 0.7) {  // low garden wall without windows, open at the path
      const Material m = rng_.bernoulli(0.6) ? Material::kStone : Material::kBrick;
      const double height = rng_.uniform(0.7, 1.1);
      const Colour tint = wallTint(rng_, m);
      const bool gate = lot.path_s1 > lot.path_s0;
      const std::pair<double, double> pieces[] = {{lot.s0 + 0.2, gate ? lot.path_s0 : lot.s1 - 0.2},
                                                  {gate ? lot.path_s1 : lot.s1, lot.s1 - 0.2}};
      for (const auto& [a, b] : pieces) {
        if (b - a < 0.5) continue;
        Primitive wall = placedBox(side, a, b, f + 0.1, 0.3, road_.kerb_height_m, height, m);
        wall.u_offset = wall.half.x();
        add(wall, newInstance(), tint);
        ++stats_.low_walls;
      }
    }
    // Bushes and trees on the lawn, off the path.
    const int bushes = rng_.uniformInt(1, 4);
    for (int i = 0; i < bushes; ++i) {
      const double s = rng_.uniform(lot.s0 + 1.0, lot.s1 - 1.0), d = rng_.uniform(f + 1.8, f + lawn - 0.8);
      const double radius = rng_.uniform(0.6, 1.4), height = rng_.uniform(0.5, 1.1), yaw = rng_.uniform(0.0, M_PI);
      if (!lot.onPath(s, 1.25 * radius + 0.2)) bush(at(s, d), radius, height, yaw);
    }
    const int trees = rng_.uniformInt(0, 2);
    for (int i = 0; i < trees; ++i) {
      const double s = rng_.uniform(lot.s0 + 2.0, lot.s1 - 2.0), d = rng_.uniform(f + 3.0, f + lawn + 2.0);
      if (!lot.onPath(s, 0.5)) tree(at(s, d), 2.0, 3.5, 1.8, 3.0);
    }
    if (lot.has_house) {
      const LotKind kinds[] = {LotKind::kBrick, LotKind::kStone, LotKind::kConcrete, LotKind::kRender};
      building(side, lot.s0 + rng_.uniform(0.0, 2.0), lot.s1 - rng_.uniform(0.0, 2.0), f + lawn + 4.0,
               wallMaterial(kinds[rng_.uniformInt(0, 3)]));
    }
  }

  /// Street trees in tree-lined sections: in the pavement, 0.6 m behind the kerb stones, with
  /// crowns high enough to walk (and park) under.
  void buildStreetTrees(int side) {
    for (const SideSection& section : sectionsOf(side)) {
      if (section.tree_pitch_m <= 0.0) continue;
      const double d = road_.kerbOffset_m(side) + 0.15 + 0.6;
      for (double s = section.s0 + rng_.uniform(1.0, section.tree_pitch_m); s < section.s1 - 1.0;
           s += section.tree_pitch_m * rng_.uniform(0.85, 1.15)) {
        tree(line_.at(s).offset(side * d), 2.6, 3.4, 1.4, 2.2);
      }
    }
  }

  void buildLot(int side, const SideSection& section, const Lot& lot) {
    if (lot.kind == LotKind::kGarden) {
      garden(side, section, lot);
      return;
    }
    if (lot.kind == LotKind::kFootpath) return;  // ground only
    const double gap = rng_.bernoulli(0.35) ? rng_.uniform(1.5, 4.0) : 0.0;
    const double forecourt = rng_.bernoulli(0.5) ? 0.0 : rng_.uniform(0.5, 2.5);
    building(side, lot.s0 + gap, lot.s1, frontage_m(side, section) + forecourt, wallMaterial(lot.kind));
  }

  void vehicle(int side, double s0, double length) {
    const std::uint32_t id = newInstance();
    const Colour paint = paintColour(rng_);
    const bool suv = rng_.bernoulli(0.2);
    const double width = rng_.uniform(1.70, 1.92);
    const double clearance = suv ? 0.34 : 0.28;
    const double body_h = suv ? rng_.uniform(0.85, 1.0) : rng_.uniform(0.62, 0.80);
    const double cabin_h = suv ? rng_.uniform(0.55, 0.65) : rng_.uniform(0.42, 0.55);
    const double cabin_l = length * (suv ? rng_.uniform(0.55, 0.65) : rng_.uniform(0.42, 0.55));
    const double parking = side > 0 ? road_.parking_left_m : road_.parking_right_m;
    const double sc = s0 + 0.5 * length;
    const CentrelinePoint c = line_.at(sc);
    // In the parking strip, never reaching into the driving lane nor touching the kerb.
    const double slack = std::max(0.0, 0.5 * (parking + road_.gutter_m) - 0.5 * width - 0.05);
    const double d = road_.lane_width_m + 0.5 * (parking + road_.gutter_m) + rng_.uniform(-slack, slack);
    const Eigen::Vector2d xy = c.offset(side * d);
    // Parked facing the traffic of its side (left side: along +s).
    const double yaw = c.heading_rad + (side > 0 ? 0.0 : M_PI) + rng_.uniform(-0.03, 0.03);
    // Rounded, not boxes: a real car's panels curve towards every edge (a box's flat sides read
    // as a wall to any geometry classifier: docs/sim.md, "Cars").
    Primitive body = makeRoundedBox(Eigen::Vector3d(xy.x(), xy.y(), clearance + 0.5 * body_h),
                                    Eigen::Vector3d(0.5 * length, 0.5 * width, 0.5 * body_h), yaw, Material::kVehicleBody,
                                    kBodyRounding);
    add(body, id, paint);
    const Eigen::Vector3d cabin_offset = body.dirToWorld(Eigen::Vector3d(-0.05 * length, 0.0, 0.0));
    add(makeRoundedBox(Eigen::Vector3d(xy.x() + cabin_offset.x(), xy.y() + cabin_offset.y(),
                                       clearance + body_h + 0.5 * cabin_h),
                       Eigen::Vector3d(0.5 * cabin_l, 0.5 * width - 0.08, 0.5 * cabin_h), yaw, Material::kVehicleCabin,
                       kCabinRounding),
        id, paint);
    const double wheel_r = suv ? 0.36 : 0.32;
    for (double fx : {-1.0, 1.0}) {
      for (double fy : {-1.0, 1.0}) {
        const Eigen::Vector3d w = body.dirToWorld(Eigen::Vector3d(fx * (0.5 * length - 0.8), fy * (0.5 * width - 0.1), 0.0));
        add(makeEllipsoid(Eigen::Vector3d(xy.x() + w.x(), xy.y() + w.y(), wheel_r), Eigen::Vector3d(wheel_r, 0.11, wheel_r),
                          yaw, Material::kTyre),
            id, Colour(0.05f, 0.05f, 0.05f));
      }
    }
    ++stats_.vehicles;
  }

  void buildParkedVehicles(int side) {
    if ((side > 0 ? road_.parking_left_m : road_.parking_right_m) <= 0.0) return;
    double s = p_.s_begin_m + rng_.uniform(0.5, 4.0);
    while (true) {
      const double length = rng_.uniform(3.7, 4.9);
      if (s + length > p_.s_end_m - 1.0) break;
      vehicle(side, s, length);
      s += length + (rng_.bernoulli(0.15) ? rng_.uniform(8.0, 20.0) : rng_.uniform(0.8, 5.0));
    }
  }

  const StreetSceneParams& p_;
  Rng& rng_;
  const Centreline& line_;
  const RoadProfile& road_;
  std::vector<SideSection> left_, right_;
  std::vector<Primitive> prims_;
  StreetStats stats_;
  std::uint32_t next_instance_ = 1;
  std::uint32_t ground_instance_ = 0;
  Colour tarmac_tint_, kerb_tint_;
  Colour dirt_tint_{0.47f, 0.36f, 0.25f};
  Colour yard_tint_{0.55f, 0.54f, 0.51f};
};

RoadProfile drawRoad(Rng& rng) {
  RoadProfile road;
  road.lane_width_m = rng.uniform(3.0, 3.5);
  road.parking_left_m = rng.uniform(2.0, 2.3);  // always: parked cars on our side
  road.parking_right_m = rng.bernoulli(0.6) ? rng.uniform(2.0, 2.3) : 0.0;
  road.gutter_m = rng.uniform(0.2, 0.35);
  road.kerb_height_m = rng.uniform(0.10, 0.14);
  return road;
}

}  // namespace

StreetScene::StreetScene(const StreetSceneParams& params) {
  Rng rng(hashCombine(params.seed, 0x5743524545545ull));  // "street"
  CentrelineParams line;
  line.s_begin_m = params.s_begin_m;
  line.s_end_m = params.s_end_m;
  line.start_heading_rad = params.start_heading_rad;
  line.curviness = params.curviness;
  centreline_ = std::make_unique<Centreline>(line, rng);
  road_ = drawRoad(rng);
  texture_seed_ = rng.next();
  StreetBuilder builder(params, rng, *centreline_, road_);
  scene_ = std::make_unique<Scene>(builder.build(&stats_));
}

}  // namespace semmap::sim

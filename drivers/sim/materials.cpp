#include "drivers/sim/materials.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>

#include "drivers/sim/random.hpp"

namespace semmap::sim {
namespace {

using Colour = Eigen::Vector3f;

float lerp(float a, float b, float t) { return a + (b - a) * t; }
Colour mix(const Colour& a, const Colour& b, double t) { return a + (b - a) * static_cast<float>(t); }

double smoothstep(double e0, double e1, double x) {
  const double t = std::clamp((x - e0) / (e1 - e0), 0.0, 1.0);
  return t * t * (3 - 2 * t);
}

/// Coverage in [0,1] of lines of `width` centred on multiples of `period`, at coordinate x,
/// box-filtered over `footprint`: sharp close up, their mean share (width / period) far away.
double lineCoverage(double x, double period, double width, double footprint) {
  const double dist = std::abs(x - period * std::round(x / period));
  const double fp = std::max(footprint, 1e-4);
  const double sharp = std::clamp((0.5 * width - dist) / fp + 0.5, 0.0, 1.0);
  const double far = smoothstep(0.25 * period, period, footprint);
  return sharp + (width / period - sharp) * far;
}

/// Fine surface grain of mean 0 and amplitude ~±0.5, fading out as the footprint grows.
double grain(std::uint64_t seed, double x, double y, double period, double footprint) {
  return fractalNoise2(seed, x / period, y / period, 2, footprint / period) - 0.5;
}

std::uint64_t objectSeed(std::uint64_t scene_seed, const Primitive& p, std::uint64_t salt) {
  return hashCombine(hashCombine(scene_seed, p.instance), salt);
}

// ---------------------------------------------------------------------------------- ground

SurfaceSample tarmac(const Primitive& prim, const Hit& hit, double fp, std::uint64_t seed) {
  const double s = hit.uv.x(), d = hit.uv.y();
  const double patches = fractalNoise2(seed ^ 0x7a, s / 4.0, d / 4.0, 3, fp / 4.0) - 0.5;
  const double fine = grain(seed ^ 0x7b, s, d, 0.025, fp);
  Colour c = prim.tint * static_cast<float>(1.0 + 0.25 * patches + 0.35 * fine);
  // Lane markings: a dashed centre line and solid parking-bay lines, worn by noise.
  const auto& mp = prim.material_params;
  const double width = 0.10;
  double paint = 0.0;
  if (mp[2] > 0.0f) {
    const double period = mp[2] + mp[3];
    const double along = s - period * std::floor(s / period);
    const double dash = smoothstep(-fp, fp, along) * smoothstep(-fp, fp, mp[2] - along);
    paint = std::max(paint, dash * lineCoverage(d, 1e6, width, fp));
  }
  if (mp[0] > 0.0f) paint = std::max(paint, lineCoverage(d - mp[0], 1e6, width, fp));
  if (mp[1] < 0.0f) paint = std::max(paint, lineCoverage(d - mp[1], 1e6, width, fp));
  const double wear = 0.75 + 0.25 * fractalNoise2(seed ^ 0x7c, s * 2.0, d * 8.0, 2, fp * 4.0);
  c = mix(c, Colour(0.80f, 0.80f, 0.76f), paint * wear);
  return {c, static_cast<float>(0.32 + 0.06 * fine + 0.35 * paint), 0.0f};
}

SurfaceSample pavement(const Primitive& prim, const Hit& hit, double fp, std::uint64_t seed) {
  const double s = hit.uv.x(), d = hit.uv.y();
  const double L = std::max(0.2f, prim.material_params[0]), W = std::max(0.2f, prim.material_params[1]);
  const double row = std::floor(d / W);
  const double shifted = s + (static_cast<std::int64_t>(row) % 2 != 0 ? 0.5 * L : 0.0);  // stagger rows
  const double col = std::floor(shifted / L);
  const double slab = hashUnit(seed, static_cast<std::int64_t>(col), static_cast<std::int64_t>(row)) - 0.5;
  const double joint = std::max(lineCoverage(shifted, L, 0.012, fp), lineCoverage(d, W, 0.012, fp));
  const double fine = grain(seed ^ 0x51, s, d, 0.02, fp);
  const double stain = fractalNoise2(seed ^ 0x52, s / 3.0, d / 3.0, 3, fp / 3.0) - 0.5;
  Colour c = prim.tint * static_cast<float>(1.0 + 0.12 * slab + 0.25 * fine + 0.18 * stain);
  c = mix(c, Colour(0.30f, 0.29f, 0.27f), 0.8 * joint);
  return {c, static_cast<float>(0.37 + 0.06 * slab - 0.1 * joint), 0.0f};
}

SurfaceSample kerb(const Primitive& prim, const Hit& hit, double fp, std::uint64_t seed) {
  const double L = std::max(0.3f, prim.material_params[0]);
  const double joint = lineCoverage(hit.uv.x(), L, 0.01, fp);
  const double fine = grain(seed ^ 0x61, hit.uv.x(), hit.uv.y(), 0.015, fp);
  Colour c = prim.tint * static_cast<float>(1.0 + 0.3 * fine);
  c = mix(c, Colour(0.25f, 0.25f, 0.25f), 0.7 * joint);
  return {c, 0.36f, 0.0f};
}

SurfaceSample grass(const Primitive& prim, const Eigen::Vector3d& p, double fp, std::uint64_t seed, double scale) {
  const double dry = fractalNoise2(seed ^ 0x31, p.x() / (2.5 * scale), p.y() / (2.5 * scale), 3, fp / 2.5);
  const double clumps = fractalNoise2(seed ^ 0x32, p.x() * 5.0, p.y() * 5.0, 2, fp * 5.0) - 0.5;
  const double blades = grain(seed ^ 0x33, p.x(), p.y(), 0.015, fp);
  Colour c = mix(prim.tint, Colour(0.40f, 0.44f, 0.19f), smoothstep(0.45, 0.8, dry));
  c *= static_cast<float>(1.0 + 0.35 * clumps + 0.4 * blades);
  return {c, static_cast<float>(0.44 + 0.1 * clumps), 0.0f};
}

SurfaceSample dirt(const Primitive& prim, const Eigen::Vector3d& p, double fp, std::uint64_t seed) {
  const double damp = fractalNoise2(seed ^ 0x41, p.x() / 2.0, p.y() / 2.0, 3, fp / 2.0) - 0.5;
  // Gravel: one random tone per 3 cm stone, filtered to the mean when the pixel is bigger.
  const double cell = 0.03;
  const double stone = hashUnit(seed ^ 0x42, static_cast<std::int64_t>(std::floor(p.x() / cell)),
                                static_cast<std::int64_t>(std::floor(p.y() / cell))) -
                       0.5;
  const double gravel = stone * (1.0 - smoothstep(cell * 0.5, cell * 2.0, fp));
  Colour c = prim.tint * static_cast<float>(1.0 + 0.3 * damp + 0.35 * gravel);
  return {c, static_cast<float>(0.38 + 0.05 * gravel), 0.0f};
}

// ---------------------------------------------------------------------------------- walls

struct WallPoint {
  double u = 0.0;        // along the face from its left end [m]
  double z = 0.0;        // above the box bottom [m]
  double length = 0.0;   // of the face [m]
  bool long_face = false;
};

WallPoint wallPoint(const Primitive& prim, const Hit& hit) {
  WallPoint w;
  w.z = hit.uv.y() - (prim.centre.z() - prim.half.z());
  if (hit.face == 2 || hit.face == 3) {
    w.u = hit.uv.x();
    w.length = 2.0 * prim.half.x();
    w.long_face = true;
  } else {
    w.u = hit.uv.x() + prim.half.y();
    w.length = 2.0 * prim.half.y();
  }
  return w;
}

/// Window layout shared by the wall materials: 1 inside the glass, `frame` ∈ [0,1] on the frame.
struct WindowHit {
  double glass = 0.0;
  double frame = 0.0;
  std::int64_t id = 0;
};

WindowHit windowAt(const Primitive& prim, const WallPoint& w, double fp, double frame_m) {
  WindowHit out;
  const auto& mp = prim.material_params;
  if (!w.long_face || mp[1] <= 0.0f || mp[0] <= 0.0f) return out;
  const double storey = mp[0], columns = mp[1], ww = mp[2], wh = mp[3];
  const double pitch = w.length / columns;
  const double k = std::floor(w.z / storey);
  const double in_storey = w.z - k * storey;
  const double col = std::floor(w.u / pitch);
  if (col < 0 || col >= columns || w.z > 2.0 * prim.half.z() - 0.6) return out;  // not above the parapet
  const double du = std::abs(w.u - (col + 0.5) * pitch);  // from the window's centre line
  const double sill = 0.5 * (storey - wh) + 0.1;
  const double dv = std::abs(in_storey - (sill + 0.5 * wh));
  const double outer_u = 0.5 * ww, outer_v = 0.5 * wh;
  const double fpc = std::max(fp, 1e-4);
  const double inside = std::clamp((outer_u - du) / fpc + 0.5, 0.0, 1.0) * std::clamp((outer_v - dv) / fpc + 0.5, 0.0, 1.0);
  const double inner = std::clamp((outer_u - frame_m - du) / fpc + 0.5, 0.0, 1.0) *
                       std::clamp((outer_v - frame_m - dv) / fpc + 0.5, 0.0, 1.0);
  out.glass = inner;
  out.frame = inside - inner;
  out.id = static_cast<std::int64_t>(k * 1000 + col);
  return out;
}

SurfaceSample applyWindows(SurfaceSample wall, const Primitive& prim, const WallPoint& w, double fp, std::uint64_t seed,
                           const Colour& frame_colour) {
  const WindowHit win = windowAt(prim, w, fp, 0.07);
  if (win.glass <= 0.0 && win.frame <= 0.0) return wall;
  // Glass: dark, a little different per window (curtains, rooms), partly mirroring the sky.
  const double tone = hashUnit(seed ^ 0x91, win.id);
  const Colour glass = Colour(0.10f, 0.12f, 0.15f) * static_cast<float>(0.7 + 0.8 * tone);
  SurfaceSample out = wall;
  out.albedo = mix(mix(wall.albedo, frame_colour, win.frame), glass, win.glass);
  // The lidar sees through the glass into the room (KITTI's building points report 0 in
  // 0-2 % of returns): dimmer, not black.
  out.reflectivity = lerp(wall.reflectivity, 0.25f, static_cast<float>(win.glass));
  out.gloss = static_cast<float>(0.45 * win.glass);
  return out;
}

SurfaceSample brick(const Primitive& prim, const Hit& hit, double fp, std::uint64_t seed) {
  if (hit.face >= 4) return {prim.tint * 0.8f, 0.3f, 0.0f};  // roof
  const WallPoint w = wallPoint(prim, hit);
  const double course = 0.075, length = 0.225;
  const double row = std::floor(w.z / course);
  const double u = w.u + (static_cast<std::int64_t>(row) % 2 != 0 ? 0.5 * length : 0.0);  // stretcher bond
  const double col = std::floor(u / length);
  const double b = hashUnit(seed, static_cast<std::int64_t>(col), static_cast<std::int64_t>(row));
  const double b2 = hashUnit(seed ^ 0x11, static_cast<std::int64_t>(col), static_cast<std::int64_t>(row));
  const double mortar = std::max(lineCoverage(w.z, course, 0.012, fp), lineCoverage(u, length, 0.012, fp));
  const double weather = fractalNoise2(seed ^ 0x12, w.u / 3.0, w.z / 3.0, 3, fp / 3.0) - 0.5;
  // Per-brick variation fades with the footprint too (many bricks per pixel average out).
  const double per_brick = 1.0 - smoothstep(length * 0.5, length * 2.0, fp);
  Colour c = prim.tint * static_cast<float>(1.0 + per_brick * 0.22 * (b - 0.5) + 0.2 * weather);
  c = mix(c, Colour(0.55f, 0.32f, 0.20f), per_brick * 0.3 * b2);  // some browner bricks
  c = mix(c, Colour(0.70f, 0.68f, 0.62f), 0.85 * mortar);
  SurfaceSample s{c, static_cast<float>(0.40 + 0.10 * mortar), 0.0f};
  return applyWindows(s, prim, w, fp, seed, Colour(0.88f, 0.88f, 0.85f));
}

/// Worley-style cells: the id of the nearest of one jittered point per lattice cell, and the
/// distance margin to the second nearest (small near a joint).
void nearestStones(std::uint64_t seed, double x, double y, std::int64_t* id, double* margin) {
  const double fx = std::floor(x), fy = std::floor(y);
  double d1 = 1e9, d2 = 1e9;
  for (int j = -1; j <= 1; ++j) {
    for (int i = -1; i <= 1; ++i) {
      const auto cx = static_cast<std::int64_t>(fx) + i, cy = static_cast<std::int64_t>(fy) + j;
      const double px = static_cast<double>(cx) + 0.15 + 0.7 * hashUnit(seed, cx, cy, 1);
      const double py = static_cast<double>(cy) + 0.15 + 0.7 * hashUnit(seed, cx, cy, 2);
      const double d = std::hypot(px - x, py - y);
      if (d < d1) {
        d2 = d1;
        d1 = d;
        *id = cx * 100003 + cy;
      } else if (d < d2) {
        d2 = d;
      }
    }
  }
  *margin = d2 - d1;
}

SurfaceSample stone(const Primitive& prim, const Hit& hit, double fp, std::uint64_t seed) {
  if (hit.face >= 4) return {prim.tint * 0.8f, 0.35f, 0.0f};
  const WallPoint w = wallPoint(prim, hit);
  // Stones ~0.45 m wide and ~0.28 m tall: anisotropic cells.
  const double sx = 0.45, sy = 0.28;
  std::int64_t id = 0;
  double margin = 0.0;
  nearestStones(seed, w.u / sx, w.z / sy, &id, &margin);
  const double t1 = hashUnit(seed ^ 0x21, id) - 0.5, t2 = hashUnit(seed ^ 0x22, id);
  const double per_stone = 1.0 - smoothstep(sy * 0.5, sy * 2.0, fp);
  const double joint_width = 0.08;  // in cell units
  const double joint = (1.0 - smoothstep(joint_width * 0.5, joint_width * 1.5, margin)) * per_stone +
                       (1.0 - per_stone) * 0.15;
  const double fine = grain(seed ^ 0x23, w.u, w.z, 0.02, fp);
  Colour c = prim.tint * static_cast<float>(1.0 + per_stone * 0.25 * t1 + 0.3 * fine);
  c = mix(c, Colour(0.62f, 0.60f, 0.56f), per_stone * 0.35 * t2);  // greyer stones among the beige
  c = mix(c, Colour(0.33f, 0.31f, 0.28f), 0.75 * joint);
  SurfaceSample s{c, static_cast<float>(0.38 + 0.08 * t1), 0.0f};
  return applyWindows(s, prim, w, fp, seed, Colour(0.85f, 0.84f, 0.80f));
}

SurfaceSample concrete(const Primitive& prim, const Hit& hit, double fp, std::uint64_t seed) {
  if (hit.face >= 4) return {prim.tint * 0.85f, 0.4f, 0.0f};
  const WallPoint w = wallPoint(prim, hit);
  const auto& mp = prim.material_params;
  const double storey = mp[0] > 0.0f ? mp[0] : 3.2;
  const double streaks = fractalNoise2(seed ^ 0x71, w.u * 1.5, w.z * 0.25, 3, fp * 1.5) - 0.5;
  const double panel = lineCoverage(w.u, 3.0, 0.015, fp) + lineCoverage(w.z, storey, 0.015, fp);
  Colour c = prim.tint * static_cast<float>(1.0 + 0.12 * streaks);
  c = mix(c, Colour(0.35f, 0.35f, 0.35f), 0.6 * std::min(1.0, panel));
  SurfaceSample s{c, 0.45f, 0.0f};
  if (!w.long_face || mp[1] <= 0.0f) return s;
  // Ribbon glazing: a glass band along every storey, mullions every 1.5 m.
  const double k = std::floor(w.z / storey);
  const double in_storey = w.z - k * storey;
  const double top = k == 0 ? storey - 0.4 : 0.9 + mp[3];  // shop fronts on the ground floor
  const double bottom = k == 0 ? 0.3 : 0.9;
  if (w.z > 2.0 * prim.half.z() - 0.8) return s;
  const double fpc = std::max(fp, 1e-4);
  const double band = std::clamp((in_storey - bottom) / fpc + 0.5, 0.0, 1.0) *
                      std::clamp((top - in_storey) / fpc + 0.5, 0.0, 1.0) *
                      std::clamp((w.u - 0.5) / fpc + 0.5, 0.0, 1.0) *
                      std::clamp((w.length - 0.5 - w.u) / fpc + 0.5, 0.0, 1.0);
  const double mullion = lineCoverage(w.u, 1.5, 0.06, fp);
  const double sky = 0.5 + 0.5 * std::clamp(in_storey / storey, 0.0, 1.0);
  const Colour glass = Colour(0.20f, 0.26f, 0.32f) * static_cast<float>(0.8 + 0.4 * sky);
  s.albedo = mix(s.albedo, mix(glass, Colour(0.25f, 0.26f, 0.27f), mullion), band);
  s.reflectivity = lerp(0.45f, 0.25f, static_cast<float>(band * (1.0 - mullion)));
  s.gloss = static_cast<float>(0.6 * band * (1.0 - mullion));
  return s;
}

SurfaceSample render(const Primitive& prim, const Hit& hit, double fp, std::uint64_t seed) {
  if (hit.face >= 4) return {prim.tint * 0.7f, 0.45f, 0.0f};
  const WallPoint w = wallPoint(prim, hit);
  const double blotch = fractalNoise2(seed ^ 0x81, w.u / 1.5, w.z / 1.5, 4, fp / 1.5) - 0.5;
  const double fine = grain(seed ^ 0x82, w.u, w.z, 0.01, fp);
  const double dirt_band = 1.0 - smoothstep(0.0, 0.6, w.z);  // splash-back near the ground
  Colour c = prim.tint * static_cast<float>(1.0 + 0.10 * blotch + 0.08 * fine - 0.15 * dirt_band);
  SurfaceSample s{c, static_cast<float>(0.55 + 0.03 * blotch), 0.0f};
  return applyWindows(s, prim, w, fp, seed, Colour(0.95f, 0.95f, 0.93f));
}

// ---------------------------------------------------------------------------------- misc

SurfaceSample foliage(const Primitive& prim, const Eigen::Vector3d& p, double fp, std::uint64_t seed) {
  const double blobs = valueNoise3(seed ^ 0xa1, p.x() * 3.0, p.y() * 3.0, p.z() * 3.0);
  const double leaves =
      (valueNoise3(seed ^ 0xa2, p.x() * 25.0, p.y() * 25.0, p.z() * 25.0) - 0.5) * (1.0 - smoothstep(0.02, 0.1, fp));
  Colour c = mix(prim.tint, prim.tint * 2.0f, smoothstep(0.35, 0.85, blobs));
  c = mix(c, Colour(0.03f, 0.06f, 0.02f), 0.5 * smoothstep(0.6, 0.2, blobs));  // gaps between clumps
  c *= static_cast<float>(1.0 + 0.5 * leaves);
  return {c, static_cast<float>(0.30 + 0.2 * blobs), 0.0f};
}

SurfaceSample bark(const Primitive& prim, const Hit& hit, double fp, std::uint64_t seed) {
  const double ridges = fractalNoise2(seed ^ 0xb1, hit.uv.x() * 12.0, hit.uv.y() * 2.0, 2, fp * 12.0) - 0.5;
  return {prim.tint * static_cast<float>(1.0 + 0.5 * ridges), 0.30f, 0.0f};
}

SurfaceSample vehicleBody(const Primitive& prim, const Hit& hit, const Eigen::Vector3d& p) {
  const Eigen::Vector3d local = prim.toLocal(p);
  const double z_rel = local.z() + prim.half.z();  // above the body's bottom
  // Dark bumpers and sills on the lowest 0.2 m, a dark grille on the front and back.
  if (z_rel < 0.18) return {Colour(0.09f, 0.09f, 0.10f), 0.15f, 0.05f, 0.2f};
  if ((hit.face == 0 || hit.face == 1) && std::abs(local.y()) < 0.6 * prim.half.y() && z_rel < 0.55) {
    return {Colour(0.07f, 0.07f, 0.08f), 0.12f, 0.05f, 0.2f};
  }
  const float luminance = prim.tint.dot(Eigen::Vector3f(0.3f, 0.59f, 0.11f));
  return {prim.tint, 0.20f + 0.25f * luminance, 0.3f, 0.45f};
}

SurfaceSample vehicleCabin(const Primitive& prim, const Hit& hit, const Eigen::Vector3d& p) {
  if (hit.face == 4) return {prim.tint, 0.30f, 0.3f, 0.45f};  // roof
  const Eigen::Vector3d local = prim.toLocal(p);
  const Eigen::Vector3d& h = prim.half;
  // Painted frame around the glass: roof rail, a belt line, the pillars (A/C at the ends of the
  // side windows, B in the middle) and the edges of the wind- and rear screens.
  bool frame = local.z() > h.z() - 0.05 || local.z() < -h.z() + 0.06;
  if (hit.face == 2 || hit.face == 3) {
    frame = frame || std::abs(local.x()) > h.x() - 0.10 || std::abs(local.x()) < 0.05;
  } else {
    frame = frame || std::abs(local.y()) > h.y() - 0.09;
  }
  if (frame) return {prim.tint * 0.85f, 0.28f, 0.2f, 0.4f};
  return {Colour(0.10f, 0.11f, 0.13f), 0.06f, 0.75f, 0.85f};
}

SurfaceSample tyre(const Primitive& prim, const Eigen::Vector3d& p) {
  const Eigen::Vector3d local = prim.toLocal(p);
  const double radial = std::hypot(local.x() / prim.half.x(), local.z() / prim.half.z());
  if (std::abs(local.y()) > 0.5 * prim.half.y() && radial < 0.55) return {Colour(0.55f, 0.56f, 0.58f), 0.4f, 0.2f, 0.3f};
  return {Colour(0.05f, 0.05f, 0.05f), 0.05f, 0.0f, 0.2f};
}

}  // namespace

ClassId materialClass(Material material) {
  // Resolved by name once, so the mapping follows the default ClassSet rather than raw ids.
  static const std::array<ClassId, kNumMaterials> table = [] {
    const ClassSet& set = ClassSet::defaultSet();
    auto id = [&](const char* name) {
      const auto found = set.find(name);
      if (!found) throw std::logic_error(std::string("default ClassSet lacks class ") + name);
      return *found;
    };
    std::array<ClassId, kNumMaterials> t{};
    t[static_cast<int>(Material::kTarmac)] = id("tarmac");
    t[static_cast<int>(Material::kPavement)] = id("pavement");
    t[static_cast<int>(Material::kKerb)] = id("pavement");
    t[static_cast<int>(Material::kGrass)] = id("grass");
    t[static_cast<int>(Material::kDirt)] = id("dirt_path");
    t[static_cast<int>(Material::kBrick)] = id("brick_wall");
    t[static_cast<int>(Material::kStone)] = id("stone_wall");
    t[static_cast<int>(Material::kConcrete)] = id("concrete_wall");
    t[static_cast<int>(Material::kRender)] = id("rendered_wall");
    t[static_cast<int>(Material::kFoliage)] = id("foliage");
    t[static_cast<int>(Material::kBark)] = id("foliage");
    t[static_cast<int>(Material::kVehicleBody)] = id("vehicle");
    t[static_cast<int>(Material::kVehicleCabin)] = id("vehicle");
    t[static_cast<int>(Material::kTyre)] = id("vehicle");
    t[static_cast<int>(Material::kField)] = id("grass");
    return t;
  }();
  return table[static_cast<int>(material)];
}

SurfaceSample sampleSurface(const Primitive& prim, const Hit& hit, const Eigen::Vector3d& p, double fp,
                            std::uint64_t scene_seed) {
  const std::uint64_t seed = objectSeed(scene_seed, prim, static_cast<std::uint64_t>(prim.material));
  switch (prim.material) {
    case Material::kTarmac: return tarmac(prim, hit, fp, seed);
    case Material::kPavement: return pavement(prim, hit, fp, seed);
    case Material::kKerb: return kerb(prim, hit, fp, seed);
    case Material::kGrass: return grass(prim, p, fp, seed, 1.0);
    case Material::kDirt: return dirt(prim, p, fp, seed);
    case Material::kBrick: return brick(prim, hit, fp, seed);
    case Material::kStone: return stone(prim, hit, fp, seed);
    case Material::kConcrete: return concrete(prim, hit, fp, seed);
    case Material::kRender: return render(prim, hit, fp, seed);
    case Material::kFoliage: return foliage(prim, p, fp, seed);
    case Material::kBark: return bark(prim, hit, fp, seed);
    case Material::kVehicleBody: return vehicleBody(prim, hit, p);
    case Material::kVehicleCabin: return vehicleCabin(prim, hit, p);
    case Material::kTyre: return tyre(prim, p);
    case Material::kField: return grass(prim, p, fp, seed, 4.0);
  }
  return {};
}

}  // namespace semmap::sim

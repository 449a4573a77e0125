#pragma once
// What each synthetic material looks like to the camera (procedural albedo texture) and to the
// lidar (reflectivity), and which ground-truth class it is.
//
// Textures are functions of a hit's texture coordinates (metres on the surface) and world
// position, seeded per object. They take the sample's footprint (the surface size one pixel
// covers) and replace detail finer than it with its average, so distant bricks become a
// reddish tone instead of aliasing into noise. Colours were chosen so that classes differ in
// hue and saturation the way the real ones do, with overlap (stone vs pavement, concrete vs
// tarmac), so that telling them apart is not trivial.
#include <Eigen/Core>
#include <cstdint>

#include "drivers/sim/primitives.hpp"
#include "pipeline/class_set.hpp"

namespace semmap::sim {

struct SurfaceSample {
  Eigen::Vector3f albedo = Eigen::Vector3f::Zero();  // RGB in [0,1]
  float reflectivity = 0.0f;                         // lidar return strength in [0,1]
  /// Mirror-like share (glass, paint) in [0,1]: the renderer blends in the sky colour.
  float gloss = 0.0f;
  /// Share of the lidar beam that a specular surface (car paint, car glass) mirrors away unless
  /// it meets it head-on: those returns report intensity 0 (sim::lidarIntensity).
  float mirror = 0.0f;
};

/// Primitive::material_params by material:
///   kTarmac quad:   [0] d of the left parking-bay line (> 0; 0 = none), [1] d of the right one
///                   (< 0; 0 = none), [2] centre-line dash length, [3] gap [m]. uv = (s, d).
///   kPavement quad: [0] slab length along the street, [1] slab width [m]. uv = (s, d).
///   kKerb quad:     [0] kerb stone length [m].
///   walls (kBrick, kStone, kConcrete, kRender) box: [0] storey height [m], [1] window columns
///                   on the long faces (0 = none: garden walls), [2] window width, [3] window
///                   height [m]. Box u_offset = half length, so u runs 0..length along the front.
///   others: unused.
/// Leaf class of the default ClassSet for a material (kField is grass).
ClassId materialClass(Material material);

/// Appearance of `primitive` at `hit` (world point `p`). `footprint_m` >= 0: the surface size one
/// camera pixel covers there (0 = unfiltered, e.g. for the lidar). Deterministic in scene_seed.
SurfaceSample sampleSurface(const Primitive& primitive, const Hit& hit, const Eigen::Vector3d& p,
                            double footprint_m, std::uint64_t scene_seed);

}  // namespace semmap::sim

#pragma once
// Analytic primitives of the synthetic scenes and their ray intersections: convex planar quads
// (ground strips, kerb faces), boxes rotated about the vertical (buildings, car bodies, trunks)
// and ellipsoids rotated about the vertical (bushes, tree crowns, tyres). World frame: x, y
// horizontal, z up, metres.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <optional>

namespace semmap::sim {

/// What a surface is made of: selects its texture, lidar reflectivity and ground-truth class.
enum class Material : std::uint8_t {
  kTarmac,         // road surface with lane markings
  kPavement,       // paving slabs
  kKerb,           // kerb stones (face and top); labelled pavement
  kGrass,
  kDirt,           // dirt / gravel path
  kBrick,          // brick wall with mortar lines and windows
  kStone,          // irregular natural stone
  kConcrete,       // concrete panels with glazing
  kRender,         // rendered (plastered) wall
  kFoliage,        // bushes and tree crowns
  kBark,           // tree trunks; labelled foliage (SemanticKITTI's trunk → vegetation)
  kVehicleBody,    // painted body
  kVehicleCabin,   // glass at the sides, painted roof
  kTyre,
  kField,          // the unmodelled background beyond the street: grass
};
inline constexpr int kNumMaterials = 15;

struct Ray {
  Eigen::Vector3d origin;
  Eigen::Vector3d dir;  // unit length
  Eigen::Vector3d at(double t) const { return origin + t * dir; }
};

/// kRoundedBox: a box intersected with the ellipsoid of radii `rounding` × its half extents
/// (> 1): flat in the middle of its faces, curved towards its edges and corners, like a car body.
enum class Shape : std::uint8_t { kQuad, kBox, kEllipsoid, kRoundedBox };

/// One primitive. Boxes and ellipsoids live in a local frame rotated by `yaw` about +z around
/// `centre` with half extents / radii `half`. Quads are the convex polygon `vertex[0..3]`
/// (counter-clockwise seen from the side `normal` points to) with texture frame
/// uv = uv0 + ((p - vertex[0])·u_axis, (p - vertex[0])·v_axis).
struct Primitive {
  Shape shape = Shape::kQuad;
  Material material = Material::kTarmac;
  /// Per-object identity: seeds per-object texture variation.
  std::uint32_t instance = 0;
  /// Per-object base colour (linear RGB in [0,1]); how it is used depends on the material.
  Eigen::Vector3f tint = Eigen::Vector3f::Constant(0.5f);

  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  Eigen::Vector3d half = Eigen::Vector3d::Zero();
  double cos_yaw = 1.0, sin_yaw = 0.0;

  std::array<Eigen::Vector3d, 4> vertex{Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(),
                                        Eigen::Vector3d::Zero()};
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();
  Eigen::Vector3d u_axis = Eigen::Vector3d::UnitX(), v_axis = Eigen::Vector3d::UnitY();
  Eigen::Vector2d uv0 = Eigen::Vector2d::Zero();

  /// Texture offset along a box's local x (a building's position along the street) [m].
  double u_offset = 0.0;
  /// kRoundedBox: the ellipsoid's radii over the box's half extents (> 1; larger = flatter).
  double rounding = 0.0;
  /// Material parameters, meaning per material (see materials.hpp); zero when unused.
  std::array<float, 4> material_params{};

  /// Axis-aligned bounds in the world.
  Eigen::Vector3d boundsMin() const;
  Eigen::Vector3d boundsMax() const;
  /// Maps a world point / direction into the local (yaw-rotated) frame of a box or ellipsoid.
  Eigen::Vector3d toLocal(const Eigen::Vector3d& p_world) const;
  Eigen::Vector3d dirToLocal(const Eigen::Vector3d& d_world) const;
  Eigen::Vector3d dirToWorld(const Eigen::Vector3d& d_local) const;
};

struct Hit {
  double t = 0.0;                 // distance along the (unit) ray [m]
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();  // unit, facing the ray origin
  Eigen::Vector2d uv{0.0, 0.0};   // texture coordinates [m]
  int face = -1;                  // box face: 0/1 ±x, 2/3 ±y, 4/5 ±z (local); -1 otherwise
  std::uint32_t primitive = 0;    // index in the scene
};

/// Factories. `yaw_rad` rotates the local x axis from world x towards world y.
Primitive makeBox(const Eigen::Vector3d& centre, const Eigen::Vector3d& half, double yaw_rad, Material material);
Primitive makeEllipsoid(const Eigen::Vector3d& centre, const Eigen::Vector3d& radii, double yaw_rad,
                        Material material);
/// Precondition: rounding > 1. Hits carry the box face (and its uv) whose plane is nearest.
Primitive makeRoundedBox(const Eigen::Vector3d& centre, const Eigen::Vector3d& half, double yaw_rad, Material material,
                         double rounding);
/// Convex planar quad from four vertices in order; the normal is chosen counter-clockwise.
/// Precondition: the vertices are coplanar, convex and not degenerate.
Primitive makeQuad(const std::array<Eigen::Vector3d, 4>& vertices, Material material,
                   const Eigen::Vector3d& u_axis, const Eigen::Vector3d& v_axis, const Eigen::Vector2d& uv0);

/// Nearest intersection with t in (t_min, t_max), or std::nullopt. Rays starting inside a
/// box or ellipsoid do not hit it (surfaces are seen from outside only). Quads are two-sided.
std::optional<Hit> intersect(const Primitive& primitive, const Ray& ray, double t_min, double t_max);

}  // namespace semmap::sim

#include "drivers/sim/render.hpp"

#include <algorithm>
#include <cmath>

#include "drivers/sim/materials.hpp"
#include "pipeline/class_set.hpp"

namespace semmap::sim {
namespace {

using Colour = Eigen::Vector3f;

const Colour kHorizon(0.80f, 0.85f, 0.92f);
const Colour kZenith(0.30f, 0.50f, 0.84f);
const Colour kSunLight(0.78f, 0.75f, 0.68f);
const Colour kSkyLight(0.42f, 0.46f, 0.55f);

double smoothstep(double e0, double e1, double x) {
  const double t = std::clamp((x - e0) / (e1 - e0), 0.0, 1.0);
  return t * t * (3 - 2 * t);
}

/// Lit colour of a surface point: ambient sky light (full on upward faces, 70 % on vertical
/// ones) plus sunlight unless the point is in shadow.
Colour shade(const SurfaceSample& s, const Hit& hit, const Ray& ray, const Eigen::Vector3d& p, const Scene& scene,
             const RenderParams& params, RayScratch& scratch) {
  const Eigen::Vector3d& n = hit.normal;
  const double sun_cos = n.dot(params.sun_dir_world);
  double sun = std::max(0.0, sun_cos);
  if (sun > 0.0 && params.shadows) {
    Ray shadow{p + 0.01 * n, params.sun_dir_world};
    const auto blocker = scene.intersect(shadow, 0.0, params.shadow_distance_m, scratch);
    if (blocker && blocker->primitive != scene.fieldIndex()) sun = 0.0;
  }
  const float ambient = static_cast<float>(0.7 + 0.3 * std::max(0.0, n.z()));
  Colour c = s.albedo.cwiseProduct(kSkyLight * ambient + kSunLight * static_cast<float>(sun));
  if (s.gloss > 0.0f) {
    // Glass and paint mirror the sky; more so at grazing angles (a cheap Fresnel term).
    const Eigen::Vector3d mirrored = ray.dir - 2.0 * ray.dir.dot(n) * n;
    const double grazing = 1.0 - std::abs(ray.dir.dot(n));
    const double f = s.gloss * (0.25 + 0.75 * grazing * grazing * grazing);
    const Colour reflected =
        mirrored.z() > 0 ? skyColour(mirrored, params.sun_dir_world) : Colour(0.25f, 0.25f, 0.24f);
    c = c + (reflected * 0.8f - c) * static_cast<float>(f);
  }
  return c;
}

std::uint8_t toByte(double v) { return static_cast<std::uint8_t>(std::clamp(std::lround(v), 0L, 255L)); }

}  // namespace

Colour skyColour(const Eigen::Vector3d& dir, const Eigen::Vector3d& sun_dir_world) {
  const double elevation = std::asin(std::clamp(dir.z(), -1.0, 1.0));
  Colour c = kHorizon + (kZenith - kHorizon) * static_cast<float>(smoothstep(0.0, 0.9, elevation));
  if (dir.z() > 0.01) {
    // Clouds on a plane above: coordinates dir.xy / dir.z, so they shrink towards the horizon.
    const double u = dir.x() / dir.z(), v = dir.y() / dir.z();
    const double cloud = fractalNoise2(0xc10d, u * 1.5, v * 1.5, 5, 0.02 / dir.z());
    c = c + (Colour(0.95f, 0.95f, 0.96f) - c) * static_cast<float>(0.85 * smoothstep(0.52, 0.75, cloud));
  }
  const double glow = std::pow(std::max(0.0, dir.dot(sun_dir_world)), 200.0);
  return (c + Colour::Constant(static_cast<float>(0.5 * glow))).cwiseMin(1.0f);
}

RenderedImage renderCamera(const Scene& scene, std::uint64_t texture_seed, const CameraModel& camera,
                           const Eigen::Isometry3d& T_world_camera, const RenderParams& params, Rng& rng) {
  RenderedImage out;
  out.bgr.create(camera.height, camera.width, CV_8UC3);
  out.labels.create(camera.height, camera.width, CV_8UC1);
  const Eigen::Matrix3d R = T_world_camera.linear();
  const double fx = camera.K(0, 0), fy = camera.K(1, 1);
  const double pixel_angle = 1.0 / std::sqrt(fx * fy);  // angle one pixel subtends [rad]
  const Colour haze_colour = kHorizon;
  RayScratch scratch;
  Ray ray;
  ray.origin = T_world_camera.translation();
  for (int v = 0; v < camera.height; ++v) {
    auto* bgr = out.bgr.ptr<cv::Vec3b>(v);
    auto* label = out.labels.ptr<std::uint8_t>(v);
    for (int u = 0; u < camera.width; ++u) {
      ray.dir = (R * camera.unproject(Eigen::Vector2d(u, v), 1.0)).normalized();
      const auto hit = scene.intersect(ray, 0.05, params.max_distance_m, scratch);
      Colour c;
      if (!hit) {
        c = skyColour(ray.dir, params.sun_dir_world);
        label[u] = kIgnored.value;
      } else {
        const Primitive& prim = scene.primitive(hit->primitive);
        const Eigen::Vector3d p = ray.at(hit->t);
        // The surface one pixel covers: wider at grazing angles (geometric mean of both axes).
        const double cos_view = std::max(0.05, std::abs(ray.dir.dot(hit->normal)));
        const double footprint = hit->t * pixel_angle / std::sqrt(cos_view);
        const SurfaceSample surface = sampleSurface(prim, *hit, p, footprint, texture_seed);
        c = shade(surface, *hit, ray, p, scene, params, scratch);
        const double haze = 1.0 - std::exp(-hit->t / params.haze_distance_m);
        c = c + (haze_colour - c) * static_cast<float>(haze);
        label[u] = materialClass(prim.material).value;
      }
      const double noise_b = rng.gaussian(params.image_noise), noise_g = rng.gaussian(params.image_noise),
                   noise_r = rng.gaussian(params.image_noise);
      bgr[u] = cv::Vec3b(toByte(255.0 * c.z() + noise_b), toByte(255.0 * c.y() + noise_g), toByte(255.0 * c.x() + noise_r));
    }
  }
  return out;
}

}  // namespace semmap::sim

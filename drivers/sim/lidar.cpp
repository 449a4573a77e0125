#include "drivers/sim/lidar.hpp"

#include <algorithm>
#include <cmath>

#include "drivers/sim/materials.hpp"

namespace semmap::sim {
namespace {
constexpr double kDegToRad = M_PI / 180.0;

void spread(int n, double from_deg, double to_deg, std::vector<double>& out) {
  for (int i = 0; i < n; ++i) out.push_back(n == 1 ? from_deg : from_deg + (to_deg - from_deg) * i / (n - 1));
}
}  // namespace

std::vector<double> beamElevations_deg(const LidarParams& params) {
  std::vector<double> elevations;
  const int upper = (params.beams + 1) / 2;
  spread(upper, params.upper_fov_deg, params.block_split_deg[0], elevations);
  spread(params.beams - upper, params.block_split_deg[1], params.lower_fov_deg, elevations);
  return elevations;
}

double lidarIntensity(float reflectivity, float mirror, double cos_incidence, double range_m, double u, double noise,
                      const LidarParams& params) {
  const auto unit = [](double v) { return std::isfinite(v) ? std::clamp(v, 0.0, 1.0) : 0.0; };
  const double cos_i = unit(cos_incidence);
  const double rho = unit(reflectivity);
  // A specular surface sends the beam back only near normal incidence (a cos^8 lobe).
  const double c2 = cos_i * cos_i, c4 = c2 * c2;
  const double mirrored = params.specular ? unit(mirror) * (1.0 - c4 * c4) : 0.0;
  const double r = std::isfinite(range_m) ? std::max(range_m, 0.1) : 0.1;
  const double energy = rho * cos_i * (10.0 / r) * (10.0 / r);
  const double weak =
      params.weak_return_energy > 0.0 ? 1.0 / (1.0 + energy / params.weak_return_energy) : 0.0;
  const double zero = 1.0 - (1.0 - mirrored) * (1.0 - weak);
  if (u < zero) return 0.0;
  const double w = std::clamp(params.incidence_weight, 0.0, 1.0);
  return unit(rho * (1.0 - w + w * cos_i) + noise);
}

LidarScan castLidar(const Scene& scene, std::uint64_t texture_seed, const Eigen::Isometry3d& T_world_lidar,
                    const LidarParams& params, Rng& rng) {
  const std::vector<double> elevations = beamElevations_deg(params);
  const int columns = std::max(1, static_cast<int>(std::lround(360.0 / params.azimuth_step_deg)));
  std::vector<double> cos_el, sin_el;
  for (double e : elevations) {
    cos_el.push_back(std::cos(e * kDegToRad));
    sin_el.push_back(std::sin(e * kDegToRad));
  }
  const Eigen::Matrix3d R = T_world_lidar.linear();
  RayScratch scratch;
  std::vector<Eigen::Vector4f> points;
  std::vector<ClassId> labels;
  points.reserve(static_cast<std::size_t>(columns) * elevations.size());
  labels.reserve(points.capacity());

  Ray ray;
  ray.origin = T_world_lidar.translation();
  for (int c = 0; c < columns; ++c) {
    const double azimuth = M_PI - 2.0 * M_PI * c / columns;
    const double ca = std::cos(azimuth), sa = std::sin(azimuth);
    for (std::size_t b = 0; b < elevations.size(); ++b) {
      const Eigen::Vector3d dir_lidar(cos_el[b] * ca, cos_el[b] * sa, sin_el[b]);
      ray.dir = R * dir_lidar;
      const auto hit = scene.intersect(ray, params.min_range_m, params.max_range_m, scratch);
      // Draw the noise whether or not there is a return, so one ray's outcome does not shift
      // the random stream of all later rays (scenes that differ locally stay comparable).
      const bool lost = rng.bernoulli(params.dropout);
      const double range_noise = rng.gaussian(params.range_noise_m);
      const double intensity_noise = rng.gaussian(params.intensity_noise);
      const double intensity_draw = rng.uniform();
      if (!hit || lost) continue;
      const Primitive& prim = scene.primitive(hit->primitive);
      const Eigen::Vector3d p_world = ray.at(hit->t);
      const SurfaceSample surface = sampleSurface(prim, *hit, p_world, 0.0, texture_seed);
      const double incidence = std::abs(hit->normal.dot(ray.dir));
      const double range = std::max(params.min_range_m, hit->t + range_noise);
      const double intensity = lidarIntensity(surface.reflectivity, surface.mirror, incidence, range, intensity_draw,
                                              intensity_noise, params);
      const Eigen::Vector3d p = dir_lidar * range;
      points.emplace_back(static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z()),
                          static_cast<float>(intensity));
      labels.push_back(materialClass(prim.material));
    }
  }
  LidarScan scan;
  scan.points.resize(static_cast<Eigen::Index>(points.size()), 4);
  for (std::size_t i = 0; i < points.size(); ++i) scan.points.row(static_cast<Eigen::Index>(i)) = points[i].transpose();
  scan.labels = std::move(labels);
  return scan;
}

}  // namespace semmap::sim

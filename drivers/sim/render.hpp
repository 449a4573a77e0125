#pragma once
// Renders what a pinhole camera sees of a Scene: one ray per pixel centre, procedural textures
// (materials.hpp) lit by a sun (Lambert, with cast shadows) and a sky-blue ambient term that
// is weaker on vertical faces, glossy surfaces mirroring the sky, distance haze, a sky
// gradient with clouds, and Gaussian pixel noise. Also returns the per-pixel ground truth.
// Deliberately simple: no anti-aliasing beyond texture filtering, no inter-reflections, no
// lens distortion, no motion blur or exposure control.
#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "drivers/sim/random.hpp"
#include "drivers/sim/scene.hpp"
#include "pipeline/camera.hpp"

namespace semmap::sim {

struct RenderParams {
  /// Unit vector towards the sun, world frame (ENU).
  Eigen::Vector3d sun_dir_world = Eigen::Vector3d(-0.54, 0.54, 0.64).normalized();
  double max_distance_m = 500.0;    // beyond: sky
  double haze_distance_m = 900.0;   // distance at which haze reaches 63 %
  bool shadows = true;              // cast shadow rays towards the sun
  double shadow_distance_m = 60.0;  // longest shadow ray
  double image_noise = 3.0;         // 1σ per channel, 8-bit levels
};

struct RenderedImage {
  cv::Mat bgr;     // CV_8UC3
  cv::Mat labels;  // CV_8UC1 ClassId values; 255 (kIgnored) for sky
};

/// Precondition: camera.isValid() and distortion zero. Deterministic for a given `rng` state.
RenderedImage renderCamera(const Scene& scene, std::uint64_t texture_seed, const CameraModel& camera,
                           const Eigen::Isometry3d& T_world_camera, const RenderParams& params, Rng& rng);

/// The sky colour (RGB in [0,1]) seen in world direction `dir` (unit).
Eigen::Vector3f skyColour(const Eigen::Vector3d& dir, const Eigen::Vector3d& sun_dir_world);

}  // namespace semmap::sim

#include "drivers/sim/target.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "drivers/extrinsic.hpp"
#include "drivers/sim/random.hpp"
#include "drivers/sim/uri.hpp"
#include "pipeline/error.hpp"

namespace semmap {
namespace {

constexpr double kDegToRad = M_PI / 180.0;
constexpr double kTopElevationDeg = 2.0;       // HDL-64E-like vertical field
constexpr double kBottomElevationDeg = -24.9;
constexpr double kMaxRangeM = 100.0;
constexpr int kPoseAttempts = 500;

// ---------------------------------------------------------------------------------------------
// The scene: a few analytic surfaces, ray-cast exactly.

enum Material : int { kSky = -1, kGround = 0, kBackdrop = 1, kBackgroundBoard = 2, kForegroundBoard = 3, kPost = 4 };

struct Hit {
  double t = INFINITY;  // distance along the unit ray [m]
  int material = kSky;
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();
};

/// A flat rectangle (zero thickness, two-sided).
struct RectSurface {
  Eigen::Vector3d centre, ex, ey, normal;
  double half_x, half_y;
  int material;

  void intersect(const Eigen::Vector3d& o, const Eigen::Vector3d& d, Hit* hit) const {
    const double denom = normal.dot(d);
    if (std::abs(denom) < 1e-12) return;
    const double t = normal.dot(centre - o) / denom;
    if (!(t > 1e-6) || t >= hit->t) return;
    const Eigen::Vector3d q = o + t * d - centre;
    if (std::abs(ex.dot(q)) > half_x || std::abs(ey.dot(q)) > half_y) return;
    *hit = {t, material, normal};
  }
};

/// An oriented box (the target's post), slab test.
struct BoxSurface {
  Eigen::Vector3d centre;
  Eigen::Matrix3d axes;  // columns
  Eigen::Vector3d half;
  int material;

  void intersect(const Eigen::Vector3d& o, const Eigen::Vector3d& d, Hit* hit) const {
    const Eigen::Vector3d lo = axes.transpose() * (o - centre), ld = axes.transpose() * d;
    double t0 = 0.0, t1 = hit->t;
    int axis = -1;
    for (int i = 0; i < 3; ++i) {
      if (std::abs(ld[i]) < 1e-12) {
        if (std::abs(lo[i]) > half[i]) return;
        continue;
      }
      double a = (-half[i] - lo[i]) / ld[i], b = (half[i] - lo[i]) / ld[i];
      if (a > b) std::swap(a, b);
      if (a > t0) t0 = a, axis = i;
      t1 = std::min(t1, b);
      if (t0 > t1) return;
    }
    if (axis < 0 || !(t0 > 1e-6) || t0 >= hit->t) return;
    *hit = {t0, material, axes.col(axis) * (ld[axis] > 0 ? -1.0 : 1.0)};
  }
};

struct Scene {
  std::vector<RectSurface> rects;
  std::vector<BoxSurface> boxes;

  Hit cast(const Eigen::Vector3d& o, const Eigen::Vector3d& d) const {
    Hit hit;
    if (d.z() < -1e-9) {  // the ground plane z = 0
      const double t = -o.z() / d.z();
      if (t > 1e-6 && t < kMaxRangeM) hit = {t, kGround, Eigen::Vector3d::UnitZ()};
    }
    for (const auto& r : rects) r.intersect(o, d, &hit);
    for (const auto& b : boxes) b.intersect(o, d, &hit);
    if (hit.t > kMaxRangeM) hit = Hit{};
    return hit;
  }
};

/// The target's two boards, its post and the backdrop, for a target pose in the world.
Scene buildScene(const calib::TargetSpec& spec, const Eigen::Isometry3d& T_world_target, double backdrop_gap_m,
                 bool with_target) {
  Scene s;
  const Eigen::Matrix3d R = T_world_target.linear();
  const Eigen::Vector3d c = T_world_target.translation();
  if (with_target) {
    s.rects.push_back({c, R.col(0), R.col(1), R.col(2), 0.5 * spec.background_width_m, 0.5 * spec.background_height_m,
                       kBackgroundBoard});
    const Eigen::Vector3d fc =
        T_world_target * Eigen::Vector3d(spec.foreground_offset_x_m, spec.foreground_offset_y_m, spec.standoff_m);
    s.rects.push_back({fc, R.col(0), R.col(1), R.col(2), 0.5 * spec.foreground_width_m, 0.5 * spec.foreground_height_m,
                       kForegroundBoard});
    // A vertical post 0.1 m behind the board, from the ground up to the board's centre.
    Eigen::Vector3d back = -R.col(2);
    back.z() = 0.0;
    back = back.norm() > 1e-6 ? Eigen::Vector3d(back.normalized()) : Eigen::Vector3d::UnitX();
    const Eigen::Vector3d up = Eigen::Vector3d::UnitZ();
    Eigen::Matrix3d axes;
    axes << up.cross(back), up, back;
    const Eigen::Vector3d base = c + 0.1 * back;
    s.boxes.push_back({Eigen::Vector3d(base.x(), base.y(), 0.5 * c.z()), axes, Eigen::Vector3d(0.025, 0.5 * c.z(), 0.025), kPost});
  }
  // The blue backdrop: a wall facing the sensors behind the target.
  Eigen::Vector3d view = c;
  view.z() = 0.0;
  const double dist = view.norm();
  view /= dist;
  const Eigen::Vector3d wall_centre(view.x() * (dist + backdrop_gap_m), view.y() * (dist + backdrop_gap_m), 3.5);
  const Eigen::Vector3d ex = Eigen::Vector3d::UnitZ().cross(-view);
  s.rects.push_back({wall_centre, ex, Eigen::Vector3d::UnitZ(), -view, 7.0, 3.5, kBackdrop});
  return s;
}

// ---------------------------------------------------------------------------------------------
// Sensors

struct MaterialLook {
  cv::Vec3f bgr;       // [0,255]
  float reflectivity;  // lidar intensity [0,1]
};

MaterialLook lookOf(int material, const calib::TargetSpec& spec) {
  auto v = [](const calib::Bgr& c) { return cv::Vec3f(float(c.b), float(c.g), float(c.r)); };
  switch (material) {
    case kGround: return {cv::Vec3f(82, 84, 86), 0.15f};
    case kBackdrop: return {v(spec.surround_colour), 0.35f};
    case kBackgroundBoard: return {v(spec.background_colour), 0.85f};
    case kForegroundBoard: return {v(spec.foreground_colour), 0.55f};
    case kPost: return {cv::Vec3f(45, 45, 48), 0.2f};
    default: return {cv::Vec3f(235, 215, 190), 0.0f};  // sky
  }
}

Eigen::Vector3d rayDirection(double azimuth, double elevation) {
  return {std::cos(elevation) * std::cos(azimuth), std::cos(elevation) * std::sin(azimuth), std::sin(elevation)};
}

/// One range return of a beam whose footprint may straddle surfaces (problem (B) of Sec. 5.1).
struct BeamReturn {
  bool valid = false;
  double range = 0.0;
  int material = kSky;
};

BeamReturn castBeam(const Scene& scene, const Eigen::Vector3d& origin, double az, double el, double footprint_rad,
                    double mixed_probability, sim::Rng& rng) {
  const Hit centre = scene.cast(origin, rayDirection(az, el));
  // Four rays on the rim of the beam's footprint.
  const double daz = footprint_rad / std::max(std::cos(el), 0.1);
  const double offsets[4][2] = {{daz, 0}, {-daz, 0}, {0, footprint_rad}, {0, -footprint_rad}};
  double sum = centre.material != kSky ? centre.t : 0.0;
  int hits = centre.material != kSky ? 1 : 0;
  bool straddles = false;
  for (const auto& off : offsets) {
    const Hit h = scene.cast(origin, rayDirection(az + off[0], el + off[1]));
    if (h.material == kSky) {
      straddles = true;
      continue;
    }
    if (centre.material == kSky || std::abs(h.t - centre.t) > 0.05) straddles = true;
    sum += h.t;
    ++hits;
  }
  BeamReturn r;
  r.material = centre.material;
  if (straddles && rng.bernoulli(mixed_probability)) {
    // A mixed return: the echo energy of both surfaces merges into one range in between.
    if (hits >= 3) {
      r.valid = true;
      r.range = sum / hits;
      if (r.material == kSky) r.material = kBackdrop;
    }
    return r;
  }
  if (centre.material == kSky) return r;
  r.valid = true;
  r.range = centre.t;
  return r;
}

PointMatrix simulateScan(const Scene& scene, const calib::TargetSpec& spec, const SimTargetParams& p, sim::Rng& rng) {
  const Eigen::Vector3d origin(0, 0, p.lidar_height_m);
  const double step = p.azimuth_step_deg * kDegToRad;
  const double footprint = 0.5e-3 * p.beam_divergence_mrad;
  std::vector<float> data;
  data.reserve(static_cast<std::size_t>(p.revolutions) * p.beams * 2200 * 4);
  for (int rev = 0; rev < p.revolutions; ++rev) {
    const double phase = rng.uniform(0.0, step);  // each turn fires at slightly different azimuths
    for (int beam = 0; beam < p.beams; ++beam) {
      const double el = (kTopElevationDeg + (kBottomElevationDeg - kTopElevationDeg) * beam / std::max(p.beams - 1, 1)) * kDegToRad;
      for (double az = -M_PI + phase; az < M_PI; az += step) {
        const BeamReturn b = castBeam(scene, origin, az, el, footprint, p.mixed, rng);
        if (!b.valid || rng.bernoulli(p.dropout)) continue;
        const double range = b.range + rng.gaussian(p.noise_m);
        if (!(range > 0.1)) continue;
        const Eigen::Vector3d x = range * rayDirection(az, el);
        const float intensity =
            std::clamp(lookOf(b.material, spec).reflectivity + static_cast<float>(rng.gaussian(0.02)), 0.0f, 1.0f);
        data.insert(data.end(), {float(x.x()), float(x.y()), float(x.z()), intensity});
      }
    }
  }
  PointMatrix points(static_cast<Eigen::Index>(data.size() / 4), 4);
  std::copy(data.begin(), data.end(), points.data());
  return points;
}

/// Shaded colour of a surface hit seen along `d`.
cv::Vec3f shade(const Hit& h, const Eigen::Vector3d& o, const Eigen::Vector3d& d, const calib::TargetSpec& spec,
                const Eigen::Vector3d& light, std::uint64_t texture_seed) {
  MaterialLook look = lookOf(h.material, spec);
  if (h.material == kSky) return look.bgr;
  Eigen::Vector3d n = h.normal;
  if (n.dot(d) > 0) n = -n;
  float factor = static_cast<float>(0.72 + 0.28 * std::max(0.0, n.dot(light)));
  if (h.material == kGround) {
    const Eigen::Vector3d p = o + h.t * d;
    factor *= static_cast<float>(0.8 + 0.4 * sim::fractalNoise2(texture_seed, p.x() * 4.0, p.y() * 4.0, 4));
  }
  return look.bgr * factor;
}

cv::Mat renderImage(const Scene& scene, const CameraModel& cam, const Eigen::Isometry3d& T_world_camera,
                    const calib::TargetSpec& spec, const SimTargetParams& p, sim::Rng& rng) {
  const Eigen::Vector3d o = T_world_camera.translation();
  const Eigen::Matrix3d R = T_world_camera.linear();
  const Eigen::Vector3d light = (Eigen::Vector3d(0, 0, 1) - T_world_camera.linear().col(2)).normalized();
  const std::uint64_t texture_seed = sim::hashCombine(p.seed, 0x7e57);
  auto rayAt = [&](double u, double v) {
    return (R * cam.unproject(Eigen::Vector2d(u, v), 1.0)).normalized();
  };
  cv::Mat3f img(cam.height, cam.width);
  cv::Mat1i id(cam.height, cam.width);
  for (int v = 0; v < cam.height; ++v)
    for (int u = 0; u < cam.width; ++u) {
      const Eigen::Vector3d d = rayAt(u, v);
      const Hit h = scene.cast(o, d);
      id(v, u) = h.material;
      img(v, u) = shade(h, o, d, spec, light, texture_seed);
    }
  // Anti-aliasing: pixels on a material boundary are the mean of 4×4 sub-samples.
  constexpr int kSub = 4;
  for (int v = 0; v < cam.height; ++v)
    for (int u = 0; u < cam.width; ++u) {
      bool boundary = false;
      for (int dv = -1; dv <= 1 && !boundary; ++dv)
        for (int du = -1; du <= 1; ++du) {
          const int uu = u + du, vv = v + dv;
          if (uu >= 0 && vv >= 0 && uu < cam.width && vv < cam.height && id(vv, uu) != id(v, u)) {
            boundary = true;
            break;
          }
        }
      if (!boundary) continue;
      cv::Vec3f sum(0, 0, 0);
      for (int i = 0; i < kSub; ++i)
        for (int j = 0; j < kSub; ++j) {
          const Eigen::Vector3d d = rayAt(u - 0.5 + (j + 0.5) / kSub, v - 0.5 + (i + 0.5) / kSub);
          sum += shade(scene.cast(o, d), o, d, spec, light, texture_seed);
        }
      img(v, u) = sum / float(kSub * kSub);
    }
  if (p.blur_px > 0.0) cv::GaussianBlur(img, img, cv::Size(0, 0), p.blur_px);
  cv::Mat out(cam.height, cam.width, CV_8UC3);
  for (int v = 0; v < cam.height; ++v)
    for (int u = 0; u < cam.width; ++u)
      for (int k = 0; k < 3; ++k)
        out.at<cv::Vec3b>(v, u)[k] =
            cv::saturate_cast<std::uint8_t>(img(v, u)[k] + static_cast<float>(rng.gaussian(p.image_noise)));
  return out;
}

// ---------------------------------------------------------------------------------------------
// Poses

Eigen::Matrix3d rotationRpy(double roll, double pitch, double yaw) {
  return (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

/// Target in the lidar frame: facing the lidar, then turned by yaw (about its y), pitch (x), roll (z).
Eigen::Isometry3d targetPose(double distance, double bearing, double elevation, double yaw, double pitch, double roll) {
  const Eigen::Vector3d centre = distance * rayDirection(bearing, elevation);
  const Eigen::Vector3d z = -Eigen::Vector3d(std::cos(bearing), std::sin(bearing), 0.0);
  const Eigen::Vector3d y = Eigen::Vector3d::UnitZ();
  Eigen::Matrix3d base;
  base << y.cross(z), y, z;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = base * Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitY()).toRotationMatrix() *
               Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitX()).toRotationMatrix() *
               Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T.translation() = centre;
  return T;
}

/// Every corner inside the camera image (margin) and the lidar's vertical field (margin).
bool poseVisible(const calib::TargetSpec& spec, const Eigen::Isometry3d& T_lidar_target, const CameraModel& cam,
                 const Eigen::Isometry3d& T_camera_lidar, double lidar_height_m) {
  for (const auto& c : calib::transformCorners(T_lidar_target, calib::modelCorners(spec))) {
    if (!cam.inFrustum(T_camera_lidar * c, 20.0, 0.5)) return false;
    const double el = std::atan2(c.z(), std::hypot(c.x(), c.y())) / kDegToRad;
    if (el > kTopElevationDeg - 0.8 || el < kBottomElevationDeg + 0.8) return false;
    if (c.z() + lidar_height_m < 0.3) return false;  // keep the board above the ground
  }
  return true;
}

std::string stripTargetKey(const std::string& uri, std::optional<std::string>* target) {
  const auto q = uri.find('?');
  if (q == std::string::npos) return uri;
  std::string rebuilt = uri.substr(0, q + 1);
  std::stringstream ss(uri.substr(q + 1));
  std::string pair;
  bool first = true;
  while (std::getline(ss, pair, '&')) {
    if (pair.rfind("target=", 0) == 0) {
      if (*target) throw Error(ErrorKind::kInvalidArgument, "target", "given more than once");
      *target = pair.substr(7);
      if (target->value().empty()) throw Error(ErrorKind::kInvalidArgument, "target", "empty value");
      continue;
    }
    if (!first) rebuilt += '&';
    rebuilt += pair;
    first = false;
  }
  return rebuilt;
}

calib::TargetSpec loadTarget(const std::optional<std::string>& path) {
  if (!path) return calib::TargetSpec{};
  std::ifstream in(*path);
  if (!in) throw Error(ErrorKind::kNotFound, *path, "cannot open target file");
  return calib::parseTargetSpec(in, *path);
}

}  // namespace

SimTargetParams SimTargetParams::fromUri(const std::string& uri) {
  SimTargetParams p;
  const std::string rest = stripTargetKey(uri, &p.target);
  sim::UriQuery q(rest, "target");
  if (auto v = q.unsignedInteger("seed")) p.seed = *v;
  if (auto v = q.integer("poses", 1, 1000)) p.poses = static_cast<int>(*v);
  if (auto v = q.boolean("visible")) p.visible = *v;
  if (auto v = q.number("distance_min_m", 1.0, 30.0)) p.distance_min_m = *v;
  if (auto v = q.number("distance_max_m", 1.0, 30.0)) p.distance_max_m = *v;
  if (p.distance_max_m < p.distance_min_m)
    throw Error(ErrorKind::kInvalidArgument, "distance_max_m", "must be >= distance_min_m");
  if (auto v = q.number("max_yaw_deg", 0.0, 89.0)) p.max_yaw_deg = *v;
  if (auto v = q.number("max_pitch_deg", 0.0, 45.0)) p.max_pitch_deg = *v;
  if (auto v = q.number("min_roll_deg", 0.0, 44.0)) p.min_roll_deg = *v;
  if (auto v = q.number("max_roll_deg", 0.0, 44.0)) p.max_roll_deg = *v;
  if (p.max_roll_deg < p.min_roll_deg) throw Error(ErrorKind::kInvalidArgument, "max_roll_deg", "must be >= min_roll_deg");
  if (auto v = q.number("yaw_deg", -89.9, 89.9)) p.yaw_deg = *v;
  if (auto v = q.integer("revolutions", 1, 100)) p.revolutions = static_cast<int>(*v);
  if (auto v = q.integer("beams", 8, 256)) p.beams = static_cast<int>(*v);
  if (auto v = q.number("azimuth_step_deg", 0.01, 2.0)) p.azimuth_step_deg = *v;
  if (auto v = q.number("beam_divergence_mrad", 0.0, 20.0)) p.beam_divergence_mrad = *v;
  if (auto v = q.number("noise_m", 0.0, 0.2)) p.noise_m = *v;
  if (auto v = q.number("dropout", 0.0, 0.9)) p.dropout = *v;
  if (auto v = q.number("mixed", 0.0, 1.0)) p.mixed = *v;
  if (auto v = q.number("lidar_height_m", 0.3, 5.0)) p.lidar_height_m = *v;
  if (auto v = q.integer("width", 64, 8192)) p.width = static_cast<int>(*v);
  if (auto v = q.integer("height", 48, 8192)) p.height = static_cast<int>(*v);
  if (auto v = q.number("fx", 50.0, 20000.0)) p.fx = *v;
  if (auto v = q.number("image_noise", 0.0, 50.0)) p.image_noise = *v;
  if (auto v = q.number("blur_px", 0.0, 5.0)) p.blur_px = *v;
  if (auto v = q.number("calib_offset_deg", 0.0, 10.0)) p.calib_offset_deg = *v;
  if (auto v = q.number("calib_offset_m", 0.0, 0.5)) p.calib_offset_m = *v;
  if (auto v = q.choice("calib", {"true", "nominal"})) p.frame_extrinsic_is_true = *v == "true";
  q.rejectUnknown(
      "seed, poses, target, visible, distance_min_m, distance_max_m, max_yaw_deg, max_pitch_deg, min_roll_deg, max_roll_deg, "
      "yaw_deg, revolutions, beams, azimuth_step_deg, beam_divergence_mrad, noise_m, dropout, mixed, lidar_height_m, "
      "width, height, fx, image_noise, blur_px, calib_offset_deg, calib_offset_m, calib");
  return p;
}

Eigen::Isometry3d SimTargetSource::nominalTCameraLidar() {
  // KITTI-like: camera 0.27 m ahead of and 0.08 m below the lidar, looking along the lidar's x.
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() << 0, -1, 0, 0, 0, -1, 1, 0, 0;
  T.translation() = -(T.linear() * Eigen::Vector3d(0.27, 0.0, -0.08));
  return T;
}

SimTargetSource::SimTargetSource(const SimTargetParams& params, std::string uri)
    : params_(params), spec_(loadTarget(params.target)) {
  camera_.K << params.fx, 0, 0.5 * (params.width - 1), 0, params.fx, 0.5 * (params.height - 1), 0, 0, 1;
  camera_.width = params.width;
  camera_.height = params.height;

  sim::Rng rng(sim::hashCombine(params.seed, 0xca11b));
  const double a = params.calib_offset_deg * kDegToRad, m = params.calib_offset_m;
  Eigen::Isometry3d offset = Eigen::Isometry3d::Identity();
  offset.linear() = rotationRpy(rng.uniform(-a, a), rng.uniform(-a, a), rng.uniform(-a, a));
  offset.translation() = Eigen::Vector3d(rng.uniform(-m, m), rng.uniform(-m, m), rng.uniform(-m, m));
  T_camera_lidar_true_ = nominalTCameraLidar() * offset;

  const double half_fov = std::atan(0.5 * params.width / params.fx);
  for (int i = 0; i < params.poses; ++i) {
    sim::Rng pr(sim::hashCombine(params.seed, 0x9053 + static_cast<std::uint64_t>(i)));
    bool found = false;
    for (int attempt = 0; attempt < kPoseAttempts && !found; ++attempt) {
      const double distance = pr.uniform(params.distance_min_m, params.distance_max_m);
      const double bearing = pr.uniform(-0.8 * half_fov, 0.8 * half_fov);
      const double elevation = pr.uniform(-14.0, 0.0) * kDegToRad;
      const double yaw = params.yaw_deg ? *params.yaw_deg * kDegToRad : pr.uniform(-1.0, 1.0) * params.max_yaw_deg * kDegToRad;
      const double pitch = pr.uniform(-1.0, 1.0) * params.max_pitch_deg * kDegToRad;
      const double roll = (pr.bernoulli(0.5) ? 1.0 : -1.0) * pr.uniform(params.min_roll_deg, params.max_roll_deg) * kDegToRad;
      const Eigen::Isometry3d T = targetPose(distance, bearing, elevation, yaw, pitch, roll);
      if (poseVisible(spec_, T, camera_, T_camera_lidar_true_, params.lidar_height_m)) {
        T_lidar_target_.push_back(T);
        found = true;
      }
    }
    if (!found)
      throw Error(ErrorKind::kInvalidArgument, "distance_min_m",
                  "no target pose within the camera's and the lidar's fields of view for pose " + std::to_string(i) +
                      " (try other distances, a wider camera or a smaller target)");
  }

  info_.format = "sim";
  info_.path = std::move(uri);
  info_.frames = static_cast<std::size_t>(params.poses);
  info_.has_images = true;
  info_.has_scans = true;
  info_.image_width = params.width;
  info_.image_height = params.height;
  info_.points_per_scan = 0;  // not known before the scan is ray-cast
  info_.calibration_summary =
      describeCalibration(camera_, params.frame_extrinsic_is_true ? T_camera_lidar_true_ : nominalTCameraLidar());
  info_.true_T_camera_lidar = T_camera_lidar_true_;
}

SimTargetSource::~SimTargetSource() = default;

const Eigen::Isometry3d& SimTargetSource::trueTLidarTarget(std::size_t i) const {
  if (i >= T_lidar_target_.size())
    throw Error(ErrorKind::kNotFound, info_.path, "pose " + std::to_string(i) + " of " + std::to_string(T_lidar_target_.size()));
  return T_lidar_target_[i];
}

Frame SimTargetSource::frame(std::size_t i) const {
  if (i >= size())
    throw Error(ErrorKind::kNotFound, info_.path, "frame " + std::to_string(i) + " of " + std::to_string(size()));
  sim::Rng rng(sim::hashCombine(params_.seed, 0xf4a3e + static_cast<std::uint64_t>(i)));
  Eigen::Isometry3d T_world_lidar = Eigen::Isometry3d::Identity();
  T_world_lidar.translation() = Eigen::Vector3d(0, 0, params_.lidar_height_m);
  const double backdrop_gap = rng.uniform(1.5, 3.0);
  const Scene scene = buildScene(spec_, T_world_lidar * T_lidar_target_[i], backdrop_gap, params_.visible);

  Frame f;
  f.stamp_ns = static_cast<std::int64_t>(i) * 1'000'000'000;  // separate stationary captures
  f.id = "sim:target#" + std::to_string(i);
  f.camera = camera_;
  f.T_camera_lidar = params_.frame_extrinsic_is_true ? T_camera_lidar_true_ : nominalTCameraLidar();
  f.points_lidar = simulateScan(scene, spec_, params_, rng);
  f.image_bgr = renderImage(scene, camera_, T_world_lidar * T_camera_lidar_true_.inverse(), spec_, params_, rng);
  Pose pose;
  pose.T_world_lidar = T_world_lidar;
  pose.source = "sim";
  f.pose = pose;
  return f;
}

std::unique_ptr<FrameSource> openSimTarget(const std::string& uri) {
  return std::make_unique<SimTargetSource>(SimTargetParams::fromUri(uri), uri);
}

}  // namespace semmap

#include "drivers/sim/street.hpp"

#include <cmath>
#include <iomanip>
#include <sstream>

#include "drivers/sim/gps_ins.hpp"
#include "drivers/sim/lidar.hpp"
#include "drivers/sim/random.hpp"
#include "drivers/sim/render.hpp"
#include "drivers/sim/street_scene.hpp"
#include "drivers/sim/uri.hpp"
#include "pipeline/error.hpp"

namespace semmap {
namespace {

constexpr double kDegToRad = M_PI / 180.0;
/// 2008-06-01T06:00:00Z, the stamp of frame 0 (an arbitrary fixed epoch, the paper's year).
constexpr std::int64_t kEpochNs = 1212300000LL * 1000000000LL;
constexpr double kDefaultSpeed_mps = 8.0;
constexpr double kKittiWidth_px = 1242.0, kKittiFx_px = 721.5377;

const char* const kValidKeys =
    "frames, seed, length_m, speed_mps, period_s, curviness, width, height, fx, beams, azimuth_step_deg, "
    "max_range_m, lidar_height_m, calib_offset_deg, calib_offset_m, calib, camera, lidar, noise, range_noise_m, "
    "intensity_noise, dropout, intensity_incidence, weak_return_energy, specular, image_noise, gps_sigma_m, heading_sigma_deg, gps_tau_s, origin, sun_azimuth_deg, "
    "sun_elevation_deg";

// Independent random streams, so that e.g. changing the noise never changes the scene.
enum Stream : std::uint64_t { kHeading = 1, kExtrinsic = 2, kPoseNoise = 3, kLidarNoise = 4, kImageNoise = 5, kMotion = 6 };

std::uint64_t streamSeed(std::uint64_t seed, Stream stream, std::uint64_t index = 0) {
  return sim::hashCombine(sim::hashCombine(seed, stream), index);
}

/// Speed and street length from the (possibly unset) frames / length / speed triple.
void resolveDrive(const SimStreetParams& p, double* speed_mps, double* street_length_m) {
  const double steps = static_cast<double>(p.frames > 0 ? p.frames - 1 : 0);
  if (p.speed_mps) {
    *speed_mps = *p.speed_mps;
  } else if (p.length_m && steps > 0) {
    *speed_mps = *p.length_m / (steps * p.frame_period_s);
  } else {
    *speed_mps = kDefaultSpeed_mps;
  }
  const double drive = steps * p.frame_period_s * *speed_mps;
  *street_length_m = p.length_m ? *p.length_m : drive;
  if (drive > *street_length_m + 1e-6) {
    std::ostringstream msg;
    msg << "the drive (" << p.frames << " frames at " << *speed_mps << " m/s = " << drive
        << " m) is longer than length_m = " << *street_length_m;
    throw Error(ErrorKind::kInvalidArgument, "speed_mps", msg.str());
  }
}

CameraModel makeCamera(const SimStreetParams& p) {
  CameraModel camera;
  const double fx = p.fx_px ? *p.fx_px : kKittiFx_px * p.width / kKittiWidth_px;
  camera.K << fx, 0.0, 0.5 * (p.width - 1), 0.0, fx, 0.5 * (p.height - 1), 0.0, 0.0, 1.0;
  camera.width = p.width;
  camera.height = p.height;
  return camera;
}

sim::GpsInsNoiseParams gpsNoise(const SimStreetParams& p) {
  sim::GpsInsNoiseParams g;
  g.horizontal_sigma_m = p.noise * p.gps_sigma_m;
  g.vertical_sigma_m = 1.5 * p.noise * p.gps_sigma_m;
  g.heading_sigma_deg = p.noise * p.heading_sigma_deg;
  g.tilt_sigma_deg = 0.2 * p.noise * p.heading_sigma_deg;
  g.tau_s = p.gps_tau_s;
  g.period_s = p.frame_period_s;
  return g;
}

/// The car's small motions about the lane centre: lateral wander and suspension roll / pitch,
/// smooth functions of the distance driven with seed-dependent phases.
struct BodyMotion {
  double phase[4];
  explicit BodyMotion(std::uint64_t seed) {
    sim::Rng rng(seed);
    for (double& p : phase) p = rng.uniform(0.0, 2.0 * M_PI);
  }
  double lateral_m(double s) const { return 0.2 * std::sin(2.0 * M_PI * s / 70.0 + phase[0]); }
  double lateralSlope(double s) const { return 0.2 * 2.0 * M_PI / 70.0 * std::cos(2.0 * M_PI * s / 70.0 + phase[0]); }
  double roll_rad(double s) const { return 0.2 * kDegToRad * std::sin(2.0 * M_PI * s / 17.0 + phase[1]); }
  double pitch_rad(double s) const { return 0.3 * kDegToRad * std::sin(2.0 * M_PI * s / 11.0 + phase[2]); }
  double heave_m(double s) const { return 0.01 * std::sin(2.0 * M_PI * s / 7.0 + phase[3]); }
};

}  // namespace

// ------------------------------------------------------------------------------ parameters

bool SimStreetParams::isValid(std::string* key, std::string* why) const {
  auto fail = [&](const char* k, const char* w) {
    if (key) *key = k;
    if (why) *why = w;
    return false;
  };
  auto finite = [](double v) { return std::isfinite(v); };
  if (frames < 1 || frames > 1'000'000) return fail("frames", "must be in [1, 1000000]");
  if (length_m && !(finite(*length_m) && *length_m > 0.0 && *length_m <= 100'000.0)) return fail("length_m", "must be in (0, 100000]");
  if (speed_mps && !(finite(*speed_mps) && *speed_mps > 0.0 && *speed_mps <= 100.0)) return fail("speed_mps", "must be in (0, 100]");
  if (!(frame_period_s >= 0.001 && frame_period_s <= 10.0)) return fail("period_s", "must be in [0.001, 10]");
  if (!(curviness >= 0.0 && curviness <= 1.0)) return fail("curviness", "must be in [0, 1]");
  if (width < 16 || width > 8192) return fail("width", "must be in [16, 8192]");
  if (height < 16 || height > 8192) return fail("height", "must be in [16, 8192]");
  if (fx_px && !(finite(*fx_px) && *fx_px >= 1.0 && *fx_px <= 100'000.0)) return fail("fx", "must be in [1, 100000]");
  if (beams < 1 || beams > 256) return fail("beams", "must be in [1, 256]");
  if (!(azimuth_step_deg >= 0.01 && azimuth_step_deg <= 10.0)) return fail("azimuth_step_deg", "must be in [0.01, 10]");
  if (!(max_range_m >= 2.0 && max_range_m <= 300.0)) return fail("max_range_m", "must be in [2, 300]");
  if (!(lidar_height_m >= 0.5 && lidar_height_m <= 5.0)) return fail("lidar_height_m", "must be in [0.5, 5]");
  if (!(calib_offset_deg >= 0.0 && calib_offset_deg <= 10.0)) return fail("calib_offset_deg", "must be in [0, 10]");
  if (!(calib_offset_m >= 0.0 && calib_offset_m <= 0.5)) return fail("calib_offset_m", "must be in [0, 0.5]");
  if (!camera && !lidar) return fail("camera", "camera=0 and lidar=0 leave nothing to generate");
  if (!(noise >= 0.0 && noise <= 10.0)) return fail("noise", "must be in [0, 10]");
  if (!(range_noise_m >= 0.0 && range_noise_m <= 1.0)) return fail("range_noise_m", "must be in [0, 1]");
  if (!(intensity_noise >= 0.0 && intensity_noise <= 1.0)) return fail("intensity_noise", "must be in [0, 1]");
  if (!(dropout >= 0.0 && dropout <= 0.99)) return fail("dropout", "must be in [0, 0.99]");
  if (!(intensity_incidence >= 0.0 && intensity_incidence <= 1.0)) return fail("intensity_incidence", "must be in [0, 1]");
  if (!(weak_return_energy >= 0.0 && weak_return_energy <= 1.0)) return fail("weak_return_energy", "must be in [0, 1]");
  if (!(image_noise >= 0.0 && image_noise <= 100.0)) return fail("image_noise", "must be in [0, 100]");
  if (!(gps_sigma_m >= 0.0 && gps_sigma_m <= 20.0)) return fail("gps_sigma_m", "must be in [0, 20]");
  if (!(heading_sigma_deg >= 0.0 && heading_sigma_deg <= 10.0)) return fail("heading_sigma_deg", "must be in [0, 10]");
  if (!(gps_tau_s >= 0.0 && gps_tau_s <= 3600.0)) return fail("gps_tau_s", "must be in [0, 3600]");
  if (!origin.isValid()) return fail("origin", "latitude must be in [-90, 90], longitude in [-180, 180]");
  if (!finite(sun_azimuth_deg)) return fail("sun_azimuth_deg", "must be finite");
  if (!(sun_elevation_deg > 0.0 && sun_elevation_deg <= 90.0)) return fail("sun_elevation_deg", "must be in (0, 90]");
  return true;
}

SimStreetParams SimStreetParams::fromUri(const std::string& uri) {
  sim::UriQuery q(uri, "street");
  SimStreetParams p;
  if (auto v = q.integer("frames", 1, 1'000'000)) p.frames = static_cast<std::size_t>(*v);
  if (auto v = q.unsignedInteger("seed")) p.seed = *v;
  if (auto v = q.number("length_m", 1e-3, 100'000.0)) p.length_m = *v;
  if (auto v = q.number("speed_mps", 1e-3, 100.0)) p.speed_mps = *v;
  if (auto v = q.number("period_s", 0.001, 10.0)) p.frame_period_s = *v;
  if (auto v = q.number("curviness", 0.0, 1.0)) p.curviness = *v;
  if (auto v = q.integer("width", 16, 8192)) p.width = static_cast<int>(*v);
  if (auto v = q.integer("height", 16, 8192)) p.height = static_cast<int>(*v);
  if (auto v = q.number("fx", 1.0, 100'000.0)) p.fx_px = *v;
  if (auto v = q.integer("beams", 1, 256)) p.beams = static_cast<int>(*v);
  if (auto v = q.number("azimuth_step_deg", 0.01, 10.0)) p.azimuth_step_deg = *v;
  if (auto v = q.number("max_range_m", 2.0, 300.0)) p.max_range_m = *v;
  if (auto v = q.number("lidar_height_m", 0.5, 5.0)) p.lidar_height_m = *v;
  if (auto v = q.number("calib_offset_deg", 0.0, 10.0)) p.calib_offset_deg = *v;
  if (auto v = q.number("calib_offset_m", 0.0, 0.5)) p.calib_offset_m = *v;
  if (auto v = q.choice("calib", {"true", "nominal"})) p.frame_extrinsic_is_true = *v == "true";
  if (auto v = q.boolean("camera")) p.camera = *v;
  if (auto v = q.boolean("lidar")) p.lidar = *v;
  if (auto v = q.number("noise", 0.0, 10.0)) p.noise = *v;
  if (auto v = q.number("range_noise_m", 0.0, 1.0)) p.range_noise_m = *v;
  if (auto v = q.number("intensity_noise", 0.0, 1.0)) p.intensity_noise = *v;
  if (auto v = q.number("dropout", 0.0, 0.99)) p.dropout = *v;
  if (auto v = q.number("intensity_incidence", 0.0, 1.0)) p.intensity_incidence = *v;
  if (auto v = q.number("weak_return_energy", 0.0, 1.0)) p.weak_return_energy = *v;
  if (auto v = q.boolean("specular")) p.specular = *v;
  if (auto v = q.number("image_noise", 0.0, 100.0)) p.image_noise = *v;
  if (auto v = q.number("gps_sigma_m", 0.0, 20.0)) p.gps_sigma_m = *v;
  if (auto v = q.number("heading_sigma_deg", 0.0, 10.0)) p.heading_sigma_deg = *v;
  if (auto v = q.number("gps_tau_s", 0.0, 3600.0)) p.gps_tau_s = *v;
  if (auto v = q.geoPoint("origin")) p.origin = *v;
  if (auto v = q.number("sun_azimuth_deg", -360.0, 360.0)) p.sun_azimuth_deg = *v;
  if (auto v = q.number("sun_elevation_deg", 1.0, 90.0)) p.sun_elevation_deg = *v;
  q.rejectUnknown(kValidKeys);
  std::string key, why;
  if (!p.isValid(&key, &why)) throw Error(ErrorKind::kInvalidArgument, key, why);
  return p;
}

// ------------------------------------------------------------------------------ the source

Eigen::Isometry3d SimStreetSource::nominalTCameraLidar() {
  // Camera axes (x right, y down, z forward) from lidar axes (x forward, y left, z up).
  Eigen::Matrix3d R;
  R << 0, -1, 0, 0, 0, -1, 1, 0, 0;
  const Eigen::Vector3d camera_in_lidar(0.27, 0.0, -0.08);  // KITTI-like: ahead of and below the lidar
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = R;
  T.translation() = -R * camera_in_lidar;
  return T;
}

SimStreetSource::SimStreetSource(const SimStreetParams& params, std::string uri) : params_(params) {
  std::string key, why;
  if (!params_.isValid(&key, &why)) throw Error(ErrorKind::kInvalidArgument, key, why);
  resolveDrive(params_, &speed_mps_, &street_length_m_);

  sim::Rng heading_rng(streamSeed(params_.seed, kHeading));
  sim::StreetSceneParams scene;
  scene.seed = params_.seed;
  scene.s_begin_m = -std::max(40.0, params_.max_range_m);
  scene.s_end_m = street_length_m_ + std::max(150.0, params_.max_range_m);
  scene.start_heading_rad = heading_rng.uniform(-M_PI, M_PI);
  scene.curviness = params_.curviness;
  scene_ = std::make_unique<const sim::StreetScene>(scene);

  // The true extrinsic: nominal, then a small seed-dependent rotation and offset in the lidar frame.
  sim::Rng calib_rng(streamSeed(params_.seed, kExtrinsic));
  const double a = params_.calib_offset_deg * kDegToRad, t = params_.calib_offset_m;
  const double roll = calib_rng.uniform(-a, a), pitch = calib_rng.uniform(-a, a), yaw = calib_rng.uniform(-a, a);
  Eigen::Isometry3d delta = Eigen::Isometry3d::Identity();
  delta.linear() = (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
                    Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX()))
                       .toRotationMatrix();
  delta.translation() << calib_rng.uniform(-t, t), calib_rng.uniform(-t, t), calib_rng.uniform(-t, t);
  T_camera_lidar_true_ = nominalTCameraLidar() * delta;

  // Trajectory: along the driving lane with small wander, heave, roll and pitch.
  const BodyMotion motion(streamSeed(params_.seed, kMotion));
  const sim::GpsInsNoiseParams noise = gpsNoise(params_);
  sim::Rng pose_rng(streamSeed(params_.seed, kPoseNoise));
  const std::vector<sim::Vector6d> errors = sim::drawPoseErrors(params_.frames, noise, pose_rng);
  const auto covariance = sim::poseCovariance(noise);
  T_world_lidar_true_.reserve(params_.frames);
  measured_.reserve(params_.frames);
  for (std::size_t i = 0; i < params_.frames; ++i) {
    const double s = static_cast<double>(i) * params_.frame_period_s * speed_mps_;
    const sim::CentrelinePoint c = scene_->centreline().at(s);
    const Eigen::Vector2d xy = c.offset(scene_->drivingLaneOffset_m() + motion.lateral_m(s));
    const double heading = c.heading_rad + std::atan(motion.lateralSlope(s));
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = (Eigen::AngleAxisd(heading, Eigen::Vector3d::UnitZ()) *
                  Eigen::AngleAxisd(motion.pitch_rad(s), Eigen::Vector3d::UnitY()) *
                  Eigen::AngleAxisd(motion.roll_rad(s), Eigen::Vector3d::UnitX()))
                     .toRotationMatrix();
    T.translation() << xy.x(), xy.y(), params_.lidar_height_m + motion.heave_m(s);
    T_world_lidar_true_.push_back(T);
    Pose pose;
    pose.T_world_lidar = sim::perturbPose(T, errors[i]);
    pose.covariance = covariance;
    pose.source = "sim-gps-ins";
    pose.enu_origin = params_.origin;
    measured_.push_back(std::move(pose));
  }

  const CameraModel camera = makeCamera(params_);
  info_.format = "sim";
  info_.path = std::move(uri);
  info_.frames = params_.frames;
  info_.has_images = params_.camera;
  info_.has_scans = params_.lidar;
  info_.has_point_labels = params_.lidar;
  info_.has_pixel_labels = params_.camera;
  info_.has_poses = true;
  info_.image_width = params_.camera ? params_.width : 0;
  info_.image_height = params_.camera ? params_.height : 0;
  info_.pose_source = "sim-gps-ins";
  info_.geo_origin = params_.origin;
  info_.true_T_camera_lidar = T_camera_lidar_true_;
  std::ostringstream calib;
  calib << std::fixed << std::setprecision(1) << "fx=" << camera.K(0, 0) << " fy=" << camera.K(1, 1)
        << " cx=" << camera.K(0, 2) << " cy=" << camera.K(1, 2) << " " << camera.width << "x" << camera.height
        << std::setprecision(3) << " |t|=" << T_camera_lidar_true_.translation().norm() << " m ("
        << (params_.frame_extrinsic_is_true ? "true" : "nominal") << " extrinsic in frames)";
  info_.calibration_summary = calib.str();
  if (params_.lidar) info_.points_per_scan = frameScan(0).points.rows();
}

SimStreetSource::~SimStreetSource() = default;

void SimStreetSource::checkIndex(std::size_t i) const {
  if (i >= params_.frames) {
    throw Error(ErrorKind::kNotFound, info_.path + "#" + std::to_string(i),
                "frame index out of range (source has " + std::to_string(params_.frames) + " frames)");
  }
}

Eigen::Isometry3d SimStreetSource::trueTWorldLidar(std::size_t i) const {
  checkIndex(i);
  return T_world_lidar_true_[i];
}

Pose SimStreetSource::measuredPose(std::size_t i) const {
  checkIndex(i);
  return measured_[i];
}

double SimStreetSource::driveLength_m() const {
  return static_cast<double>(params_.frames - 1) * params_.frame_period_s * speed_mps_;
}

double SimStreetSource::streetLength_m() const { return street_length_m_; }

sim::LidarScan SimStreetSource::frameScan(std::size_t i) const {
  sim::LidarParams lidar;
  lidar.beams = params_.beams;
  lidar.azimuth_step_deg = params_.azimuth_step_deg;
  lidar.max_range_m = params_.max_range_m;
  lidar.range_noise_m = params_.noise * params_.range_noise_m;
  lidar.intensity_noise = params_.noise * params_.intensity_noise;
  lidar.dropout = std::min(0.99, params_.noise * params_.dropout);
  lidar.incidence_weight = params_.intensity_incidence;
  lidar.weak_return_energy = params_.weak_return_energy;
  lidar.specular = params_.specular;
  sim::Rng rng(streamSeed(params_.seed, kLidarNoise, i));
  return sim::castLidar(scene_->scene(), scene_->textureSeed(), T_world_lidar_true_[i], lidar, rng);
}

std::int64_t SimStreetSource::stamp(std::size_t i) const {
  checkIndex(i);
  return kEpochNs + static_cast<std::int64_t>(std::llround(static_cast<double>(i) * params_.frame_period_s * 1e9));
}

Frame SimStreetSource::frame(std::size_t i) const {
  Frame frame;
  frame.stamp_ns = stamp(i);  // checks i
  frame.id = "sim:street#" + std::to_string(i);
  frame.camera = makeCamera(params_);
  frame.T_camera_lidar = params_.frame_extrinsic_is_true ? T_camera_lidar_true_ : nominalTCameraLidar();
  frame.pose = measured_[i];
  if (params_.lidar) {
    sim::LidarScan scan = frameScan(i);
    frame.points_lidar = std::move(scan.points);
    frame.point_labels = std::move(scan.labels);
  }
  if (params_.camera) {
    sim::RenderParams render;
    const double az = params_.sun_azimuth_deg * kDegToRad, el = params_.sun_elevation_deg * kDegToRad;
    render.sun_dir_world = Eigen::Vector3d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
    render.image_noise = params_.noise * params_.image_noise;
    const Eigen::Isometry3d T_world_camera = T_world_lidar_true_[i] * T_camera_lidar_true_.inverse();
    sim::Rng rng(streamSeed(params_.seed, kImageNoise, i));
    sim::RenderedImage image =
        sim::renderCamera(scene_->scene(), scene_->textureSeed(), frame.camera, T_world_camera, render, rng);
    frame.image_bgr = std::move(image.bgr);
    frame.pixel_labels = std::move(image.labels);
  }
  return frame;
}

std::unique_ptr<FrameSource> openSimStreet(const std::string& uri) {
  return std::make_unique<SimStreetSource>(SimStreetParams::fromUri(uri), uri);
}

}  // namespace semmap

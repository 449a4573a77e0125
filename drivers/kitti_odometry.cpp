#include "drivers/kitti_odometry.hpp"

#include <algorithm>
#include <Eigen/SVD>
#include <cassert>
#include <cmath>
#include <system_error>

#include "drivers/dataset_files.hpp"
#include "drivers/extrinsic.hpp"
#include "drivers/kitti_calib.hpp"
#include "drivers/kitti_raw.hpp"
#include "drivers/kitti_scan.hpp"
#include "drivers/oxts.hpp"
#include "pipeline/error.hpp"

namespace semmap {
namespace fs = std::filesystem;

namespace {

fs::path normalized(const fs::path& p) {
  fs::path n = fs::absolute(p).lexically_normal();
  return n.has_filename() ? n : n.parent_path();
}

struct OdometryEntry {
  std::size_t number = 0;
  std::string stem;
  fs::path scan, labels, image;
  std::int64_t stamp_ns = 0;
  std::optional<Pose> pose;
};

struct Modality {
  fs::path dir;
  std::vector<FrameFile> files;
  bool present = false;
};

Modality listModality(const fs::path& dir, std::string_view extension) {
  Modality m;
  m.dir = dir;
  m.present = isDirectory(dir);
  if (m.present) m.files = listFrameFiles(dir, extension);
  return m;
}

std::vector<OdometryEntry> listEntries(const fs::path& sequence) {
  const Modality scans = listModality(sequence / "velodyne", ".bin");
  const Modality labels = listModality(sequence / "labels", ".label");
  const Modality images = listModality(sequence / "image_2", ".png");
  if (!scans.present && !images.present)
    throw Error(ErrorKind::kNotFound, sequence.string(), "odometry sequence has neither velodyne/ nor image_2/");
  if (labels.present && !scans.present)
    throw Error(ErrorKind::kCorrupt, labels.dir.string(), "labels/ without velodyne/ scans");
  const Modality& key = scans.present ? scans : images;
  // Labels may cover only some scans (SemanticKITTI samples often label the first few).
  const std::vector<fs::path> label_files = labels.present ? matchByStem(scans.files, scans.dir, labels.files)
                                                           : std::vector<fs::path>(key.files.size());
  if (images.present && scans.present) requireSameStems(scans.files, scans.dir, images.files, images.dir);
  std::vector<OdometryEntry> entries(key.files.size());
  for (std::size_t i = 0; i < entries.size(); ++i) {
    const auto number = parseFrameNumber(key.files[i].stem);
    if (!number) throw Error(ErrorKind::kCorrupt, key.files[i].path.string(), "file name is not a frame number");
    entries[i].number = *number;
    entries[i].stem = key.files[i].stem;
    if (scans.present) entries[i].scan = scans.files[i].path;
    entries[i].labels = label_files[i];
    if (images.present) entries[i].image = images.files[i].path;
  }
  return entries;
}

/// poses.txt beside the scans (SemanticKITTI) or <root>/poses/NN.txt (KITTI odometry); empty if none.
fs::path findPosesFile(const fs::path& sequence) {
  if (isRegularFile(sequence / "poses.txt")) return sequence / "poses.txt";
  const fs::path odometry = sequence.parent_path().parent_path() / "poses" / (sequence.filename().string() + ".txt");
  if (sequence.parent_path().filename() == "sequences" && isRegularFile(odometry)) return odometry;
  return {};
}

template <class T>
const T& lineFor(const std::vector<T>& lines, const OdometryEntry& e, const fs::path& file) {
  if (e.number >= lines.size())
    throw Error(ErrorKind::kCorrupt, file.string(),
                "has " + std::to_string(lines.size()) + " lines but the sequence has frame " + e.stem);
  return lines[e.number];
}

void assignStamps(const fs::path& sequence, std::vector<OdometryEntry>* entries) {
  const fs::path file = sequence / "times.txt";
  if (!isRegularFile(file)) return;
  std::vector<std::string> lines = readTextLines(file);
  while (!lines.empty() && lines.back().find_first_not_of(" \t") == std::string::npos) lines.pop_back();
  for (OdometryEntry& e : *entries) {
    const std::string where = file.string() + ":" + std::to_string(e.number + 1);
    const std::vector<double> v = parseNumbers(lineFor(lines, e, file), where);
    if (v.size() != 1 || v[0] < 0.0) throw Error(ErrorKind::kCorrupt, where, "expected one non-negative time [s]");
    e.stamp_ns = std::llround(v[0] * 1e9);
  }
}

void assignOdometryPoses(const fs::path& poses_file, const Eigen::Isometry3d& Tr, std::vector<OdometryEntry>* entries) {
  const std::vector<Eigen::Isometry3d> poses = readOdometryPoses(poses_file);
  for (OdometryEntry& e : *entries) {
    Pose pose;
    pose.T_world_lidar = lidarPoseFromCameraPose(lineFor(poses, e, poses_file), Tr);
    pose.source = "poses.txt";
    e.pose = pose;
  }
}

/// Poses from the raw drive's OXTS: per frame, or (with odometry poses) one rigid move of those.
void assignOxtsPoses(const fs::path& oxts_dir, const OpenOptions& options, std::vector<OdometryEntry>* entries) {
  // calib_imu_to_velo.txt: --calib first, then the date folder above DATE/DATE_drive_NNNN_sync/oxts.
  const fs::path date_dir = normalized(oxts_dir).parent_path().parent_path();
  const Eigen::Isometry3d T_velo_imu =
      readKittiImuToVelo(findCalibrationFile("calib_imu_to_velo.txt", options.calib_dir, date_dir));
  std::vector<std::size_t> numbers;
  for (const OdometryEntry& e : *entries) numbers.push_back(e.number);
  std::vector<Pose> gps = readOxtsPoses(oxts_dir, numbers, options.origin, T_velo_imu);
  const bool have_odometry = std::all_of(entries->begin(), entries->end(), [](const OdometryEntry& e) { return e.pose.has_value(); });
  if (!have_odometry) {
    for (std::size_t i = 0; i < entries->size(); ++i) (*entries)[i].pose = std::move(gps[i]);
    return;
  }
  std::vector<Eigen::Isometry3d> odometry, gps_lidar;
  double mean_gps_variance = 0.0;
  for (std::size_t i = 0; i < entries->size(); ++i) {
    odometry.push_back((*entries)[i].pose->T_world_lidar);
    gps_lidar.push_back(gps[i].T_world_lidar);
    mean_gps_variance += gps[i].covariance(0, 0) / static_cast<double>(entries->size());
  }
  const OdometryGeoreference geo = georeferenceOdometry(odometry, gps_lidar);
  for (std::size_t i = 0; i < entries->size(); ++i) {
    Pose& pose = *(*entries)[i].pose;
    pose.T_world_lidar = geo.T_world_odom * odometry[i];
    pose.source = "poses.txt+oxts";
    pose.enu_origin = gps[i].enu_origin;
    // Position uncertainty: the receiver's, plus how far the rigid fit is from the GPS/INS track.
    for (int k = 0; k < 3; ++k) pose.covariance(k, k) = mean_gps_variance + geo.rms_residual_m * geo.rms_residual_m;
  }
}

class OdometrySource final : public FrameSource {
 public:
  OdometrySource(SourceInfo info, std::vector<OdometryEntry> entries, CameraModel camera, Eigen::Isometry3d T_camera_lidar)
      : info_(std::move(info)), entries_(std::move(entries)), camera_(camera), T_camera_lidar_(T_camera_lidar) {}

  const SourceInfo& info() const override { return info_; }
  std::optional<Pose> pose(std::size_t i) const override { return entry(i).pose; }
  std::int64_t stamp(std::size_t i) const override { return entry(i).stamp_ns; }

  Frame frame(std::size_t i) const override {
    const OdometryEntry& e = entry(i);
    Frame frame;
    frame.id = e.stem;
    frame.stamp_ns = e.stamp_ns;
    frame.camera = camera_;
    frame.T_camera_lidar = T_camera_lidar_;
    frame.pose = e.pose;
    if (!e.scan.empty()) frame.points_lidar = readVelodyneScan(e.scan);
    if (!e.labels.empty()) {
      const std::vector<std::uint32_t> raw = readSemanticKittiLabels(e.labels, static_cast<std::size_t>(frame.points_lidar.rows()));
      frame.point_labels.reserve(raw.size());
      for (std::size_t k = 0; k < raw.size(); ++k) {
        const std::uint32_t semantic = raw[k] & 0xFFFFu;
        if (!isSemanticKittiId(semantic))
          throw Error(ErrorKind::kCorrupt, e.labels.string(),
                      "point " + std::to_string(k) + " has semantic id " + std::to_string(semantic) +
                          ", not a SemanticKITTI label");
        frame.point_labels.push_back(semanticKittiClass(semantic));
      }
    }
    if (!e.image.empty()) {
      frame.image_bgr = readImageBgr(e.image);
      frame.camera.width = frame.image_bgr.cols;
      frame.camera.height = frame.image_bgr.rows;
    }
    return frame;
  }

 private:
  const OdometryEntry& entry(std::size_t i) const {
    requireFrameIndex(i, entries_.size(), info_.path);
    return entries_[i];
  }

  SourceInfo info_;
  std::vector<OdometryEntry> entries_;
  CameraModel camera_;  // width / height 0 for scan-only sequences; set from each image otherwise
  Eigen::Isometry3d T_camera_lidar_;
};

}  // namespace

std::vector<Eigen::Isometry3d> readOdometryPoses(const fs::path& path) {
  std::vector<std::string> lines = readTextLines(path);
  while (!lines.empty() && lines.back().find_first_not_of(" \t") == std::string::npos) lines.pop_back();
  std::vector<Eigen::Isometry3d> poses;
  poses.reserve(lines.size());
  for (std::size_t i = 0; i < lines.size(); ++i) {
    const std::string where = path.string() + ":" + std::to_string(i + 1);
    const std::vector<double> v = parseNumbers(lines[i], where);
    if (v.size() != 12) throw Error(ErrorKind::kCorrupt, where, "expected 12 numbers (3×4 pose), got " + std::to_string(v.size()));
    Eigen::Matrix3d R;
    R << v[0], v[1], v[2], v[4], v[5], v[6], v[8], v[9], v[10];
    poses.push_back(rigidFromRt(R, Eigen::Vector3d(v[3], v[7], v[11]), where));
  }
  return poses;
}

OdometryGeoreference georeferenceOdometry(const std::vector<Eigen::Isometry3d>& T_odom_lidar,
                                          const std::vector<Eigen::Isometry3d>& T_world_lidar_gps) {
  assert(!T_odom_lidar.empty() && T_odom_lidar.size() == T_world_lidar_gps.size());
  const std::size_t n = T_odom_lidar.size();
  Eigen::Matrix3d sum = Eigen::Matrix3d::Zero();
  for (std::size_t i = 0; i < n; ++i) sum += T_world_lidar_gps[i].linear() * T_odom_lidar[i].linear().transpose();
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(sum, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  D(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1.0 : 1.0;
  const Eigen::Matrix3d R = svd.matrixU() * D * svd.matrixV().transpose();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < n; ++i)
    t += (T_world_lidar_gps[i].translation() - R * T_odom_lidar[i].translation()) / static_cast<double>(n);
  OdometryGeoreference geo;
  geo.T_world_odom.linear() = R;
  geo.T_world_odom.translation() = t;
  double squared = 0.0;
  for (std::size_t i = 0; i < n; ++i)
    squared += (geo.T_world_odom * T_odom_lidar[i].translation() - T_world_lidar_gps[i].translation()).squaredNorm();
  geo.rms_residual_m = std::sqrt(squared / static_cast<double>(n));
  return geo;
}

Eigen::Isometry3d lidarPoseFromCameraPose(const Eigen::Isometry3d& P_world_cam0, const Eigen::Isometry3d& T_cam0_velo) {
  return T_cam0_velo.inverse() * P_world_cam0 * T_cam0_velo;
}

bool isOdometrySequence(const fs::path& dir) {
  return isRegularFile(dir / "calib.txt") && (isDirectory(dir / "velodyne") || isDirectory(dir / "image_2"));
}

std::vector<fs::path> findOdometrySequences(const fs::path& path) {
  if (isOdometrySequence(path)) return {path};
  const fs::path sequences = path / "sequences";
  if (!isDirectory(sequences)) return {};
  std::vector<fs::path> found;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(sequences, ec))
    if (isOdometrySequence(entry.path())) found.push_back(entry.path());
  std::sort(found.begin(), found.end());
  return found;
}

namespace {

std::unique_ptr<FrameSource> openOneSequence(const fs::path& found, const OpenOptions& options) {
  const fs::path sequence = normalized(found);
  std::vector<OdometryEntry> entries = listEntries(sequence);
  if (entries.empty()) throw Error(ErrorKind::kCorrupt, sequence.string(), "sequence holds no frames");

  const KittiCalibFile calib = KittiCalibFile::read(findCalibrationFile("calib.txt", options.calib_dir, sequence));
  const SplitProjection P2 = splitProjection(calib.matrix3x4("P2"), calib.sourceName() + " [P2]");
  const Eigen::Isometry3d Tr = calib.rigid3x4("Tr");
  CameraModel camera;
  camera.K = P2.K;
  Eigen::Isometry3d T_camera_lidar = Eigen::Translation3d(P2.t) * Tr;
  applyCalibrationOverride(options.extrinsic_file, &camera, &T_camera_lidar);

  assignStamps(sequence, &entries);
  const fs::path poses_file = findPosesFile(sequence);
  if (!poses_file.empty()) assignOdometryPoses(poses_file, Tr, &entries);
  if (options.oxts_dir) assignOxtsPoses(*options.oxts_dir, options, &entries);

  SourceInfo info;
  info.format = "semantic-kitti";
  info.path = sequence.string();
  info.frames = entries.size();
  const OdometryEntry& first = entries.front();
  info.has_scans = !first.scan.empty();
  info.has_point_labels = std::any_of(entries.begin(), entries.end(), [](const OdometryEntry& e) { return !e.labels.empty(); });
  info.has_images = !first.image.empty();
  info.has_poses = first.pose.has_value();
  if (info.has_poses) {
    info.pose_source = first.pose->source;
    info.geo_origin = first.pose->enu_origin;
  }
  if (info.has_images) {
    const cv::Size size = imageSize(first.image);
    info.image_width = size.width;
    info.image_height = size.height;
  }
  if (info.has_scans) info.points_per_scan = static_cast<std::size_t>(readVelodyneScan(first.scan).rows());
  CameraModel described = camera;
  described.width = info.image_width;
  described.height = info.image_height;
  info.calibration_summary = describeCalibration(described, T_camera_lidar);
  return std::make_unique<OdometrySource>(std::move(info), std::move(entries), camera, T_camera_lidar);
}

/// Several sequences as one source: their frames in sequence order, ids "NN/<stem>", each frame
/// with its own sequence's calibration; no poses (each sequence has its own world frame).
class MultiSequenceSource final : public FrameSource {
 public:
  MultiSequenceSource(SourceInfo info, std::vector<std::unique_ptr<FrameSource>> sequences, std::vector<std::string> names)
      : info_(std::move(info)), sequences_(std::move(sequences)), names_(std::move(names)) {
    for (std::size_t s = 0; s < sequences_.size(); ++s)
      for (std::size_t i = 0; i < sequences_[s]->size(); ++i) index_.emplace_back(s, i);
  }

  const SourceInfo& info() const override { return info_; }
  std::optional<Pose> pose(std::size_t) const override { return std::nullopt; }
  std::int64_t stamp(std::size_t i) const override {
    const auto [s, k] = locate(i);
    return sequences_[s]->stamp(k);
  }
  std::string place(std::size_t i) const override { return names_[locate(i).first]; }

  Frame frame(std::size_t i) const override {
    const auto [s, k] = locate(i);
    Frame frame = sequences_[s]->frame(k);
    frame.id = names_[s] + "/" + frame.id;
    frame.pose.reset();
    return frame;
  }

 private:
  std::pair<std::size_t, std::size_t> locate(std::size_t i) const {
    requireFrameIndex(i, index_.size(), info_.path);
    return index_[i];
  }

  SourceInfo info_;
  std::vector<std::unique_ptr<FrameSource>> sequences_;
  std::vector<std::string> names_;
  std::vector<std::pair<std::size_t, std::size_t>> index_;  // (sequence, frame in it)
};

}  // namespace

std::unique_ptr<FrameSource> openKittiOdometry(const fs::path& path, const OpenOptions& options) {
  std::vector<fs::path> found = findOdometrySequences(path);
  if (found.empty()) throw Error(ErrorKind::kNotFound, path.string(), "not an odometry sequence (no calib.txt + velodyne/ or image_2/)");
  if (!options.sequences.empty()) {
    std::vector<fs::path> chosen;
    for (const std::string& name : options.sequences) {
      const auto it = std::find_if(found.begin(), found.end(), [&](const fs::path& f) { return normalized(f).filename() == name; });
      if (it == found.end()) {
        std::string names;
        for (const auto& f : found) names.append(" ").append(normalized(f).filename().string());
        throw Error(ErrorKind::kNotFound, path.string(), "has no sequence '" + name + "' (it holds" + names + ")");
      }
      if (std::find(chosen.begin(), chosen.end(), *it) == chosen.end()) chosen.push_back(*it);
    }
    std::sort(chosen.begin(), chosen.end());
    found = std::move(chosen);
  }
  if (found.size() == 1) return openOneSequence(found.front(), options);
  if (options.oxts_dir)
    throw Error(ErrorKind::kUnsupported, path.string(),
                "holds " + std::to_string(found.size()) + " sequences; --oxts georeferences one: open sequences/NN (or select it)");

  std::vector<std::unique_ptr<FrameSource>> sequences;
  std::vector<std::string> names;
  SourceInfo info;
  info.format = "semantic-kitti";
  info.path = normalized(path).string();
  for (const fs::path& f : found) {
    sequences.push_back(openOneSequence(f, options));
    names.push_back(normalized(f).filename().string());
    const SourceInfo& s = sequences.back()->info();
    info.frames += s.frames;
    info.has_scans = info.has_scans || s.has_scans;
    info.has_point_labels = info.has_point_labels || s.has_point_labels;
    info.has_images = info.has_images || s.has_images;
  }
  const SourceInfo& first = sequences.front()->info();
  info.image_width = first.image_width;
  info.image_height = first.image_height;
  info.points_per_scan = first.points_per_scan;
  info.calibration_summary = first.calibration_summary + " (sequence " + names.front() + "; each sequence has its own)";
  info.places = names;
  return std::make_unique<MultiSequenceSource>(std::move(info), std::move(sequences), std::move(names));
}

}  // namespace semmap

#include "drivers/kitti_object.hpp"

#include <cmath>
#include <sstream>
#include <system_error>

#include "drivers/dataset_files.hpp"
#include "drivers/extrinsic.hpp"
#include "drivers/kitti_calib.hpp"
#include "drivers/kitti_scan.hpp"
#include "drivers/label_maps.hpp"
#include "pipeline/error.hpp"

namespace semmap {
namespace fs = std::filesystem;

namespace {

ObjectBox parseObjectLine(const std::string& line, const std::string& where) {
  std::istringstream tokens(line);
  ObjectBox box;
  tokens >> box.type;
  std::string rest;
  std::getline(tokens, rest);
  const std::vector<double> v = parseNumbers(rest, where);
  if (v.size() != 14 && v.size() != 15)
    throw Error(ErrorKind::kCorrupt, where, "object label needs 15 fields (type + 14 numbers), got " + std::to_string(v.size() + 1));
  box.truncated = v[0];
  box.occluded = static_cast<int>(v[1]);
  box.alpha_rad = v[2];
  box.box2d_px = {v[3], v[4], v[5], v[6]};
  box.dimensions_m = {v[7], v[8], v[9]};
  box.location_rect_m = {v[10], v[11], v[12]};
  box.rotation_y_rad = v[13];
  if (box.box2d_px[2] < box.box2d_px[0] || box.box2d_px[3] < box.box2d_px[1])
    throw Error(ErrorKind::kCorrupt, where, "2D box has right < left or bottom < top");
  if (!box.isDontCare() && (box.dimensions_m.array() < 0.0).any())
    throw Error(ErrorKind::kCorrupt, where, "negative 3D box dimensions for a '" + box.type + "'");
  return box;
}

struct ObjectEntry {
  std::string stem;
  fs::path image, scan, calib, labels;
};

std::vector<ObjectEntry> listEntries(const fs::path& split, const fs::path& calib_dir) {
  const fs::path image_dir = split / "image_2", scan_dir = split / "velodyne", label_dir = split / "label_2";
  const bool has_images = isDirectory(image_dir), has_scans = isDirectory(scan_dir), has_labels = isDirectory(label_dir);
  const auto images = has_images ? listFrameFiles(image_dir, ".png") : std::vector<FrameFile>{};
  const auto scans = has_scans ? listFrameFiles(scan_dir, ".bin") : std::vector<FrameFile>{};
  const auto calibs = listFrameFiles(calib_dir, ".txt");
  const auto labels = has_labels ? listFrameFiles(label_dir, ".txt") : std::vector<FrameFile>{};
  const std::vector<FrameFile>& key = has_scans ? scans : images;
  const fs::path& key_dir = has_scans ? scan_dir : image_dir;
  if (has_images && has_scans) requireSameStems(scans, scan_dir, images, image_dir);
  requireSameStems(key, key_dir, calibs, calib_dir);
  if (has_labels) requireSameStems(key, key_dir, labels, label_dir);
  std::vector<ObjectEntry> entries(key.size());
  for (std::size_t i = 0; i < key.size(); ++i) {
    entries[i].stem = key[i].stem;
    entries[i].calib = calibs[i].path;
    if (has_images) entries[i].image = images[i].path;
    if (has_scans) entries[i].scan = scans[i].path;
    if (has_labels) entries[i].labels = labels[i].path;
  }
  return entries;
}

class KittiObjectSource final : public FrameSource {
 public:
  KittiObjectSource(SourceInfo info, std::vector<ObjectEntry> entries, std::optional<CalibrationFile> calibration_override)
      : info_(std::move(info)), entries_(std::move(entries)), override_(std::move(calibration_override)) {}

  const SourceInfo& info() const override { return info_; }
  std::optional<Pose> pose(std::size_t i) const override {
    entry(i);
    return std::nullopt;
  }

  Frame frame(std::size_t i) const override {
    const ObjectEntry& e = entry(i);
    const KittiObjectCalibration calib = readKittiObjectCalibration(e.calib);
    Frame frame;
    frame.id = e.stem;
    frame.camera = calib.camera;
    frame.T_camera_lidar = calib.T_camera_lidar;
    if (override_) applyCalibrationOverride(*override_, &frame.camera, &frame.T_camera_lidar);
    if (!e.image.empty()) {
      frame.image_bgr = readImageBgr(e.image);
      frame.camera.width = frame.image_bgr.cols;
      frame.camera.height = frame.image_bgr.rows;
    }
    if (!e.scan.empty()) {
      frame.points_lidar = readVelodyneScan(e.scan);
      if (!e.labels.empty())
        frame.point_labels = labelPointsFromBoxes(frame.points_lidar, readKittiObjectLabels(e.labels), calib.T_rect_velo);
    }
    return frame;
  }

 private:
  const ObjectEntry& entry(std::size_t i) const {
    requireFrameIndex(i, entries_.size(), info_.path);
    return entries_[i];
  }

  SourceInfo info_;
  std::vector<ObjectEntry> entries_;
  std::optional<CalibrationFile> override_;  // OpenOptions::extrinsic_file, read once
};

}  // namespace

bool ObjectBox::isVehicle() const { return !kittiObjectClass(type).isIgnored(); }

bool ObjectBox::contains(const Eigen::Vector3d& p_rect) const {
  // Into the box frame: origin at the bottom-face centre, x along the length, y down, z across.
  const Eigen::Matrix3d R_rect_box = Eigen::AngleAxisd(rotation_y_rad, Eigen::Vector3d::UnitY()).toRotationMatrix();
  const Eigen::Vector3d p = R_rect_box.transpose() * (p_rect - location_rect_m);
  const double height = dimensions_m[0], width = dimensions_m[1], length = dimensions_m[2];
  return std::abs(p.x()) <= 0.5 * length && p.y() <= 0.0 && p.y() >= -height && std::abs(p.z()) <= 0.5 * width;
}

std::vector<ObjectBox> readKittiObjectLabels(const fs::path& path) {
  const std::vector<std::string> lines = readTextLines(path);
  std::vector<ObjectBox> boxes;
  for (std::size_t i = 0; i < lines.size(); ++i) {
    if (lines[i].find_first_not_of(" \t") == std::string::npos) continue;
    boxes.push_back(parseObjectLine(lines[i], path.string() + ":" + std::to_string(i + 1)));
  }
  return boxes;
}

KittiObjectCalibration readKittiObjectCalibration(const fs::path& path) {
  const KittiCalibFile file = KittiCalibFile::read(path);
  KittiObjectCalibration calib;
  calib.P2 = file.matrix3x4("P2");
  const SplitProjection split = splitProjection(calib.P2, file.sourceName() + " [P2]");
  const Eigen::Isometry3d T_rect_cam0 =
      rigidFromRt(file.matrix3x3("R0_rect"), Eigen::Vector3d::Zero(), file.sourceName() + " [R0_rect]");
  calib.T_rect_velo = T_rect_cam0 * file.rigid3x4("Tr_velo_to_cam");
  calib.camera.K = split.K;
  calib.T_camera_lidar = Eigen::Translation3d(split.t) * calib.T_rect_velo;
  return calib;
}

std::vector<std::size_t> pointsInBox(const PointMatrix& points_lidar, const ObjectBox& box,
                                     const Eigen::Isometry3d& T_rect_velo) {
  std::vector<std::size_t> inside;
  for (Eigen::Index i = 0; i < points_lidar.rows(); ++i) {
    const Eigen::Vector3d p = points_lidar.row(i).head<3>().cast<double>().transpose();
    if (box.contains(T_rect_velo * p)) inside.push_back(static_cast<std::size_t>(i));
  }
  return inside;
}

std::vector<ClassId> labelPointsFromBoxes(const PointMatrix& points_lidar, const std::vector<ObjectBox>& boxes,
                                          const Eigen::Isometry3d& T_rect_velo) {
  std::vector<ClassId> labels(static_cast<std::size_t>(points_lidar.rows()), kIgnored);
  for (const ObjectBox& box : boxes) {
    const ClassId c = kittiObjectClass(box.type);
    if (c.isIgnored()) continue;
    for (const std::size_t i : pointsInBox(points_lidar, box, T_rect_velo)) labels[i] = c;
  }
  return labels;
}

fs::path findKittiObjectSplit(const fs::path& path) {
  for (const fs::path& candidate : {path, path / "training", path / "object" / "training"})
    if (isDirectory(candidate / "calib") && (isDirectory(candidate / "image_2") || isDirectory(candidate / "velodyne"))) return candidate;
  return {};
}

std::unique_ptr<FrameSource> openKittiObject(const fs::path& path, const OpenOptions& options) {
  const fs::path split = findKittiObjectSplit(path);
  if (split.empty()) throw Error(ErrorKind::kNotFound, path.string(), "not a KITTI object split (no calib/ + image_2/ or velodyne/)");
  // Per-frame calibration files live in calib/, or in --calib DIR when given.
  std::vector<ObjectEntry> entries = listEntries(split, options.calib_dir ? fs::path(*options.calib_dir) : split / "calib");
  if (entries.empty()) throw Error(ErrorKind::kCorrupt, split.string(), "KITTI object split holds no frames");
  const ObjectEntry& first = entries.front();
  const KittiObjectCalibration calib = readKittiObjectCalibration(first.calib);
  SourceInfo info;
  info.format = "kitti-object";
  info.path = split.string();
  info.frames = entries.size();
  info.has_images = !first.image.empty();
  info.has_scans = !first.scan.empty();
  info.has_point_labels = info.has_scans && !first.labels.empty();
  std::optional<CalibrationFile> calibration_override;
  if (options.extrinsic_file) calibration_override = readCalibrationFile(*options.extrinsic_file);
  CameraModel camera = calib.camera;
  Eigen::Isometry3d T_camera_lidar = calib.T_camera_lidar;
  if (calibration_override) applyCalibrationOverride(*calibration_override, &camera, &T_camera_lidar);
  if (info.has_images) {
    const cv::Size size = imageSize(first.image);
    info.image_width = camera.width = size.width;
    info.image_height = camera.height = size.height;
  }
  if (info.has_scans) info.points_per_scan = static_cast<std::size_t>(readVelodyneScan(first.scan).rows());
  info.calibration_summary = describeCalibration(camera, T_camera_lidar) + " (first frame; per-frame calib/)";
  return std::make_unique<KittiObjectSource>(std::move(info), std::move(entries), std::move(calibration_override));
}

}  // namespace semmap

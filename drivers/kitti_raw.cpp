#include "drivers/kitti_raw.hpp"

#include <algorithm>

#include <system_error>
#include <vector>

#include "drivers/dataset_files.hpp"
#include "drivers/extrinsic.hpp"
#include "drivers/kitti_calib.hpp"
#include "drivers/kitti_scan.hpp"
#include "drivers/oxts.hpp"
#include "pipeline/error.hpp"

namespace semmap {
namespace fs = std::filesystem;

namespace {

/// The date folder above DATE/DATE_drive_NNNN_sync, where the day's calib_*.txt live.
fs::path dateFolder(const fs::path& drive_dir) {
  fs::path drive = fs::absolute(drive_dir).lexically_normal();
  if (!drive.has_filename()) drive = drive.parent_path();  // "drive/" → "drive"
  return drive.parent_path();
}

/// One frame of the drive: the files with its number.
struct RawEntry {
  std::size_t number = 0;
  std::string stem;
  fs::path image, scan;  // empty when the drive has no such modality
  std::int64_t stamp_ns = 0;
  std::optional<Pose> pose;
};

std::vector<RawEntry> listEntries(const fs::path& image_dir, const fs::path& scan_dir) {
  const bool has_images = isDirectory(image_dir), has_scans = isDirectory(scan_dir);
  const std::vector<FrameFile> images = has_images ? listFrameFiles(image_dir, ".png") : std::vector<FrameFile>{};
  const std::vector<FrameFile> scans = has_scans ? listFrameFiles(scan_dir, ".bin") : std::vector<FrameFile>{};
  if (has_images && has_scans) requireSameStems(images, image_dir, scans, scan_dir);
  const std::vector<FrameFile>& keys = has_images ? images : scans;
  std::vector<RawEntry> entries(keys.size());
  for (std::size_t i = 0; i < keys.size(); ++i) {
    const auto number = parseFrameNumber(keys[i].stem);
    if (!number) throw Error(ErrorKind::kCorrupt, keys[i].path.string(), "KITTI raw file name is not a frame number");
    entries[i].number = *number;
    entries[i].stem = keys[i].stem;
    if (has_images) entries[i].image = images[i].path;
    if (has_scans) entries[i].scan = scans[i].path;
  }
  return entries;
}

/// Stamps from the first timestamps.txt present; a frame number beyond its lines is an error.
void assignStamps(const fs::path& drive_dir, std::vector<RawEntry>* entries) {
  for (const char* folder : {"image_02", "velodyne_points", "oxts"}) {
    const fs::path file = drive_dir / folder / "timestamps.txt";
    if (!isRegularFile(file)) continue;
    const std::vector<std::int64_t> stamps = readKittiTimestamps(file);
    for (RawEntry& e : *entries) {
      if (e.number >= stamps.size())
        throw Error(ErrorKind::kCorrupt, file.string(),
                    "has " + std::to_string(stamps.size()) + " lines but the drive has frame " + e.stem);
      e.stamp_ns = stamps[e.number];
    }
    return;
  }
}

class KittiRawSource final : public FrameSource {
 public:
  KittiRawSource(SourceInfo info, std::vector<RawEntry> entries, KittiRawCalibration calibration)
      : info_(std::move(info)), entries_(std::move(entries)), calibration_(std::move(calibration)) {}

  const SourceInfo& info() const override { return info_; }

  std::optional<Pose> pose(std::size_t i) const override { return entry(i).pose; }
  std::int64_t stamp(std::size_t i) const override { return entry(i).stamp_ns; }

  Frame frame(std::size_t i) const override {
    const RawEntry& e = entry(i);
    Frame frame;
    frame.id = e.stem;
    frame.stamp_ns = e.stamp_ns;
    frame.camera = calibration_.camera;
    frame.T_camera_lidar = calibration_.T_camera_lidar;
    frame.pose = e.pose;
    if (!e.image.empty()) {
      frame.image_bgr = readImageBgr(e.image);
      if (frame.image_bgr.cols != frame.camera.width || frame.image_bgr.rows != frame.camera.height)
        throw Error(ErrorKind::kCorrupt, e.image.string(),
                    "image is " + std::to_string(frame.image_bgr.cols) + "x" + std::to_string(frame.image_bgr.rows) +
                        " but the calibration says " + std::to_string(frame.camera.width) + "x" +
                        std::to_string(frame.camera.height));
    }
    if (!e.scan.empty()) frame.points_lidar = readVelodyneScan(e.scan);
    return frame;
  }

 private:
  const RawEntry& entry(std::size_t i) const {
    requireFrameIndex(i, entries_.size(), info_.path);
    return entries_[i];
  }

  SourceInfo info_;
  std::vector<RawEntry> entries_;
  KittiRawCalibration calibration_;
};

}  // namespace

KittiRawCalibration readKittiRawCalibration(const fs::path& cam_to_cam_file, const fs::path& velo_to_cam_file) {
  const KittiCalibFile cam_to_cam = KittiCalibFile::read(cam_to_cam_file);
  const KittiCalibFile velo_to_cam = KittiCalibFile::read(velo_to_cam_file);
  const SplitProjection P2 = splitProjection(cam_to_cam.matrix3x4("P_rect_02"), cam_to_cam.sourceName() + " [P_rect_02]");
  // R_rect_00 rectifies camera 0; every P_rect_0x is expressed in that rectified frame.
  const Eigen::Isometry3d T_rect0_cam0 =
      rigidFromRt(cam_to_cam.matrix3x3("R_rect_00"), Eigen::Vector3d::Zero(), cam_to_cam.sourceName() + " [R_rect_00]");
  const Eigen::Isometry3d T_cam0_velo = velo_to_cam.rigidRT("R", "T");
  const std::vector<double> size = cam_to_cam.values("S_rect_02", 2);

  KittiRawCalibration calibration;
  calibration.camera.K = P2.K;
  calibration.camera.width = static_cast<int>(size[0]);
  calibration.camera.height = static_cast<int>(size[1]);
  std::string why;
  if (!calibration.camera.isValid(&why))
    throw Error(ErrorKind::kCorrupt, cam_to_cam.sourceName() + " [P_rect_02 / S_rect_02]", "invalid camera: " + why);
  calibration.T_camera_lidar = Eigen::Translation3d(P2.t) * T_rect0_cam0 * T_cam0_velo;
  return calibration;
}

Eigen::Isometry3d readKittiImuToVelo(const fs::path& imu_to_velo_file) {
  return KittiCalibFile::read(imu_to_velo_file).rigidRT("R", "T");
}

bool isKittiRawDrive(const fs::path& dir) {
  return isDirectory(dir / "image_02" / "data") || isDirectory(dir / "velodyne_points" / "data");
}

fs::path findKittiRawDrive(const fs::path& dir) {
  if (isKittiRawDrive(dir)) return dir;
  std::vector<fs::path> drives;
  std::error_code ec;
  auto scan = [&](const fs::path& d, auto& self, int depth) -> void {
    for (fs::directory_iterator it(d, ec), end; !ec && it != end; it.increment(ec)) {
      if (!isDirectory(it->path())) continue;
      if (isKittiRawDrive(it->path())) {
        drives.push_back(it->path());
      } else if (depth > 1) {
        self(it->path(), self, depth - 1);
      }
    }
  };
  scan(dir, scan, 2);  // <root>/<date>/<drive>
  if (drives.size() <= 1) return drives.empty() ? fs::path() : drives.front();
  std::sort(drives.begin(), drives.end());
  std::string list;
  for (std::size_t i = 0; i < drives.size() && i < 8; ++i) list += (i ? ", " : "") + drives[i].lexically_relative(dir).string();
  if (drives.size() > 8) list += ", ...";
  throw Error(ErrorKind::kInvalidArgument, dir.string(),
              "holds " + std::to_string(drives.size()) + " KITTI raw drives (" + list + "): open one of them");
}

std::unique_ptr<FrameSource> openKittiRaw(const fs::path& drive_dir, const OpenOptions& options) {
  const fs::path image_dir = drive_dir / "image_02" / "data";
  const fs::path scan_dir = drive_dir / "velodyne_points" / "data";
  const fs::path oxts_dir = drive_dir / "oxts";
  std::vector<RawEntry> entries = listEntries(image_dir, scan_dir);
  if (entries.empty()) throw Error(ErrorKind::kCorrupt, drive_dir.string(), "KITTI raw drive holds no frames");
  const bool has_images = !entries.front().image.empty(), has_scans = !entries.front().scan.empty();

  const fs::path date_dir = dateFolder(drive_dir);
  const auto calibFile = [&](const char* name) { return findCalibrationFile(name, options.calib_dir, date_dir); };
  KittiRawCalibration calibration;
  // A scan-only drive is usable without the camera calibration; with images it is required.
  const bool has_camera_calibration =
      isRegularFile(date_dir / "calib_cam_to_cam.txt") || (options.calib_dir && isRegularFile(fs::path(*options.calib_dir) / "calib_cam_to_cam.txt"));
  if (has_images || has_camera_calibration)
    calibration = readKittiRawCalibration(calibFile("calib_cam_to_cam.txt"), calibFile("calib_velo_to_cam.txt"));
  applyCalibrationOverride(options.extrinsic_file, &calibration.camera, &calibration.T_camera_lidar);

  assignStamps(drive_dir, &entries);
  const bool has_oxts = isDirectory(oxts_dir / "data");
  if (has_oxts) {
    std::vector<std::size_t> numbers;
    for (const RawEntry& e : entries) numbers.push_back(e.number);
    std::vector<Pose> poses = readOxtsPoses(oxts_dir, numbers, options.origin, readKittiImuToVelo(calibFile("calib_imu_to_velo.txt")));
    for (std::size_t i = 0; i < entries.size(); ++i) entries[i].pose = std::move(poses[i]);
  }

  SourceInfo info;
  info.format = "kitti-raw";
  info.path = drive_dir.string();
  info.frames = entries.size();
  info.has_images = has_images;
  info.has_scans = has_scans;
  info.has_poses = has_oxts;
  if (has_images) {
    const cv::Size size = imageSize(entries.front().image);
    info.image_width = size.width;
    info.image_height = size.height;
  }
  if (has_scans) info.points_per_scan = readVelodyneScan(entries.front().scan).rows();
  if (has_oxts) {
    info.pose_source = "oxts";
    info.geo_origin = entries.front().pose->enu_origin;
  }
  if (calibration.camera.isValid()) info.calibration_summary = describeCalibration(calibration.camera, calibration.T_camera_lidar);
  return std::make_unique<KittiRawSource>(std::move(info), std::move(entries), std::move(calibration));
}

}  // namespace semmap

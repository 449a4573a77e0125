#include "drivers/pointcloud_source.hpp"

#include <algorithm>
#include <cctype>
#include <system_error>
#include <vector>

#include "drivers/dataset_files.hpp"
#include "drivers/extrinsic.hpp"
#include "drivers/pointcloud_io.hpp"
#include "pipeline/error.hpp"

namespace semmap {
namespace fs = std::filesystem;

namespace {

std::string lowerExtension(const fs::path& p) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext;
}

bool isCloudFile(const fs::path& p) {
  const std::string ext = lowerExtension(p);
  return isRegularFile(p) && (ext == ".pcd" || ext == ".ply");
}

std::vector<fs::path> cloudFilesIn(const fs::path& dir) {
  std::vector<fs::path> files;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(dir, ec))
    if (isCloudFile(entry.path())) files.push_back(entry.path());
  std::sort(files.begin(), files.end(), [](const fs::path& a, const fs::path& b) {
    return stemLess(a.stem().string(), b.stem().string());
  });
  for (std::size_t i = 1; i < files.size(); ++i)
    if (files[i].stem() == files[i - 1].stem())
      throw Error(ErrorKind::kCorrupt, files[i].string(), "two clouds share the stem '" + files[i].stem().string() + "'");
  return files;
}

/// `<stem>.calib` in calib_dir or beside the cloud, else the only *.calib there; empty if none.
fs::path calibrationFor(const fs::path& cloud, const OpenOptions& options) {
  std::vector<fs::path> dirs;
  if (options.calib_dir) dirs.emplace_back(*options.calib_dir);
  dirs.push_back(cloud.parent_path().empty() ? fs::path(".") : cloud.parent_path());
  for (const fs::path& dir : dirs) {
    const fs::path same_stem = dir / (cloud.stem().string() + ".calib");
    if (isRegularFile(same_stem)) return same_stem;
    std::vector<fs::path> any;
    std::error_code ec;
    for (const auto& entry : fs::directory_iterator(dir, ec))
      if (isRegularFile(entry.path()) && entry.path().extension() == ".calib") any.push_back(entry.path());
    if (any.size() == 1) return any.front();
    if (any.size() > 1)
      throw Error(ErrorKind::kCorrupt, dir.string(),
                  "several *.calib files and none named " + same_stem.filename().string() + ": which one applies?");
  }
  return {};
}

struct CloudEntry {
  fs::path cloud, image;
  std::optional<CalibrationFile> calibration;
};

CloudEntry makeEntry(const fs::path& cloud, const OpenOptions& options) {
  CloudEntry e;
  e.cloud = cloud;
  const fs::path image = fs::path(cloud).replace_extension(".png");
  if (isRegularFile(image)) e.image = image;
  if (options.extrinsic_file) {
    e.calibration = readCalibrationFile(*options.extrinsic_file);
  } else if (const fs::path calib = calibrationFor(cloud, options); !calib.empty()) {
    e.calibration = readCalibrationFile(calib.string());
  }
  if (!e.image.empty() && (!e.calibration || !e.calibration->camera))
    throw Error(ErrorKind::kNotFound, cloud.string(),
                "has an image but no calibration with a camera (K, image_size): add " + cloud.stem().string() + ".calib");
  return e;
}

class PointCloudSource final : public FrameSource {
 public:
  PointCloudSource(SourceInfo info, std::vector<CloudEntry> entries) : info_(std::move(info)), entries_(std::move(entries)) {}
  const SourceInfo& info() const override { return info_; }
  std::optional<Pose> pose(std::size_t i) const override {
    entry(i);
    return std::nullopt;
  }

  Frame frame(std::size_t i) const override {
    const CloudEntry& e = entry(i);
    Frame frame;
    frame.id = e.cloud.stem().string();
    frame.points_lidar = loadPointCloud(e.cloud);
    if (e.calibration) {
      frame.T_camera_lidar = e.calibration->T_camera_lidar;
      if (e.calibration->camera) frame.camera = *e.calibration->camera;
    }
    if (!e.image.empty()) {
      frame.image_bgr = readImageBgr(e.image);
      if (frame.image_bgr.cols != frame.camera.width || frame.image_bgr.rows != frame.camera.height)
        throw Error(ErrorKind::kCorrupt, e.image.string(),
                    "image is " + std::to_string(frame.image_bgr.cols) + "x" + std::to_string(frame.image_bgr.rows) +
                        " but its calibration's image_size is " + std::to_string(frame.camera.width) + "x" +
                        std::to_string(frame.camera.height));
    }
    return frame;
  }

 private:
  const CloudEntry& entry(std::size_t i) const {
    requireFrameIndex(i, entries_.size(), info_.path);
    return entries_[i];
  }

  SourceInfo info_;
  std::vector<CloudEntry> entries_;
};

}  // namespace

bool isPointCloudPath(const fs::path& path) {
  std::error_code ec;
  if (fs::is_directory(path, ec)) {
    for (const auto& entry : fs::directory_iterator(path, ec))
      if (isCloudFile(entry.path())) return true;
    return false;
  }
  return isCloudFile(path);
}

std::unique_ptr<FrameSource> openPointCloud(const fs::path& path, const OpenOptions& options) {
  std::error_code ec;
  const std::vector<fs::path> clouds = fs::is_directory(path, ec) ? cloudFilesIn(path) : std::vector<fs::path>{path};
  if (clouds.empty() || !isCloudFile(clouds.front()))
    throw Error(ErrorKind::kNotFound, path.string(), "no .pcd / .ply point clouds");
  std::vector<CloudEntry> entries;
  for (const fs::path& cloud : clouds) entries.push_back(makeEntry(cloud, options));

  SourceInfo info;
  info.format = "pointcloud";
  info.path = path.string();
  info.frames = entries.size();
  info.has_scans = true;
  const Frame first = PointCloudSource(info, {entries.front()}).frame(0);
  info.points_per_scan = static_cast<std::size_t>(first.points_lidar.rows());
  info.has_images = first.hasImage();
  info.image_width = first.image_bgr.cols;
  info.image_height = first.image_bgr.rows;
  if (entries.front().calibration) info.calibration_summary = describeCalibration(first.camera, first.T_camera_lidar);
  return std::make_unique<PointCloudSource>(std::move(info), std::move(entries));
}

}  // namespace semmap

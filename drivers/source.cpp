#include "drivers/source.hpp"

#include <filesystem>
#include <system_error>

#include "drivers/kitti_object.hpp"
#include "drivers/kitti_odometry.hpp"
#include "drivers/kitti_raw.hpp"
#include "drivers/label_images.hpp"
#include "drivers/log_format.hpp"
#include "drivers/pointcloud_source.hpp"
#include "drivers/sim/street.hpp"
#include "drivers/sim/target.hpp"
#include "drivers/dataset_files.hpp"
#include "pipeline/error.hpp"

namespace semmap {
namespace fs = std::filesystem;

namespace {

bool startsWith(const std::string& s, const char* prefix) { return s.rfind(prefix, 0) == 0; }

/// Detection of directory layouts, in the order documented on openSource.
std::string detectDirectory(const fs::path& p) {
  if (!findKittiRawDrive(p).empty()) return "kitti-raw";
  if (!findKittiObjectSplit(p).empty()) return "kitti-object";
  if (isLabelImageLayout(p)) return "label-images";
  if (!findOdometrySequences(p).empty()) return "semantic-kitti";
  if (!findCamvidRoot(p).empty()) return "camvid";
  if (isPointCloudPath(p)) return "pointcloud";
  return {};
}

}  // namespace

std::string detectFormat(const std::string& path) {
  if (startsWith(path, "sim:")) return "sim";
  const fs::path p(path);
  std::error_code ec;
  if (fs::is_regular_file(p, ec)) {
    if (isSemmapLog(p)) return "semmap-log";
    if (isPointCloudPath(p)) return "pointcloud";
    return {};
  }
  if (isDirectory(p)) return detectDirectory(p);
  return {};
}

std::string sourceIdentity(const std::string& path) {
  if (path.rfind("sim:", 0) == 0) return path;
  std::error_code ec;
  const fs::path canonical = fs::weakly_canonical(fs::absolute(path, ec), ec);
  if (ec || canonical.empty()) return path;
  std::string out = canonical.string();
  while (out.size() > 1 && out.back() == '/') out.pop_back();
  return out;
}

std::unique_ptr<FrameSource> openSource(const std::string& path, const OpenOptions& options) {
  if (startsWith(path, "sim:street")) return openSimStreet(path);
  if (startsWith(path, "sim:target")) return openSimTarget(path);
  if (startsWith(path, "sim:"))
    throw Error(ErrorKind::kUnsupported, path, "unknown synthetic scene (expected sim:street... or sim:target...)");
  std::error_code ec;
  if (!fs::exists(path, ec)) throw Error(ErrorKind::kNotFound, path, "no such file or directory");
  const std::string format = detectFormat(path);
  if (format == "semmap-log") return openSemmapLog(path);
  if (format == "pointcloud") return openPointCloud(path, options);
  if (format == "kitti-raw") return openKittiRaw(findKittiRawDrive(path), options);
  if (format == "kitti-object") return openKittiObject(path, options);
  if (format == "label-images") return openLabelImages(path, options);
  if (format == "semantic-kitti") return openKittiOdometry(path, options);
  if (format == "camvid") return openCamvid(path, options);
  if (fs::is_regular_file(path, ec))
    throw Error(ErrorKind::kUnsupported, path,
                "unrecognised file (expected a semmap log, or a .pcd / .ply point cloud; for KITTI data open its folder)");
  throw Error(ErrorKind::kUnsupported, path,
              "unrecognised dataset layout (looked for: KITTI raw image_02/data or velodyne_points/data; KITTI object "
              "calib/ + image_2/ or velodyne/; gt_label/ + sequences/; odometry calib.txt + velodyne/ or image_2/; "
              "CamVid train/ + trainannot/; .pcd / .ply files)");
}

}  // namespace semmap

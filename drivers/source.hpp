#pragma once
// Frame sources: every dataset format, synthetic scenes and semmap logs behind one interface.
//
// openSource() auto-detects the format from a path (or a `sim:` URI) so that every CLI command
// takes a dataset path. Parsers validate everything they read and throw semmap::Error naming
// the file and the problem; they never return a silently wrong frame.
#include <Eigen/Geometry>
#include <cstddef>
#include <memory>
#include <optional>
#include <string>

#include "pipeline/frame.hpp"
#include "pipeline/geo.hpp"

namespace semmap {

struct SourceInfo {
  std::string format;  // "kitti-raw", "semantic-kitti", "kitti-object", "camvid", "label-images",
                       // "pointcloud", "sim", "semmap-log"
  std::string path;
  std::size_t frames = 0;
  bool has_images = false;
  bool has_scans = false;
  bool has_point_labels = false;
  bool has_pixel_labels = false;
  bool has_poses = false;
  int image_width = 0, image_height = 0;  // of the first frame; 0 if no images
  std::size_t points_per_scan = 0;        // of the first frame; 0 if no scans
  std::string pose_source;                // "oxts", "poses.txt", "sim-gps-ins", ""
  std::optional<GeoPoint> geo_origin;     // ENU origin of the poses, when georeferenced
  std::string calibration_summary;        // one line, e.g. "fx=721.5 ... |t|=0.27 m"
  /// The true lidar→camera extrinsic, for sources that know it (synthetic scenes).
  std::optional<Eigen::Isometry3d> true_T_camera_lidar;
};

struct OpenOptions {
  /// Directory holding calibration files when they are not where the format expects them.
  std::optional<std::string> calib_dir;
  /// ENU origin for GPS/INS poses; default: the first fix of the sequence.
  std::optional<GeoPoint> origin;
  /// Extrinsic file (semmap's own format, see drivers/extrinsic.hpp) overriding the source's.
  std::optional<std::string> extrinsic_file;
};

class FrameSource {
 public:
  virtual ~FrameSource() = default;
  virtual const SourceInfo& info() const = 0;
  std::size_t size() const { return info().frames; }
  /// Frame at 0-based position i (precondition i < size(); throws Error kNotFound otherwise).
  /// Thread-safe for concurrent calls with different or equal i.
  virtual Frame frame(std::size_t i) const = 0;
};

/// Detects the format of `path` and opens it. Throws Error (kNotFound, kUnsupported, kCorrupt).
std::unique_ptr<FrameSource> openSource(const std::string& path, const OpenOptions& options = {});

}  // namespace semmap

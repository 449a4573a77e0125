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
#include <vector>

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
  std::string pose_source;                // "oxts", "poses.txt", "poses.txt+oxts", "sim-gps-ins", ""
  std::optional<GeoPoint> geo_origin;     // ENU origin of the poses, when georeferenced
  std::string calibration_summary;        // one line, e.g. "fx=721.5 ... |t|=0.27 m"
  /// The true lidar→camera extrinsic, for sources that know it (synthetic scenes).
  std::optional<Eigen::Isometry3d> true_T_camera_lidar;
  /// For semmap logs: the format and path of the source that was recorded; empty otherwise.
  std::string recorded_format, recorded_path;
  /// The places a source spans, when it spans several (a SemanticKITTI root: its sequence
  /// names), in the order of FrameSource::place; empty for a source of one place.
  std::vector<std::string> places;
};

struct OpenOptions {
  /// Directory holding calibration files when they are not where the format expects them.
  std::optional<std::string> calib_dir;
  /// ENU origin for GPS/INS poses; default: the first fix of the sequence.
  std::optional<GeoPoint> origin;
  /// Extrinsic file (semmap's own format, see drivers/extrinsic.hpp) overriding the source's.
  std::optional<std::string> extrinsic_file;
  /// An OXTS folder (`.../DATE_drive_NNNN_sync/oxts`) that georeferences an odometry /
  /// SemanticKITTI sequence: OXTS frame i is odometry frame i (KITTI seq 00 = 2011_10_03 drive
  /// 0027); the odometry trajectory is moved rigidly onto those GPS/INS poses (see
  /// drivers/kitti_odometry.hpp). Its IMU→Velodyne calibration (calib_imu_to_velo.txt) is looked
  /// up in calib_dir, then in the date folder above the drive folder. Ignored by other formats.
  std::optional<std::string> oxts_dir;
  /// For a SemanticKITTI / odometry root: open only these sequences ("00", "05"); empty = all.
  std::vector<std::string> sequences;
};

class FrameSource {
 public:
  virtual ~FrameSource() = default;
  virtual const SourceInfo& info() const = 0;
  std::size_t size() const { return info().frames; }
  /// Frame at 0-based position i (precondition i < size(); throws Error kNotFound otherwise).
  /// Thread-safe for concurrent calls with different or equal i.
  virtual Frame frame(std::size_t i) const = 0;
  /// The pose of frame i without loading its image or scan (same value as frame(i).pose).
  /// Sources override this when they can answer cheaply; the default loads the frame.
  virtual std::optional<Pose> pose(std::size_t i) const { return frame(i).pose; }
  /// The capture time of frame i without loading it (same value as frame(i).stamp_ns). With
  /// the source's identity (sourceIdentity) it names the frame: a map checks it before the
  /// frame is loaded, labelled or fused again. The default loads the frame.
  virtual std::int64_t stamp(std::size_t i) const { return frame(i).stamp_ns; }
  /// Where frame i was recorded, for sources that span several places (SourceInfo::places: a
  /// SemanticKITTI root's sequence name); empty for a source of one place.
  virtual std::string place(std::size_t) const { return {}; }
};

/// Detects the format of `path` and opens it. Throws Error (kNotFound, kUnsupported, kCorrupt).
///
/// Detection (first match wins; docs/datasets.md has the layouts):
///   `sim:street...` / `sim:target...`            synthetic scenes (drivers/sim/)
///   a file starting with the semmap log magic    semmap-log (docs/log-format.md)
///   `*.pcd` / `*.ply` file, or a folder of them  pointcloud (+ same-stem .png, *.calib)
///   folder with image_02/data or velodyne_points/data           kitti-raw drive
///   folder with calib/ and image_2/ or velodyne/ (or training/) kitti-object
///   folder with gt_label/ and sequences/                        label-images (KITTI seq 15 style)
///   folder with calib.txt and velodyne/ or image_2/, or sequences/NN/   semantic-kitti / odometry
///   folder with CamVid/ or {train,val,test} + *annot             camvid
std::unique_ptr<FrameSource> openSource(const std::string& path, const OpenOptions& options = {});

/// What names the sensor a source's frames come from, so that a frame is the same frame however
/// the source was spelt: a `sim:` URI as given, a path made absolute and canonical (symbolic
/// links, `..` and trailing slashes resolved). With FrameSource::stamp it is a frame's identity
/// in a map.
std::string sourceIdentity(const std::string& path);

/// Only the detection step of openSource: the format name it would use ("kitti-raw", ...), or
/// an empty string when nothing matches. Does not validate the dataset.
std::string detectFormat(const std::string& path);

}  // namespace semmap

// `semmap inspect PATH [--json]`: what a dataset, log or synthetic scene holds.
#include <Eigen/Core>
#include <cstdio>
#include <iostream>
#include <limits>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "drivers/source.hpp"
#include "drivers/source_flags.hpp"
#include "server/cli.hpp"

namespace semmap {
namespace {

/// Where the poses of a source go: bounding box of the lidar positions and the path length.
struct PoseExtent {
  std::size_t poses = 0;
  Eigen::Vector3d min = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector3d max = -Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  double path_length_m = 0.0;
};

PoseExtent measurePoseExtent(const FrameSource& source) {
  PoseExtent extent;
  std::optional<Eigen::Vector3d> previous;
  for (std::size_t i = 0; i < source.size(); ++i) {
    const std::optional<Pose> pose = source.pose(i);
    if (!pose) continue;
    const Eigen::Vector3d p = pose->T_world_lidar.translation();
    extent.min = extent.min.cwiseMin(p);
    extent.max = extent.max.cwiseMax(p);
    if (previous) extent.path_length_m += (p - *previous).norm();
    previous = p;
    ++extent.poses;
  }
  return extent;
}

std::string modalities(const SourceInfo& info) {
  std::vector<std::string> parts;
  if (info.has_images) parts.push_back("images");
  if (info.has_scans) parts.push_back("scans");
  if (info.has_point_labels) parts.push_back("point labels");
  if (info.has_pixel_labels) parts.push_back("pixel labels");
  if (info.has_poses) parts.push_back("poses");
  std::string out;
  for (const auto& p : parts) out += (out.empty() ? "" : ", ") + p;
  return out.empty() ? "none" : out;
}

nlohmann::json toJson(const SourceInfo& info, const std::optional<PoseExtent>& extent) {
  nlohmann::json j;
  j["format"] = info.format;
  j["path"] = info.path;
  j["frames"] = info.frames;
  j["has_images"] = info.has_images;
  j["has_scans"] = info.has_scans;
  j["has_point_labels"] = info.has_point_labels;
  j["has_pixel_labels"] = info.has_pixel_labels;
  j["has_poses"] = info.has_poses;
  j["image_width"] = info.image_width;
  j["image_height"] = info.image_height;
  j["points_per_scan"] = info.points_per_scan;
  j["pose_source"] = info.pose_source;
  j["calibration"] = info.calibration_summary;
  if (!info.recorded_format.empty()) {
    j["recorded_format"] = info.recorded_format;
    j["recorded_path"] = info.recorded_path;
  }
  j["has_true_extrinsic"] = info.true_T_camera_lidar.has_value();
  if (info.geo_origin)
    j["geo_origin"] = {{"lat_deg", info.geo_origin->lat_deg}, {"lon_deg", info.geo_origin->lon_deg},
                       {"alt_m", info.geo_origin->alt_m}};
  if (extent && extent->poses > 0)
    j["pose_extent"] = {{"poses", extent->poses},
                        {"min_m", {extent->min.x(), extent->min.y(), extent->min.z()}},
                        {"max_m", {extent->max.x(), extent->max.y(), extent->max.z()}},
                        {"path_length_m", extent->path_length_m}};
  return j;
}

void printText(const SourceInfo& info, const std::optional<PoseExtent>& extent) {
  const auto row = [](const char* key, const std::string& value) {
    std::printf("%-14s%s\n", key, value.c_str());
  };
  row("format", info.format);
  row("path", info.path);
  if (!info.recorded_format.empty()) row("recorded", info.recorded_format + " from " + info.recorded_path);
  row("frames", std::to_string(info.frames));
  row("modalities", modalities(info));
  if (info.has_images) row("image size", std::to_string(info.image_width) + "x" + std::to_string(info.image_height) + " px (first frame)");
  if (info.has_scans) row("points/scan", std::to_string(info.points_per_scan) + " (first frame)");
  row("calibration", info.calibration_summary.empty() ? "none" : info.calibration_summary);
  if (!info.has_poses) {
    row("poses", "none");
    return;
  }
  std::ostringstream poses;
  poses << info.pose_source;
  if (info.geo_origin) {
    char buffer[128];
    std::snprintf(buffer, sizeof buffer, ", ENU origin %.9f, %.9f, %.3f m", info.geo_origin->lat_deg, info.geo_origin->lon_deg,
                  info.geo_origin->alt_m);
    poses << buffer;
  } else {
    poses << ", local frame (not georeferenced)";
  }
  row("poses", poses.str());
  if (extent && extent->poses > 0) {
    char buffer[256];
    std::snprintf(buffer, sizeof buffer, "x [%.2f, %.2f] y [%.2f, %.2f] z [%.2f, %.2f] m, path %.2f m over %zu poses",
                  extent->min.x(), extent->max.x(), extent->min.y(), extent->max.y(), extent->min.z(), extent->max.z(),
                  extent->path_length_m, extent->poses);
    row("pose extent", buffer);
  }
}

int runInspect(const std::vector<std::string>& args) {
  cli::ArgParser parser("semmap inspect", "Show what a dataset, semmap log or synthetic scene holds: format, frames, "
                                          "modalities, image size, points per scan, calibration and poses.");
  parser.positional("PATH", "dataset folder, file, semmap log or sim: URI")
      .flag("--json", "print one JSON object instead of text");
  addSourceFlags(parser);
  parser.epilog("examples:\n  semmap inspect ../shared/data/kitti-raw/2011_09_26/2011_09_26_drive_0052_sync\n"
                "  semmap inspect data/sample/kitti-raw/2011_09_26/2011_09_26_drive_0052_sync --json");
  if (!parser.parse(args)) return 0;
  const auto source = openSource(parser.get("PATH"), sourceOptionsFromFlags(parser));
  const SourceInfo& info = source->info();
  const std::optional<PoseExtent> extent =
      info.has_poses ? std::optional<PoseExtent>(measurePoseExtent(*source)) : std::nullopt;
  if (parser.has("--json"))
    std::cout << toJson(info, extent).dump(2) << "\n";
  else
    printText(info, extent);
  return 0;
}

const cli::Registrar kRegisterInspect{{"inspect", "Show what a dataset, log or synthetic scene holds", runInspect}};

}  // namespace
}  // namespace semmap

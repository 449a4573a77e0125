// `semmap inspect PATH [--json]`: what a dataset, log or synthetic scene holds, or what a model
// file (.smm) holds.
#include <Eigen/Core>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iostream>
#include <limits>
#include <optional>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "drivers/source.hpp"
#include "drivers/source_flags.hpp"
#include "pipeline/model.hpp"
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

// ---- model files -------------------------------------------------------------------------------

/// The format version of a model file (one that starts with the model magic, whatever its
/// name); nullopt for any other file.
std::optional<std::uint32_t> modelFileVersion(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  unsigned char b[sizeof(model_file::kMagic) + 4] = {};
  if (!in.read(reinterpret_cast<char*>(b), sizeof b) || std::memcmp(b, model_file::kMagic, sizeof(model_file::kMagic)) != 0)
    return std::nullopt;
  const unsigned char* v = b + sizeof(model_file::kMagic);
  return static_cast<std::uint32_t>(v[0]) | static_cast<std::uint32_t>(v[1]) << 8 | static_cast<std::uint32_t>(v[2]) << 16 |
         static_cast<std::uint32_t>(v[3]) << 24;
}

/// The model's contents as documented in docs/training.md ("The model file").
nlohmann::json modelJson(const Model& model, std::uint32_t version) {
  const ModelContents& c = model.contents();
  nlohmann::json j;
  j["format_version"] = version;
  j["feature_set"] = c.features.name();
  j["feature_dims"] = c.features.dims();
  j["leaf_classes"] = nlohmann::json::array();
  for (ClassId l : c.classes.leaves()) j["leaf_classes"].push_back(c.classes.info(l).name);
  j["ground_split"] = {{"max_height_m", c.ground.max_height_m},
                       {"min_normal_cos", c.ground.min_normal_cos},
                       {"low_height_m", std::isfinite(c.ground.low_height_m) ? nlohmann::json(c.ground.low_height_m) : nlohmann::json()},
                       {"training_error", c.ground.training_error}};
  j["vote_segmentation"] = {{"k", c.segmentation.k},
                            {"min_size_px", c.segmentation.min_size_px},
                            {"training_accuracy", std::isnan(c.segmentation.training_accuracy)
                                                      ? nlohmann::json()
                                                      : nlohmann::json(c.segmentation.training_accuracy)}};
  j["provenance"] = {{"created_utc", c.provenance.created_utc},
                     {"command", c.provenance.command},
                     {"data_summary", c.provenance.data_summary},
                     {"semmap_version", c.provenance.semmap_version}};
  j["support_vectors"] = model.numSupportVectors();
  j["fast_centres"] = model.numFastCentres();
  j["experts"] = nlohmann::json::array();
  for (const Expert& e : c.experts) {
    nlohmann::json x;
    x["kind"] = toString(e.kind);
    x["branch"] = toString(e.branch);
    x["columns"] = e.columns.size();
    x["support_vectors"] = e.exact.basis.rows();
    x["fast_centres"] = e.fast.functions.empty() ? 0 : e.fast.basis.rows();
    x["pooling_weight"] = e.pooling_weight;
    x["classifiers"] = nlohmann::json::array();
    for (const TargetClassifier& k : e.classifiers) {
      nlohmann::json y;
      y["target"] = c.classes.info(k.target).name;
      y["refines"] = k.refines ? nlohmann::json(c.classes.info(*k.refines).name) : nlohmann::json();
      y["C"] = k.params.C;
      y["gamma"] = k.params.gamma;
      y["cv_accuracy"] = k.cv_accuracy;
      y["calib_accuracy"] = k.calib_accuracy;
      y["platt"] = {{"A", k.platt.A}, {"B", k.platt.B}};
      y["train"] = {{"positives", k.train_positives}, {"negatives", k.train_negatives}};
      y["calib"] = {{"positives", k.calib_positives}, {"negatives", k.calib_negatives}};
      x["classifiers"].push_back(y);
    }
    j["experts"].push_back(x);
  }
  return j;
}

void printModel(const nlohmann::json& j) {
  const auto row = [](const char* key, const std::string& value) { std::printf("%-14s%s\n", key, value.c_str()); };
  char buffer[256];
  row("format", "semmap model, version " + std::to_string(j["format_version"].get<std::uint32_t>()));
  row("feature set", j["feature_set"].get<std::string>() + " (" + std::to_string(j["feature_dims"].get<int>()) + " dims)");
  std::string leaves;
  for (const auto& l : j["leaf_classes"]) leaves += (leaves.empty() ? "" : ", ") + l.get<std::string>();
  row("classes", leaves);
  const auto& g = j["ground_split"];
  char low[64] = "";
  if (!g["low_height_m"].is_null()) std::snprintf(low, sizeof low, ", or height < %.3f m (low band)", g["low_height_m"].get<double>());
  std::snprintf(buffer, sizeof buffer, "height < %.3f m and normal cos > %.3f%s, training error %.2f %%", g["max_height_m"].get<double>(),
                g["min_normal_cos"].get<double>(), low, 100.0 * g["training_error"].get<double>());
  row("ground split", buffer);
  const auto& v = j["vote_segmentation"];
  std::snprintf(buffer, sizeof buffer, "FH k %.0f, min size %u px%s", v["k"].get<double>(), v["min_size_px"].get<unsigned>(),
                v["training_accuracy"].is_null() ? " (not tuned)" : "");
  row("vote", buffer);
  row("created", j["provenance"]["created_utc"].get<std::string>() + " by semmap " + j["provenance"]["semmap_version"].get<std::string>());
  row("command", j["provenance"]["command"].get<std::string>());
  std::snprintf(buffer, sizeof buffer, "%zu support vectors (exact), %zu reduced-set centres (fast)", j["support_vectors"].get<std::size_t>(),
                j["fast_centres"].get<std::size_t>());
  row("size", buffer);
  std::printf("experts:\n  expert/branch           weight  SVs    centres  classifiers (target: C, gamma, cv acc)\n");
  for (const auto& e : j["experts"]) {
    std::string classifiers;
    for (const auto& k : e["classifiers"]) {
      std::snprintf(buffer, sizeof buffer, "%s%s: %g, %g, %.3f", k["refines"].is_null() ? "" : (k["refines"].get<std::string>() + "/").c_str(),
                    k["target"].get<std::string>().c_str(), k["C"].get<double>(), k["gamma"].get<double>(), k["cv_accuracy"].get<double>());
      classifiers += (classifiers.empty() ? "" : "; ") + std::string(buffer);
    }
    std::snprintf(buffer, sizeof buffer, "  %-22s  %5.2f  %5zu  %7zu  ", (e["kind"].get<std::string>() + "/" + e["branch"].get<std::string>()).c_str(),
                  e["pooling_weight"].get<double>(), e["support_vectors"].get<std::size_t>(), e["fast_centres"].get<std::size_t>());
    std::printf("%s%s\n", buffer, classifiers.c_str());
  }
}

int runInspect(const std::vector<std::string>& args) {
  cli::ArgParser parser("semmap inspect", "Show what a dataset, semmap log or synthetic scene holds: format, frames, "
                                          "modalities, image size, points per scan, calibration and poses; or what a "
                                          "model file holds: feature set, ground split, vote segmentation, provenance, "
                                          "experts and their classifiers.");
  parser.positional("PATH", "dataset folder, file, semmap log, sim: URI or model file (.smm)")
      .flag("--json", "print one JSON object instead of text");
  addSourceFlags(parser);
  parser.epilog("examples:\n  semmap inspect ../shared/data/kitti-raw/2011_09_26/2011_09_26_drive_0052_sync\n"
                "  semmap inspect data/sample/kitti-raw/2011_09_26/2011_09_26_drive_0052_sync --json\n"
                "  semmap inspect models/default.smm");
  if (!parser.parse(args)) return 0;
  const std::string path = parser.get("PATH");
  if (const auto version = modelFileVersion(path)) {
    std::ifstream in(path, std::ios::binary);
    const Model model = Model::read(in, path);  // the validating reader: a corrupt file is an error
    const nlohmann::json j = modelJson(model, *version);
    if (parser.has("--json"))
      std::cout << j.dump(2) << "\n";
    else
      printModel(j);
    return 0;
  }
  const auto source = openSource(path, sourceOptionsFromFlags(parser));
  const SourceInfo& info = source->info();
  const std::optional<PoseExtent> extent =
      info.has_poses ? std::optional<PoseExtent>(measurePoseExtent(*source)) : std::nullopt;
  if (parser.has("--json"))
    std::cout << toJson(info, extent).dump(2) << "\n";
  else
    printText(info, extent);
  return 0;
}

const cli::Registrar kRegisterInspect{{"inspect", "Show what a dataset, log, synthetic scene or model file holds", runInspect}};

}  // namespace
}  // namespace semmap

#include "drivers/label_images.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <regex>
#include <system_error>
#include <vector>

#include "drivers/dataset_files.hpp"
#include "drivers/extrinsic.hpp"
#include "drivers/kitti_calib.hpp"
#include "pipeline/error.hpp"

namespace semmap {
namespace fs = std::filesystem;

namespace {

enum class LabelEncoding { kCamvidIds, kPalette };

struct LabelledImage {
  std::string id;
  fs::path image, labels;
  std::int64_t stamp_ns = 0;
};

std::string pixelName(int x, int y) { return "pixel (" + std::to_string(x) + ", " + std::to_string(y) + ")"; }

class LabelImageSource final : public FrameSource {
 public:
  LabelImageSource(SourceInfo info, std::vector<LabelledImage> entries, LabelEncoding encoding,
                   std::optional<CameraModel> camera)
      : info_(std::move(info)), entries_(std::move(entries)), encoding_(encoding), camera_(std::move(camera)) {}

  const SourceInfo& info() const override { return info_; }
  std::optional<Pose> pose(std::size_t i) const override {
    entry(i);
    return std::nullopt;
  }

  Frame frame(std::size_t i) const override {
    const LabelledImage& e = entry(i);
    Frame frame;
    frame.id = e.id;
    frame.stamp_ns = e.stamp_ns;
    frame.image_bgr = readImageBgr(e.image);
    frame.pixel_labels = encoding_ == LabelEncoding::kCamvidIds
                             ? classImageFromCamvidIds(readImageGray8(e.labels), e.labels.string())
                             : classImageFromPalette(readImageBgr(e.labels), e.labels.string());
    if (frame.pixel_labels.size() != frame.image_bgr.size())
      throw Error(ErrorKind::kCorrupt, e.labels.string(),
                  "label image is " + std::to_string(frame.pixel_labels.cols) + "x" + std::to_string(frame.pixel_labels.rows) +
                      " but its image is " + std::to_string(frame.image_bgr.cols) + "x" + std::to_string(frame.image_bgr.rows));
    frame.camera = camera_ ? *camera_ : nominalCamera(frame.image_bgr.cols, frame.image_bgr.rows);
    frame.camera.width = frame.image_bgr.cols;
    frame.camera.height = frame.image_bgr.rows;
    return frame;
  }

  /// f = width px, principal point at the centre: a placeholder for sources without intrinsics.
  static CameraModel nominalCamera(int width, int height) {
    CameraModel camera;
    camera.K << width, 0.0, 0.5 * (width - 1), 0.0, width, 0.5 * (height - 1), 0.0, 0.0, 1.0;
    camera.width = width;
    camera.height = height;
    return camera;
  }

 private:
  const LabelledImage& entry(std::size_t i) const {
    requireFrameIndex(i, entries_.size(), info_.path);
    return entries_[i];
  }

  SourceInfo info_;
  std::vector<LabelledImage> entries_;
  LabelEncoding encoding_;
  std::optional<CameraModel> camera_;
};

SourceInfo labelImageInfo(const std::string& format, const fs::path& path, const std::vector<LabelledImage>& entries,
                          const std::string& calibration_summary) {
  SourceInfo info;
  info.format = format;
  info.path = path.string();
  info.frames = entries.size();
  info.has_images = true;
  info.has_pixel_labels = true;
  const cv::Size size = imageSize(entries.front().image);
  info.image_width = size.width;
  info.image_height = size.height;
  info.calibration_summary = calibration_summary;
  return info;
}

/// Appends the labelled images of one image folder. A label without its image is an error; an
/// image without a label is an error unless `labels_may_be_sparse` (then it is skipped).
void pairImages(const fs::path& image_dir, const fs::path& label_dir, const std::string& id_prefix, bool labels_may_be_sparse,
                std::vector<LabelledImage>* out) {
  const std::vector<FrameFile> images = listFrameFiles(image_dir, ".png");
  const std::vector<FrameFile> labels = listFrameFiles(label_dir, ".png");
  if (!labels_may_be_sparse) requireSameStems(images, image_dir, labels, label_dir);
  const std::vector<fs::path> matched = matchByStem(images, image_dir, labels);
  for (std::size_t i = 0; i < images.size(); ++i)
    if (!matched[i].empty()) out->push_back({id_prefix + images[i].stem, images[i].path, matched[i], 0});
}

}  // namespace

cv::Mat classImageFromCamvidIds(const cv::Mat& ids, const std::string& where) {
  CV_Assert(ids.type() == CV_8UC1);
  std::array<std::optional<ClassId>, 256> lut;
  for (int v = 0; v < 256; ++v) lut[static_cast<std::size_t>(v)] = camvidClass(v);
  cv::Mat classes(ids.size(), CV_8UC1);
  for (int y = 0; y < ids.rows; ++y) {
    const std::uint8_t* in = ids.ptr<std::uint8_t>(y);
    std::uint8_t* out = classes.ptr<std::uint8_t>(y);
    for (int x = 0; x < ids.cols; ++x) {
      const auto& mapped = lut[in[x]];
      if (!mapped)
        throw Error(ErrorKind::kCorrupt, where, pixelName(x, y) + " has value " + std::to_string(in[x]) +
                                                    ", not a CamVid class id (0-11)");
      out[x] = mapped->value;
    }
  }
  return classes;
}

cv::Mat classImageFromPalette(const cv::Mat& color_bgr, const std::string& where) {
  CV_Assert(color_bgr.type() == CV_8UC3);
  cv::Mat classes(color_bgr.size(), CV_8UC1);
  for (int y = 0; y < color_bgr.rows; ++y) {
    const cv::Vec3b* in = color_bgr.ptr<cv::Vec3b>(y);
    std::uint8_t* out = classes.ptr<std::uint8_t>(y);
    for (int x = 0; x < color_bgr.cols; ++x) {
      const Rgb rgb{in[x][2], in[x][1], in[x][0]};
      const auto mapped = camvidPaletteClass(rgb);
      if (!mapped)
        throw Error(ErrorKind::kCorrupt, where,
                    pixelName(x, y) + " has colour (" + std::to_string(rgb.r) + "," + std::to_string(rgb.g) + "," +
                        std::to_string(rgb.b) + "), not in the CamVid palette");
      out[x] = mapped->value;
    }
  }
  return classes;
}

fs::path findCamvidRoot(const fs::path& path) {
  for (const fs::path& candidate : {path, path / "CamVid"})
    for (const char* split : {"train", "val", "test"})
      if (isDirectory(candidate / split) && isDirectory(candidate / (std::string(split) + "annot"))) return candidate;
  return {};
}

bool isLabelImageLayout(const fs::path& path) { return isDirectory(path / "gt_label") && isDirectory(path / "sequences"); }

std::unique_ptr<FrameSource> openCamvid(const fs::path& path, const OpenOptions& options) {
  const fs::path root = findCamvidRoot(path);
  if (root.empty()) throw Error(ErrorKind::kNotFound, path.string(), "not a CamVid folder (no train/ + trainannot/, val/, test/)");
  std::vector<LabelledImage> entries;
  for (const char* split : {"train", "val", "test"}) {
    const fs::path images = root / split, labels = root / (std::string(split) + "annot");
    if (isDirectory(images) != isDirectory(labels))
      throw Error(ErrorKind::kCorrupt, (isDirectory(images) ? labels : images).string(), "missing (CamVid splits come in image / annot pairs)");
    if (isDirectory(images)) pairImages(images, labels, std::string(split) + "/", /*labels_may_be_sparse=*/false, &entries);
  }
  if (entries.empty()) throw Error(ErrorKind::kCorrupt, root.string(), "CamVid folder holds no images");
  std::optional<CameraModel> camera;
  std::string summary = "none published (nominal f = width px)";
  if (options.extrinsic_file) {
    // A user who knows the CamVid camera may give it in a semmap calibration file.
    const CalibrationFile calibration = readCalibrationFile(*options.extrinsic_file);
    camera = calibration.camera;
    if (camera) summary = describeCalibration(*camera, calibration.T_camera_lidar);
  }
  SourceInfo info = labelImageInfo("camvid", root, entries, summary);
  return std::make_unique<LabelImageSource>(std::move(info), std::move(entries), LabelEncoding::kCamvidIds, camera);
}

std::unique_ptr<FrameSource> openLabelImages(const fs::path& path, const OpenOptions& options) {
  if (!isLabelImageLayout(path)) throw Error(ErrorKind::kNotFound, path.string(), "no gt_label/ and sequences/ folders");
  std::vector<FrameFile> label_dirs;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(path / "gt_label", ec))
    if (entry.is_directory(ec)) label_dirs.push_back({entry.path().filename().string(), entry.path()});
  std::sort(label_dirs.begin(), label_dirs.end(), [](const FrameFile& a, const FrameFile& b) { return a.stem < b.stem; });
  if (label_dirs.empty()) throw Error(ErrorKind::kCorrupt, (path / "gt_label").string(), "holds no label folders");

  static const std::regex kTrailingNumber("([0-9]+)$");
  std::vector<LabelledImage> entries;
  std::optional<CameraModel> camera;
  Eigen::Isometry3d T_camera_lidar = Eigen::Isometry3d::Identity();
  for (const FrameFile& label_dir : label_dirs) {
    std::smatch match;
    if (!std::regex_search(label_dir.stem, match, kTrailingNumber))
      throw Error(ErrorKind::kCorrupt, label_dir.path.string(), "label folder name does not end in a sequence number");
    // KITTI names sequences with two digits ("15", "03").
    char sequence_name[16];
    std::snprintf(sequence_name, sizeof sequence_name, "%02d", std::stoi(match[1].str().substr(0, 6)));
    const fs::path sequence = path / "sequences" / sequence_name;
    if (!isDirectory(sequence / "image_2"))
      throw Error(ErrorKind::kNotFound, (sequence / "image_2").string(), "image folder for labels " + label_dir.path.string() + " not found");
    pairImages(sequence / "image_2", label_dir.path, std::string(sequence_name) + "/", /*labels_may_be_sparse=*/true, &entries);
    if (!camera && (isRegularFile(sequence / "calib.txt") || options.calib_dir)) {
      const KittiCalibFile calib = KittiCalibFile::read(findCalibrationFile("calib.txt", options.calib_dir, sequence));
      const SplitProjection P2 = splitProjection(calib.matrix3x4("P2"), calib.sourceName() + " [P2]");
      camera = CameraModel{};
      camera->K = P2.K;
      T_camera_lidar = Eigen::Translation3d(P2.t) * calib.rigid3x4("Tr");
    }
  }
  if (entries.empty()) throw Error(ErrorKind::kCorrupt, (path / "gt_label").string(), "holds no label images");
  if (options.extrinsic_file) {
    if (!camera) camera = CameraModel{};
    applyCalibrationOverride(options.extrinsic_file, &*camera, &T_camera_lidar);
  }
  std::string summary = "none (nominal f = width px)";
  if (camera) {
    CameraModel described = *camera;
    const cv::Size size = imageSize(entries.front().image);
    described.width = size.width;
    described.height = size.height;
    summary = describeCalibration(described, T_camera_lidar);
  }
  SourceInfo info = labelImageInfo("label-images", path, entries, summary);
  return std::make_unique<LabelImageSource>(std::move(info), std::move(entries), LabelEncoding::kPalette, camera);
}

}  // namespace semmap

// `semmap label PATH --model M.smm --out DIR [--frame N | --frames A:B]`: labels frames with
// Labeller::label (paper Sec. 5-6) and writes, per frame, an overlay PNG (labelled points in
// their class colours over the image) and a labelled PLY.
#include <algorithm>
#include <array>
#include <bit>
#include <cctype>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <map>
#include <memory>
#include <opencv2/imgcodecs.hpp>
#include <optional>
#include <string>
#include <type_traits>
#include <vector>

#include "drivers/overlay.hpp"
#include "drivers/source.hpp"
#include "drivers/source_flags.hpp"
#include "pipeline/error.hpp"
#include "pipeline/labeller.hpp"
#include "pipeline/labeller_options.hpp"
#include "pipeline/model.hpp"
#include "server/cli.hpp"

namespace semmap {
namespace {

namespace fs = std::filesystem;

/// Frame ids may hold ':', '#', '/' (sim:street#3): keep file names portable.
std::string fileStem(const std::string& id, std::size_t position) {
  std::string stem;
  for (const char c : id) stem += std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_' || c == '.' ? c : '_';
  return stem.empty() ? "frame_" + std::to_string(position) : stem;
}

/// Frame positions from --frame N or --frames A:B (half-open); all frames by default.
std::vector<std::size_t> selectFrames(const cli::ArgParser& p, std::size_t num_frames) {
  if (p.has("--frame") && p.has("--frames")) throw cli::UsageError("give --frame or --frames, not both");
  std::size_t begin = 0, end = num_frames;
  if (p.has("--frame")) {
    const long long n = p.getInt("--frame");
    if (n < 0) throw cli::UsageError("--frame must be >= 0");
    begin = static_cast<std::size_t>(n);
    end = begin + 1;
  } else if (p.has("--frames")) {
    const std::string range = p.get("--frames");
    const auto colon = range.find(':');
    try {
      if (colon == std::string::npos) throw std::invalid_argument("no colon");
      begin = colon == 0 ? 0 : std::stoull(range.substr(0, colon));
      end = colon + 1 == range.size() ? num_frames : std::stoull(range.substr(colon + 1));
    } catch (const std::exception&) {
      throw cli::UsageError("--frames must look like A:B (0-based, B excluded; either may be omitted)");
    }
    end = std::min(end, num_frames);
  }
  if (begin >= num_frames || begin >= end)
    throw Error(ErrorKind::kNotFound, p.has("--frame") ? "--frame" : "--frames",
                "selects no frame of the source's " + std::to_string(num_frames));
  std::vector<std::size_t> frames;
  for (std::size_t i = begin; i < end; ++i) frames.push_back(i);
  return frames;
}

template <typename T>
void putLittleEndian(std::ostream& out, T value) {
  static_assert(std::is_trivially_copyable_v<T>);
  std::array<unsigned char, sizeof(T)> bytes{};
  std::memcpy(bytes.data(), &value, sizeof(T));
  if constexpr (std::endian::native == std::endian::big) std::reverse(bytes.begin(), bytes.end());
  out.write(reinterpret_cast<const char*>(bytes.data()), sizeof(T));
}

/// Binary little-endian PLY: x y z intensity (float), red green blue (class colour), class
/// (leaf id), segment (image segment, -1 = not voted), confidence (posterior of the class).
void writeLabelledPly(const fs::path& path, const LabelledScan& scan, const ClassSet& classes) {
  std::ofstream out(path, std::ios::binary);
  if (!out) throw Error(ErrorKind::kIo, path.string(), "cannot create file");
  out << "ply\nformat binary_little_endian 1.0\n"
      << "comment semmap labelled scan, frame " << scan.frame_id << "\n"
      << "element vertex " << scan.size() << "\n"
      << "property float x\nproperty float y\nproperty float z\nproperty float intensity\n"
      << "property uchar red\nproperty uchar green\nproperty uchar blue\n"
      << "property uchar class\nproperty int segment\nproperty float confidence\nend_header\n";
  for (std::size_t k = 0; k < scan.size(); ++k) {
    const auto row = static_cast<Eigen::Index>(k);
    for (int c = 0; c < 4; ++c) putLittleEndian(out, scan.points_lidar(row, c));
    const Rgb colour = classes.info(scan.class_id[k]).color;
    putLittleEndian(out, colour.r);
    putLittleEndian(out, colour.g);
    putLittleEndian(out, colour.b);
    putLittleEndian(out, scan.class_id[k].value);
    putLittleEndian(out, scan.segment_id[k]);
    putLittleEndian(out, scan.posterior(row, scan.class_id[k].value));
  }
  if (!out.flush()) throw Error(ErrorKind::kIo, path.string(), "write failed (disk full?)");
}

/// The labelled points in their class colours over the image (drivers' overlay renderer, fed
/// the predicted labels as if they were ground truth).
void writeOverlay(const fs::path& path, const Frame& frame, const LabelledScan& scan, const ClassSet& classes,
                  int dot_px) {
  Frame labelled = frame;
  labelled.points_lidar = scan.points_lidar;
  labelled.point_labels = scan.class_id;
  OverlayOptions options;
  options.color = DotColor::kLabel;
  options.dot_radius_px = dot_px;
  const Rendering picture = frame.hasImage() ? renderProjection(labelled, options, classes)
                                             : renderBirdsEye(labelled, options, classes);
  bool written = false;
  try {
    written = cv::imwrite(path.string(), picture.image_bgr);
  } catch (const cv::Exception& e) {
    throw Error(ErrorKind::kIo, path.string(), std::string("cannot write image: ") + e.what());
  }
  if (!written) throw Error(ErrorKind::kIo, path.string(), "cannot write image");
}

LabellerOptions labellerOptions(const cli::ArgParser& p, const Model& model) {
  LabellerOptions o = p.has("--exact") ? LabellerOptions::paperExact() : LabellerOptions{};
  if (p.has("--no-vote")) o.vote = false;
  o.overrideSegmentation(model.segmentation(), cli::segmentKFlag(p), cli::segmentMinFlag(p));
  if (p.has("--per-segment")) {
    const long long k = p.getInt("--per-segment");
    if (k < 0 || k > 1'000'000) throw cli::UsageError("--per-segment must be in [0, 1000000]");
    o.max_classified_per_segment = static_cast<int>(k);
  }
  const long long threads = p.getInt("--threads");
  if (threads < 1 || threads > 2) throw cli::UsageError("--threads must be 1 or 2");
  o.threads = static_cast<int>(threads);
  if (std::string why; !o.isValid(&why)) throw cli::UsageError(why);
  return o;
}

std::shared_ptr<const Model> loadModel(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(ErrorKind::kNotFound, path, "cannot open model file");
  return std::make_shared<const Model>(Model::read(in, path));
}

void printFrameSummary(const LabelledScan& scan, const ClassSet& classes, const fs::path& png, const fs::path& ply) {
  std::map<std::string, std::size_t> counts;
  for (const auto c : scan.class_id) ++counts[classes.info(c).name];
  std::cout << "frame '" << scan.frame_id << "': " << scan.size() << " points labelled in " << std::fixed
            << std::setprecision(1) << scan.timings.total() << " ms (stage sum)\n  ";
  for (const auto& [name, n] : counts) std::cout << name << " " << n << "  ";
  std::cout << "\n  ";
  for (const auto& [stage, ms] : scan.timings.ms) std::cout << stage << " " << ms << " ms  ";
  std::cout << "\n  wrote " << png.string() << ", " << ply.string() << "\n";
}

int runLabel(const std::vector<std::string>& args) {
  cli::ArgParser parser("semmap label",
                        "Label the laser points each camera image sees (Posner et al. 2008, Sec. 5-6: planes, "
                        "features, ground split, calibrated SVMs, vote over image segments) and write an overlay PNG "
                        "and a labelled PLY per frame. Frames without an image are labelled from geometry alone.");
  parser.positional("PATH", "dataset folder, file, semmap log or sim: URI")
      .option("--model", "M.smm", "model file (semmap train)")
      .option("--out", "DIR", "output folder (created if missing)")
      .option("--frame", "N", "label only frame N (0-based)")
      .option("--frames", "A:B", "label frames A..B-1 (default: every frame)")
      .flag("--exact", "the paper's method: every point classified with the exact kernel (slow)")
      .flag("--no-vote", "point-wise labels, no vote over image segments")
      .option("--per-segment", "K", "classify at most K points per image segment, 0 = all (default 12)")
      .option("--segment-k", "K", "FH k of the vote's image segmentation (default: the model's, chosen in training)")
      .option("--segment-min", "PX", "smallest segment of the vote's segmentation [px at half scale] (default: the model's; 20 labels offline data better and costs ~40 % more time, models/README.md)")
      .option("--threads", "N", "1 or 2 worker threads", "2")
      .option("--dot", "PX", "dot radius in the overlay", "1");
  addSourceFlags(parser);
  parser.epilog(
      "outputs per frame:\n  DIR/<frame id>_labels.png   labelled points over the image (bird's-eye view without image)\n"
      "  DIR/<frame id>.ply          x y z intensity red green blue class segment confidence\n"
      "example:\n  semmap label ../shared/data/kitti-raw/2011_09_26/2011_09_26_drive_0052_sync --model "
      "models/default.smm --frame 0 --out /tmp/labels");
  if (!parser.parse(args)) return 0;
  const long long dot = parser.getInt("--dot");
  if (dot < 0 || dot > 20) throw cli::UsageError("--dot must be in 0..20");
  const fs::path out_dir = parser.get("--out");
  const auto model = loadModel(parser.get("--model"));
  const LabellerOptions options = labellerOptions(parser, *model);
  const Labeller labeller(model, options);
  const auto source = openSource(parser.get("PATH"), sourceOptionsFromFlags(parser));
  const std::vector<std::size_t> frames = selectFrames(parser, source->size());
  std::error_code ec;
  fs::create_directories(out_dir, ec);
  if (ec) throw Error(ErrorKind::kIo, out_dir.string(), "cannot create folder: " + ec.message());

  const bool verbose = frames.size() <= 5;
  std::optional<cli::Progress> progress;
  if (!verbose) progress.emplace("labelling", frames.size());
  std::map<std::string, std::pair<double, double>> stage_ms;  // sum, max
  std::size_t points = 0;
  for (const std::size_t i : frames) {
    const Frame frame = source->frame(i);
    const LabelledScan scan = labeller.label(frame);
    const std::string stem = fileStem(frame.id, i);
    const fs::path png = out_dir / (stem + "_labels.png"), ply = out_dir / (stem + ".ply");
    if (scan.size() > 0) writeOverlay(png, frame, scan, model->classes(), static_cast<int>(dot));
    writeLabelledPly(ply, scan, model->classes());
    points += scan.size();
    for (const auto& [stage, ms] : scan.timings.ms) {
      auto& [sum, max] = stage_ms[stage];
      sum += ms;
      max = std::max(max, ms);
    }
    if (verbose) printFrameSummary(scan, model->classes(), png, ply);
    if (progress) progress->tick();
  }
  if (progress) progress->finish();
  std::cout << "labelled " << frames.size() << " frame(s), " << points << " points; stage times mean / max [ms]:\n";
  for (const auto& [stage, t] : stage_ms)
    std::cout << "  " << std::left << std::setw(20) << stage << std::right << std::fixed << std::setprecision(1)
              << t.first / static_cast<double>(frames.size()) << " / " << t.second << "\n";
  return 0;
}

const cli::Registrar kRegisterLabel{{"label", "Label frames: overlay PNG and labelled PLY per frame", runLabel}};

}  // namespace
}  // namespace semmap

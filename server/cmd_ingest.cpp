// `semmap ingest PATH (--model M | --truth) --map DB ...`: label a log's frames and fuse them
// into a semantic map. Resumable: frames the map already holds for this source and model are
// skipped, so re-running an interrupted ingest finishes it.
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <string>

#include "drivers/source.hpp"
#include "drivers/source_flags.hpp"
#include "mapstore/semantic_map.hpp"
#include "pipeline/error.hpp"
#include "pipeline/labeller.hpp"
#include "pipeline/labeller_options.hpp"
#include "pipeline/model.hpp"
#include "server/cli.hpp"

namespace semmap {
namespace {

/// Ground-truth labels as one-hot posteriors; a label naming an inner node (SemanticKITTI's
/// `building` = wall) spreads its mass evenly over the leaves it covers.
LabelledScan truthScan(const Frame& frame, const ClassSet& classes) {
  if (frame.point_labels.size() != static_cast<std::size_t>(frame.points_lidar.rows()))
    throw Error(ErrorKind::kInvalidArgument, "--truth", "frame " + frame.id + " has no per-point ground truth");
  const std::size_t k = classes.numLeaves();
  std::vector<Eigen::Index> rows;
  for (std::size_t i = 0; i < frame.point_labels.size(); ++i)
    if (!frame.point_labels[i].isIgnored() && classes.contains(frame.point_labels[i])) rows.push_back(Eigen::Index(i));
  LabelledScan scan;
  scan.stamp_ns = frame.stamp_ns;
  scan.frame_id = frame.id;
  scan.points_lidar.resize(Eigen::Index(rows.size()), 4);
  scan.posterior = Eigen::MatrixXf::Zero(Eigen::Index(rows.size()), Eigen::Index(k));
  scan.class_id.resize(rows.size());
  scan.source_index.resize(rows.size());
  scan.segment_id.assign(rows.size(), -1);
  for (std::size_t r = 0; r < rows.size(); ++r) {
    const ClassId label = frame.point_labels[std::size_t(rows[r])];
    scan.points_lidar.row(Eigen::Index(r)) = frame.points_lidar.row(rows[r]);
    scan.source_index[r] = static_cast<std::uint32_t>(rows[r]);
    int covered = 0;
    for (std::size_t c = 0; c < k; ++c)
      if (classes.covers(label, ClassId(std::uint8_t(c)))) {
        if (!covered) scan.class_id[r] = ClassId(std::uint8_t(c));
        ++covered;
      }
    for (std::size_t c = 0; c < k; ++c)
      if (classes.covers(label, ClassId(std::uint8_t(c)))) scan.posterior(Eigen::Index(r), Eigen::Index(c)) = 1.0f / float(covered);
  }
  return scan;
}

std::pair<std::size_t, std::size_t> frameRange(const cli::ArgParser& args, std::size_t size) {
  auto text = args.maybe("--frames");
  if (!text) return {0, size};
  const auto colon = text->find(':');
  try {
    if (colon == std::string::npos) throw std::invalid_argument(*text);
    const std::size_t a = colon == 0 ? 0 : std::stoull(text->substr(0, colon));
    const std::size_t b = colon + 1 == text->size() ? size : std::stoull(text->substr(colon + 1));
    if (a > b) throw std::invalid_argument(*text);
    return {std::min(a, size), std::min(b, size)};
  } catch (const std::exception&) {
    throw cli::UsageError("--frames: expected A:B (0-based, B exclusive; either may be empty), got '" + *text + "'");
  }
}

int runIngest(const std::vector<std::string>& argv) {
  cli::ArgParser args("ingest", "Label a log's frames and fuse them into a semantic map (resumable).");
  args.positional("PATH", "dataset, semmap log or sim: URI (see `semmap inspect`)")
      .option("--map", "DB", "map file (created when missing)")
      .option("--model", "FILE", "trained model (`semmap train`) that labels the frames")
      .flag("--truth", "fuse the source's ground-truth point labels instead of a model's")
      .option("--resolution-m", "R", "voxel size of a new map [m]", "0.1")
      .option("--tile-size-m", "S", "tile edge of a new map [m]", "64")
      .option("--fusion", "RULE", "class fusion of a new map: log-posterior-sum, posterior-mean, argmax-vote",
              "argmax-vote")
      .flag("--ray-cast", "clear free space along each ray (slower; lets things that moved away fade)")
      .option("--max-range-m", "R", "ignore returns further than this [m]", "60")
      .option("--frames", "A:B", "only frames A (inclusive) to B (exclusive), 0-based")
      .option("--memory-mb", "MB", "memory budget for loaded tiles", "512")
      .flag("--print-commits", "print `committed <stamp_ns>` on stdout after each frame's commit returned");
  addSourceFlags(args);
  args.epilog(
      "The map's origin is --origin, else the source's georeference (first GPS fix). A map that\n"
      "exists keeps its origin, resolution and fusion rule. Re-running the same ingest resumes it.\n"
      "example: semmap ingest 'sim:street?frames=50&seed=3' --truth --map street.db");
  if (!args.parse(argv)) return 0;
  const bool truth = args.has("--truth");
  if (truth == args.maybe("--model").has_value()) throw cli::UsageError("give exactly one of --model FILE or --truth");
  const std::string map_path = args.get("--map");

  const OpenOptions source_options = sourceOptionsFromFlags(args);
  const auto source = openSource(args.get("PATH"), source_options);
  if (source->info().places.size() > 1)
    throw cli::UsageError(args.get("PATH") + " spans " + std::to_string(source->info().places.size()) +
                          " places, each with its own poses: map one (e.g. --sequences " + source->info().places.front() + ")");

  std::shared_ptr<const Model> model;
  std::unique_ptr<Labeller> labeller;
  std::string model_id = "truth";
  if (!truth) {
    const std::string model_path = args.get("--model");
    std::ifstream in(model_path, std::ios::binary);
    if (!in) throw Error(ErrorKind::kNotFound, model_path, "cannot open model file");
    model = std::make_shared<const Model>(Model::read(in, model_path));
    labeller = std::make_unique<Labeller>(model, LabellerOptions{});
    model_id = model_path;
  }

  MapOptions options;
  if (source_options.origin) options.origin = *source_options.origin;
  else if (source->info().geo_origin) options.origin = *source->info().geo_origin;
  else if (!std::filesystem::exists(map_path))
    throw cli::UsageError("a new map needs --origin LAT,LON,ALT: the source has no georeference");
  options.resolution_m = args.getDouble("--resolution-m");
  options.tile_size_m = args.getDouble("--tile-size-m");
  options.fusion.rule = parseFusionRule(args.get("--fusion"), "--fusion");
  options.memory_budget_bytes = static_cast<std::size_t>(std::max(1LL, args.getInt("--memory-mb"))) << 20;
  options.model_id = model_id;
  cli::reportMapWarnings(options);
  const ClassSet& classes = model ? model->classes() : ClassSet::defaultSet();
  auto map = SemanticMap::open(map_path, options, classes);

  IntegrateOptions integrate;
  integrate.ray_cast_free_space = args.has("--ray-cast");
  integrate.max_range_m = args.getDouble("--max-range-m");
  const auto [first, last] = frameRange(args, source->size());
  // A frame is its source and stamp: the same drive spelt another way, or ingested again with
  // another model, resumes instead of fusing its frames twice.
  const std::int64_t run = map->beginRun(sourceIdentity(args.get("PATH")), model_id);
  const bool print_commits = args.has("--print-commits");

  std::size_t added = 0, resumed = 0, no_pose = 0, points = 0;
  const auto t0 = std::chrono::steady_clock::now();
  {
    cli::Progress progress("ingest", last - first);
    // Progress counts frames done; the last one is counted once the map's tiles are written too,
    // so that a failure anywhere leaves "stopped at N/M", never a "100 %" before an error.
    for (std::size_t i = first; i < last; ++i) {
      if (i > first) progress.tick();
      const std::optional<Pose> pose = source->pose(i);
      if (!pose) {
        ++no_pose;
        continue;
      }
      // Checked before the frame is loaded (or rendered) and labelled: resuming is cheap.
      std::int64_t stamp = source->stamp(i);
      if (stamp == 0 && i > 0) stamp = static_cast<std::int64_t>(i);  // sources without stamps
      if (map->hasFrame(run, stamp)) {
        ++resumed;
        continue;
      }
      Frame frame = source->frame(i);
      frame.stamp_ns = stamp;
      LabelledScan scan = truth ? truthScan(frame, map->classes()) : labeller->label(frame);
      scan.stamp_ns = frame.stamp_ns;
      if (map->integrate(run, scan, frame.pose ? *frame.pose : *pose, integrate)) {
        ++added;
        points += scan.size();
        if (print_commits) {
          std::printf("committed %lld\n", static_cast<long long>(frame.stamp_ns));
          std::fflush(stdout);
        }
      } else {
        ++resumed;
      }
    }
    map->flush();
    progress.finish();
  }
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const MapInfo info = map->info();
  std::cerr << "ingest: " << added << " frames fused (" << points << " labelled points), " << resumed
            << " already in the map, " << no_pose << " without a pose; " << seconds << " s\n"
            << "map " << map_path << ": " << info.voxels << " voxels in " << info.tiles << " tiles, " << info.frames
            << " frames in " << info.runs.size() << " run(s)\n";
  return 0;
}

const cli::Registrar kRegister{{"ingest", "Fuse a log's labelled frames into a semantic map", runIngest}};

}  // namespace
}  // namespace semmap

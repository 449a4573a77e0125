#include "server/training_run.hpp"

#include <array>
#include <cmath>
#include <cstdio>
#include <functional>
#include <iomanip>
#include <iostream>

#include "drivers/source_flags.hpp"
#include "pipeline/error.hpp"
#include "pipeline/labeller_options.hpp"
#include "pipeline/pooling_tuning.hpp"
#include "pipeline/vote_tuning.hpp"

namespace semmap {
namespace {

int positiveInt(const cli::ArgParser& p, const std::string& name) {
  const long long v = p.getInt(name);
  if (v < 1 || v > 10'000'000) throw cli::UsageError(name + " must be in [1, 10000000]");
  return static_cast<int>(v);
}

/// Reads every selected frame of `argument` into the training set (from `cache` where it has them).
void addSource(const std::string& argument, bool supplementary, const OpenOptions& open_options,
               const SampleExtractionOptions& extraction, TrainingSet& set, std::ostream& log, TrainingDataCache* cache) {
  const DataSelection selection = DataSelection::parse(argument);
  const auto source = openSource(selection.path, open_options);
  const auto frames = selection.frames(source->size());
  log << (supplementary ? "supplement " : "data ") << argument << ": " << source->info().format << ", " << frames.size() << " of "
      << source->size() << " frames\n";
  cli::Progress progress("reading " + source->info().format, frames.size());
  for (std::size_t f : frames) {
    if (const FrameTrainingData* cached = cache ? cache->find(selection.path, f) : nullptr) {
      set.add(*cached, supplementary);
    } else {
      SampleExtractionOptions o = extraction;
      o.seed = extraction.seed * 1000003u + static_cast<std::uint32_t>(f);
      FrameTrainingData rows = extractTrainingData(source->frame(f), o);
      set.add(rows, supplementary);
      if (cache) cache->put(selection.path, f, std::move(rows));
    }
    progress.tick();
  }
  progress.finish();
}

/// Calls `visit(frame, index)` for each selected frame of every argument whose source `wanted`
/// accepts, with a progress bar "<doing> on <format>".
void forEachSelectedFrame(const std::vector<std::string>& arguments, const OpenOptions& open_options, const std::string& doing,
                          const std::function<bool(const SourceInfo&)>& wanted,
                          const std::function<void(const Frame&, std::size_t)>& visit) {
  for (const auto& argument : arguments) {
    const DataSelection selection = DataSelection::parse(argument);
    const auto source = openSource(selection.path, open_options);
    const SourceInfo info = source->info();
    if (!wanted(info)) continue;
    const auto frames = selection.frames(source->size());
    cli::Progress progress(doing + " on " + info.format, frames.size());
    for (std::size_t f : frames) {
      visit(source->frame(f), f);
      progress.tick();
    }
    progress.finish();
  }
}

/// Chooses the segment vote's image segmentation (VoteTuner) on the selected frames of
/// `arguments` that have images and labels; prints the grid. Untuned (the former defaults) when
/// none has both.
VoteSegmentation tuneVote(const std::shared_ptr<const Model>& model, const std::vector<std::string>& arguments,
                          const OpenOptions& open_options, std::uint32_t seed, std::ostream& log) {
  VoteTuningOptions options;
  options.seed = seed;
  VoteTuner tuner(model, LabellerOptions{}, options);
  forEachSelectedFrame(
      arguments, open_options, "choosing the vote segmentation",
      [](const SourceInfo& info) { return info.has_images && (info.has_point_labels || info.has_pixel_labels); },
      [&](const Frame& frame, std::size_t f) { tuner.add(frame, f); });
  const VoteSegmentation best = tuner.best();
  if (tuner.frames() == 0) {
    log << "vote segmentation: no training frame has an image and labels; keeping k " << best.k << ", min size "
        << best.min_size_px << " px\n";
    return best;
  }
  log << std::fixed << std::setprecision(2) << "vote segmentation on " << tuner.frames() << " frames, "
      << static_cast<std::size_t>(tuner.points()) << " points (meta-class accuracy; point-wise " << 100.0 * tuner.pointwiseAccuracy()
      << " %; chosen: the coarsest within " << 100.0 * options.tolerance << " points of the best):\n     k  min px  voted %\n";
  for (const auto& c : tuner.candidates()) {
    char line[96];
    std::snprintf(line, sizeof line, "  %5.0f  %6d  %6.2f%s\n", static_cast<double>(c.k), c.min_size_px, 100.0 * c.voted_accuracy,
                  c.k == best.k && c.min_size_px == static_cast<int>(best.min_size_px) ? "  <- chosen" : "");
    log << line;
  }
  return best;
}

/// Chooses the appearance experts' weight in the product of experts (PoolingTuner) on the
/// selected frames of `arguments` that have a scan, an image and labels; prints the candidates.
/// The model comes back unchanged (weights 1) when no frame qualifies.
Model tunePooling(const std::shared_ptr<const Model>& model, const std::vector<std::string>& arguments,
                  const OpenOptions& open_options, std::ostream& log) {
  PoolingTuningOptions options;
  PoolingTuner tuner(model, LabellerOptions{}, options);
  forEachSelectedFrame(
      arguments, open_options, "choosing the appearance weight",
      [](const SourceInfo& info) { return info.has_scans && info.has_images && (info.has_point_labels || info.has_pixel_labels); },
      [&](const Frame& frame, std::size_t) { tuner.add(frame); });
  if (tuner.frames() == 0) {
    log << "appearance weight: no --pooling-data frame has a scan, an image and labels; keeping 1 (the plain product)\n";
    return *model;
  }
  const std::array<float, 2> best = tuner.best();
  const std::array<double, 2> points = tuner.points();
  log << std::fixed << std::setprecision(2) << "appearance weight on " << tuner.frames() << " frames, "
      << static_cast<std::size_t>(points[0]) << " ground and " << static_cast<std::size_t>(points[1])
      << " non-ground points (macro-averaged F1 of the point-wise meta classes %; chosen: the nearest 1 within "
      << 100.0 * options.tolerance << " points of the best):\n  weight   ground  non-ground\n";
  for (const auto& c : tuner.candidates()) {
    char line[128];
    std::snprintf(line, sizeof line, "  %6.2f  %7.2f%s  %7.2f%s\n", static_cast<double>(c.weight), 100.0 * c.macro_f1[0],
                  c.weight == best[0] ? " <-" : "   ", 100.0 * c.macro_f1[1], c.weight == best[1] ? " <-" : "");
    log << line;
  }
  for (Branch b : {Branch::kGround, Branch::kNonGround})
    if (!combinesExperts(*model, b)) log << "  (" << toString(b) << ": the model does not combine geometry and appearance there)\n";
  return withAppearanceWeights(*model, best);
}

}  // namespace

const FrameTrainingData* TrainingDataCache::find(const std::string& path, std::size_t frame) const {
  const auto it = rows_.find({path, frame});
  return it == rows_.end() ? nullptr : &it->second;
}

void TrainingDataCache::put(const std::string& path, std::size_t frame, FrameTrainingData data) {
  rows_[{path, frame}] = std::move(data);
}

void addTrainingFlags(cli::ArgParser& p) {
  p.option("--feature-set", "NAME", "minimal | icra07 | extgeom | extgeom-texture (Table 3; SIFT) | extgeom-remission (+ lidar remission) | extgeom-hog (extgeom + gradient histogram) | extgeom-hog-remission (both)", std::string("extgeom"))
      .option("--per-class", "N", "training data per class and classifier (paper: 8000)", std::string("8000"))
      .option("--calib-per-class", "N", "Platt calibration hold-out per class (paper: 2000)", std::string("2000"))
      .option("--min-samples", "N", "classes with fewer samples in an expert's data are not its targets", std::string("100"))
      .option("--grid", "quick|paper", "(C, gamma) search grid, five-fold cross-validation", std::string("quick"))
      .option("--centres", "N", "reduced-set centres per expert for the fast kernel (0 = exact basis in float)", std::string("512"))
      .option("--centre-iterations", "N", "rounds moving the reduced-set centres to fit the exact decision values at the training samples (0 = k-means centres)", std::string("10"))
      .flag("--no-full-expert", "never train the full expert (geometry x appearance only)")
      .flag("--paper-ground-split", "the paper's two ground thresholds only (no low band for kerbs and steps)")
      .flag("--splitter-texture", "give the appearance ground/non-ground splitter the texture descriptor too (default: colour and position only)")
      .option("--supplement-mix", "S", "the domain mix: share of --supplement rows in every class that has --data rows, in an expert that takes a supplement (0 = none; docs/training.md)", std::string("0.15"))
      .flag("--no-vote-tuning", "keep the vote's former segmentation (k 300, 50 px) instead of choosing it on the training frames")
      .option("--vote-segment", "K,PX", "fix the vote's segmentation (FH k, minimum segment in px at half scale) instead of choosing it on the training frames")
      .option("--threads", "N", "classifiers trained concurrently", std::string("2"))
      .option("--seed", "S", "seed of every random choice (sampling, folds, reservoirs)", std::string("1"));
  addSourceFlags(p);
}

TrainingRun trainingRunFromFlags(const cli::ArgParser& p) {
  const auto spec = FeatureSpec::fromName(p.get("--feature-set"));
  if (!spec) throw cli::UsageError("unknown --feature-set '" + p.get("--feature-set") + "' (minimal, icra07, extgeom, extgeom-texture, extgeom-remission, extgeom-hog, extgeom-hog-remission)");
  const std::string grid = p.get("--grid");
  if (grid != "quick" && grid != "paper") throw cli::UsageError("--grid must be quick or paper");
  TrainingRun run;
  TrainingOptions& options = run.options;
  options.features = *spec;
  options.per_class = positiveInt(p, "--per-class");
  options.calib_per_class = positiveInt(p, "--calib-per-class");
  options.min_samples = positiveInt(p, "--min-samples");
  options.grid = grid == "paper" ? GridPreset::kPaper : GridPreset::kQuick;
  options.threads = positiveInt(p, "--threads");
  options.seed = static_cast<std::uint32_t>(p.getInt("--seed"));
  options.full_expert = !p.has("--no-full-expert");
  options.ground.low_band = !p.has("--paper-ground-split");
  options.splitter_texture = p.has("--splitter-texture");
  options.supplement_mix = p.getDouble("--supplement-mix");
  options.fast.centres = static_cast<int>(p.getInt("--centres"));
  if (options.fast.centres < 0) throw cli::UsageError("--centres must be >= 0");
  options.fast.centre_iterations = static_cast<int>(p.getInt("--centre-iterations"));
  if (options.fast.centre_iterations < 0) throw cli::UsageError("--centre-iterations must be >= 0");
  std::string why;
  if (!options.isValid(&why)) throw cli::UsageError(why);
  run.vote_tuning = !p.has("--no-vote-tuning") && !p.has("--vote-segment");
  if (p.has("--vote-segment")) {
    if (p.has("--no-vote-tuning")) throw cli::UsageError("give one of --no-vote-tuning and --vote-segment");
    const std::vector<double> v = p.getDoubles("--vote-segment", 2, 2);
    if (!(v[0] > 0.0 && v[0] <= 1e6) || !(v[1] >= 1.0 && v[1] <= 1e6) || v[1] != std::floor(v[1]))
      throw cli::UsageError("--vote-segment K,PX needs K in (0, 10^6] and a whole PX in [1, 10^6]");
    run.fixed_vote.k = static_cast<float>(v[0]);
    run.fixed_vote.min_size_px = static_cast<std::uint32_t>(v[1]);
  }
  run.open_options = sourceOptionsFromFlags(p);
  return run;
}

Model runTraining(const TrainingRun& run, std::ostream& log, TrainingReport* report, TrainingDataCache* cache) {
  const TrainingOptions& options = run.options;
  TrainingSetOptions set_options;
  set_options.reservoir_per_class = options.per_class + options.calib_per_class;
  set_options.seed = options.seed;
  TrainingSet set(ClassSet::defaultSet(), set_options);
  SampleExtractionOptions extraction = SampleExtractionOptions::fromLabeller(LabellerOptions{}, options.features);
  extraction.seed = options.seed;
  for (const auto& d : run.data) addSource(d, false, run.open_options, extraction, set, log, cache);
  for (const auto& s : run.supplements) addSource(s, true, run.open_options, extraction, set, log, cache);
  log << "training set (kind class seen->kept):\n" << set.summary();

  std::unique_ptr<cli::Progress> bar;
  std::string bar_label;
  Model model = trainModel(set, options, [&](const TrainingProgress& tp) {
    if (tp.total == 0) return;
    // Two counted stages: the classifiers, then the experts' reduced sets (fast kernel).
    const std::string label = tp.stage.rfind("reduced set", 0) == 0 ? "fitting reduced sets" : "training classifiers";
    if (!bar || label != bar_label) {
      if (bar) bar->finish();
      bar = std::make_unique<cli::Progress>(label, tp.total);
      bar_label = label;
    }
    bar->set(tp.done);
  }, report);
  if (bar) bar->finish();
  if (!run.pooling.empty()) {
    // Before the vote tuning: the weights change the posteriors the vote sums.
    model = tunePooling(std::make_shared<const Model>(std::move(model)), run.pooling, run.open_options, log);
  }
  if (run.vote_tuning) {
    // The vote's segmentation, on the --data frames with images (else the supplements').
    auto trained = std::make_shared<const Model>(std::move(model));
    VoteSegmentation vote = tuneVote(trained, run.data, run.open_options, options.seed, log);
    if (std::isnan(vote.training_accuracy)) vote = tuneVote(trained, run.supplements, run.open_options, options.seed, log);
    ModelContents contents = trained->contents();
    contents.segmentation = vote;
    model = Model::fromContents(std::move(contents));
  } else {
    ModelContents contents = model.contents();
    contents.segmentation = run.fixed_vote;
    model = Model::fromContents(std::move(contents));
  }
  return model;
}

bool selectionsOverlap(const DataSelection& a, const DataSelection& b) {
  if (a.path != b.path) return false;
  if (a.ranges.empty() || b.ranges.empty()) return true;
  for (const auto& [a0, a1] : a.ranges)
    for (const auto& [b0, b1] : b.ranges)
      if (a0 < b1 && b0 < a1) return true;
  return false;
}

std::string toArgument(const DataSelection& selection) {
  std::string out = selection.path;
  for (std::size_t i = 0; i < selection.ranges.size(); ++i) {
    out += i == 0 ? '@' : ',';
    out += std::to_string(selection.ranges[i].first);
    out += ':';
    out += std::to_string(selection.ranges[i].second);
  }
  return out;
}

}  // namespace semmap

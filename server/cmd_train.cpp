// `semmap train --data PATH [--data PATH ...] --out M.smm`: trains a model (paper Sec. 6-7)
// from labelled frames of any source openSource() reads. docs/training.md explains the design.
#include <chrono>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <functional>
#include <cmath>
#include <iomanip>
#include <iostream>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "drivers/source.hpp"
#include "drivers/source_flags.hpp"
#include "pipeline/error.hpp"
#include "pipeline/labeller_options.hpp"
#include "pipeline/pooling_tuning.hpp"
#include "pipeline/training.hpp"
#include "pipeline/vote_tuning.hpp"
#include "server/cli.hpp"
#include "server/version.hpp"

namespace semmap {
namespace {

using cli::takeRepeated;

std::string utcNow() {
  const std::time_t t = std::chrono::system_clock::to_time_t(std::chrono::system_clock::now());
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

int positiveInt(const cli::ArgParser& p, const std::string& name) {
  const long long v = p.getInt(name);
  if (v < 1 || v > 10'000'000) throw cli::UsageError(name + " must be in [1, 10000000]");
  return static_cast<int>(v);
}

/// Reads every selected frame of `argument` into the training set.
void addSource(const std::string& argument, bool supplementary, const OpenOptions& open_options,
               const SampleExtractionOptions& extraction, TrainingSet& set, std::ostream& log) {
  const DataSelection selection = DataSelection::parse(argument);
  const auto source = openSource(selection.path, open_options);
  const auto frames = selection.frames(source->size());
  log << (supplementary ? "supplement " : "data ") << selection.path << ": " << source->info().format << ", " << frames.size()
      << " of " << source->size() << " frames\n";
  cli::Progress progress("reading " + source->info().format, frames.size());
  for (std::size_t f : frames) {
    SampleExtractionOptions o = extraction;
    o.seed = extraction.seed * 1000003u + static_cast<std::uint32_t>(f);
    set.add(extractTrainingData(source->frame(f), o), supplementary);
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

/// True when two selections may share a frame: the same source and overlapping frame ranges
/// (no ranges = every frame).
bool overlaps(const DataSelection& a, const DataSelection& b) {
  if (a.path != b.path) return false;
  if (a.ranges.empty() || b.ranges.empty()) return true;
  for (const auto& [a0, a1] : a.ranges)
    for (const auto& [b0, b1] : b.ranges)
      if (a0 < b1 && b0 < a1) return true;
  return false;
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

void printReport(const TrainingReport& report, const Model& model, std::ostream& out) {
  const auto& g = report.ground;
  out << std::fixed << std::setprecision(3) << "ground split: height < " << g.split.max_height_m << " m and normal cos > "
      << g.split.min_normal_cos;
  if (std::isfinite(g.split.low_height_m)) out << ", or height < " << g.split.low_height_m << " m (low band)";
  out << ", training error " << 100.0 * g.split.training_error << " % (" << g.num_ground
      << " ground, " << g.num_non_ground << " non-ground data)\n";
  out << "classifiers:\n";
  out << "  expert      branch      target                    C        gamma    cv acc  calib acc  train+/-     SVs\n";
  for (const auto& c : report.classifiers) {
    char line[256];
    std::snprintf(line, sizeof line, "  %-11s %-11s %-24s %8.2f %8.4f  %6.3f  %8.3f  %5u/%-5u %6zu\n", toString(c.expert),
                  toString(c.branch), c.target.c_str(), c.classifier.params.C, c.classifier.params.gamma,
                  c.classifier.cv_accuracy, c.classifier.calib_accuracy, c.classifier.train_positives,
                  c.classifier.train_negatives, c.support_vectors);
    out << line;
  }
  for (const auto& n : report.notes) out << "note: " << n << "\n";
  const VoteSegmentation& v = model.segmentation();
  out << "vote segmentation: k " << v.k << ", min size " << v.min_size_px << " px";
  if (std::isnan(v.training_accuracy)) out << " (not tuned)\n";
  else out << " (voted meta-class accuracy " << 100.0 * v.training_accuracy << " % on the training frames with images)\n";
  for (const auto& e : model.contents().experts)
    if (e.kind == ExpertKind::kAppearance)
      out << "appearance/" << toString(e.branch) << ": weight " << std::setprecision(2) << e.pooling_weight
          << " in the product of experts\n" << std::setprecision(3);
  out << "model: " << model.contents().experts.size() << " experts, " << model.numSupportVectors() << " support vectors (exact), "
      << model.numFastCentres() << " reduced-set centres (fast)\n";
}

int runTrain(const std::vector<std::string>& raw_args) {
  std::vector<std::string> args = raw_args;
  const std::vector<std::string> data = takeRepeated(args, "--data");
  const std::vector<std::string> supplements = takeRepeated(args, "--supplement");
  const std::vector<std::string> pooling = takeRepeated(args, "--pooling-data");
  std::vector<std::string> data_and_supplements = data;
  data_and_supplements.insert(data_and_supplements.end(), supplements.begin(), supplements.end());

  cli::ArgParser p("semmap train", "Train a semmap model: Bayes ground split + Platt-calibrated one-vs-all RBF SVMs.");
  p.option("--data", "PATH[@A:B,...]", "labelled dataset, log or sim: URI; repeat for several; @ranges picks frames")
      .option("--supplement", "PATH[@A:B,...]", "data for classes no --data labels (e.g. synthetic walls; geometry experts take it only to refine a class --data labels), mixed into the other classes up to --supplement-mix (docs/training.md); repeatable")
      .option("--out", "FILE", "model file to write (.smm)")
      .option("--feature-set", "NAME", "minimal | icra07 | extgeom | extgeom-texture (Table 3; SIFT) | extgeom-remission (+ lidar remission) | extgeom-hog (extgeom + gradient histogram) | extgeom-hog-remission (both)", std::string("extgeom"))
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
      .option("--pooling-data", "PATH[@A:B,...]", "held-out frames with scan, image and labels (not training frames) on which the appearance experts' weight in the product of experts is chosen per branch (docs/training.md); repeatable; without it the weight is 1")
      .flag("--no-vote-tuning", "keep the vote's former segmentation (k 300, 50 px) instead of choosing it on the training frames")
      .option("--threads", "N", "classifiers trained concurrently", std::string("2"))
      .option("--seed", "S", "seed of every random choice (sampling, folds, reservoirs)", std::string("1"));
  addSourceFlags(p);
  p.epilog(
      "Example (the shipped model, see models/README.md):\n"
      "  semmap train --data ../shared/data/semantic-kitti@0:2 --data ../shared/data/camvid@0:3,4:7,8:11 \\\n"
      "               --data ../shared/data/kitti-object@0:2 --data ../shared/data/kitti-odometry-seq15 \\\n"
      "               --supplement 'sim:street?frames=20&seed=11' --pooling-data 'sim:street?frames=6&seed=5' \\\n"
      "               --pooling-data 'sim:street?frames=6&seed=6' --feature-set extgeom-hog-remission \\\n"
      "               --out models/default.smm\n"
      "Frames with point labels and images train every expert; scans without images train the geometry\n"
      "expert; labelled images without scans train the appearance expert (pixels are sampled).");
  if (!p.parse(args)) return 0;
  if (data.empty()) throw cli::UsageError("at least one --data PATH is required (see 'semmap train --help')");
  // Before the long training, not after it.
  for (const auto& held_out : pooling)
    for (const auto& trained_on : data_and_supplements)
      if (overlaps(DataSelection::parse(held_out), DataSelection::parse(trained_on)))
        std::cerr << "warning: --pooling-data " << held_out << " overlaps the training data " << trained_on
                  << ": an expert is sure of its own training rows, so the weight chosen there favours it\n";
  const std::string out_path = p.get("--out");
  const auto spec = FeatureSpec::fromName(p.get("--feature-set"));
  if (!spec) throw cli::UsageError("unknown --feature-set '" + p.get("--feature-set") + "' (minimal, icra07, extgeom, extgeom-texture, extgeom-remission, extgeom-hog, extgeom-hog-remission)");
  const std::string grid = p.get("--grid");
  if (grid != "quick" && grid != "paper") throw cli::UsageError("--grid must be quick or paper");

  TrainingOptions options;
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
  std::string command = "semmap train";
  for (const auto& a : raw_args) command += " " + a;
  options.provenance = ModelProvenance{utcNow(), command, "", kVersion};

  TrainingSetOptions set_options;
  set_options.reservoir_per_class = options.per_class + options.calib_per_class;
  set_options.seed = options.seed;
  TrainingSet set(ClassSet::defaultSet(), set_options);
  SampleExtractionOptions extraction = SampleExtractionOptions::fromLabeller(LabellerOptions{}, *spec);
  extraction.seed = options.seed;
  const OpenOptions open_options = sourceOptionsFromFlags(p);
  for (const auto& d : data) addSource(d, false, open_options, extraction, set, std::cerr);
  for (const auto& s : supplements) addSource(s, true, open_options, extraction, set, std::cerr);
  std::cerr << "training set (kind class seen->kept):\n" << set.summary();

  std::unique_ptr<cli::Progress> bar;
  TrainingReport report;
  const auto start = std::chrono::steady_clock::now();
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
  }, &report);
  if (bar) bar->finish();
  if (!pooling.empty()) {
    // Before the vote tuning: the weights change the posteriors the vote sums.
    model = tunePooling(std::make_shared<const Model>(std::move(model)), pooling, open_options, std::cerr);
  }
  if (!p.has("--no-vote-tuning")) {
    // The vote's segmentation, on the --data frames with images (else the supplements').
    auto trained = std::make_shared<const Model>(std::move(model));
    VoteSegmentation vote = tuneVote(trained, data, open_options, options.seed, std::cerr);
    if (std::isnan(vote.training_accuracy)) vote = tuneVote(trained, supplements, open_options, options.seed, std::cerr);
    ModelContents contents = trained->contents();
    contents.segmentation = vote;
    model = Model::fromContents(std::move(contents));
  }
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();

  // Write next to the target and rename, so an interrupted run never leaves half a model.
  const std::string tmp = out_path + ".tmp";
  {
    std::ofstream f(tmp, std::ios::binary | std::ios::trunc);
    if (!f) throw Error(ErrorKind::kIo, tmp, "cannot open for writing");
    model.write(f);
    f.close();
    if (!f) throw Error(ErrorKind::kIo, tmp, "write failed");
  }
  std::error_code ec;
  std::filesystem::rename(tmp, out_path, ec);
  if (ec) throw Error(ErrorKind::kIo, out_path, "cannot move the model into place: " + ec.message());

  printReport(report, model, std::cout);
  std::cout << "wrote " << out_path << " (" << std::filesystem::file_size(out_path) << " bytes) after " << std::setprecision(1)
            << seconds << " s of training\n";
  return 0;
}

const cli::Registrar kRegisterTrain{{"train", "Train a model from labelled data (SVM bank + Platt, Bayes ground split)", runTrain}};

}  // namespace
}  // namespace semmap

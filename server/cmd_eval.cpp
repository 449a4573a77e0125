// `semmap eval PATH --model M [--json] [--out DIR]`: the paper's evaluation (Sec. 7) on labelled
// data. docs/eval.md documents the output and the JSON.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "drivers/source.hpp"
#include "drivers/source_flags.hpp"
#include "pipeline/error.hpp"
#include "pipeline/labeller.hpp"
#include "pipeline/labeller_options.hpp"
#include "pipeline/metrics.hpp"
#include "pipeline/training.hpp"
#include "server/cli.hpp"
#include "server/scoring_run.hpp"

namespace semmap {
namespace {

int runEval(const std::vector<std::string>& raw_args) {
  std::vector<std::string> args = raw_args;
  const std::vector<std::string> also = cli::takeRepeated(args, "--also");
  cli::ArgParser p("semmap eval", "Evaluate a model on labelled data: the paper's Tables 5-8 and Figs. 11, 12, 14.");
  p.positional("PATH", "labelled dataset, log or sim: URI; PATH@A:B,C:D evaluates only those frames (0-based, half-open)")
      .option("--also", "PATH[@A:B,...]", "another labelled source scored into the same report (pooled: every point counts once); repeatable")
      .option("--model", "FILE", "model file (.smm)", std::string("models/default.smm"))
      .flag("--json", "print one JSON object instead of tables (docs/eval.md)")
      .option("--out", "DIR", "also write confusion PNGs, roc.csv/png, timing.csv and report.json here")
      .option("--kernel", "fast|exact", "SVM evaluation: reduced-set fast kernel or every support vector", std::string("fast"))
      .option("--per-segment", "N", "classify at most N points per image segment, the vote labels the rest (0 = every point)",
              std::string("0"))
      .flag("--no-vote", "point-wise labels only (voted = point-wise)")
      .option("--segment-k", "K", "FH k of the vote's image segmentation (default: the model's, chosen in training)")
      .option("--segment-min", "PX", "smallest segment of the vote's segmentation [px at half scale] (default: the model's)")
      .option("--pixel-stride", "PX", "grid spacing of the scored pixels of label images without scans", std::string("4"))
      .option("--seed", "S", "seed of pixel sampling and ROC folds", std::string("1"));
  addSourceFlags(p);
  p.epilog("Ground truth naming an inner node (SemanticKITTI 'building' = wall) counts a prediction correct\n"
           "when the node covers it. Sources without images: voted = point-wise. Label images without scans:\n"
           "the sampled labelled pixels are the points.");
  if (!p.parse(args)) return 0;
  const std::string kernel = p.get("--kernel");
  if (kernel != "fast" && kernel != "exact") throw cli::UsageError("--kernel must be fast or exact");
  const long long per_segment = p.getInt("--per-segment");
  const long long stride = p.getInt("--pixel-stride");
  if (per_segment < 0 || stride < 1) throw cli::UsageError("--per-segment must be >= 0 and --pixel-stride >= 1");
  const std::uint32_t seed = static_cast<std::uint32_t>(p.getInt("--seed"));

  const std::string model_path = p.get("--model");
  auto model = std::make_shared<const Model>(loadModelFile(model_path));
  LabellerOptions options;
  options.classify.kernel = kernel == "exact" ? ClassifyOptions::Kernel::kExact : ClassifyOptions::Kernel::kFast;
  options.max_classified_per_segment = static_cast<int>(per_segment);
  options.overrideSegmentation(model->segmentation(), cli::segmentKFlag(p), cli::segmentMinFlag(p));
  if (std::string why; !options.isValid(&why)) throw cli::UsageError(why);
  options.vote = !p.has("--no-vote");
  const Labeller labeller(model, options);
  PixelSampleOptions pixels;
  pixels.stride_px = static_cast<int>(stride);
  pixels.boundary_margin_px = 0;  // score every labelled pixel on the grid, boundaries included
  pixels.max_per_label = 1 << 30;

  std::vector<std::string> paths{p.get("PATH")};
  paths.insert(paths.end(), also.begin(), also.end());
  // Every source opens before any is scored: a wrong path fails at once, not after minutes.
  std::vector<std::pair<std::unique_ptr<FrameSource>, std::vector<std::size_t>>> sources;
  for (const auto& path : paths) {
    const DataSelection selection = DataSelection::parse(path);
    auto source = openSource(selection.path, sourceOptionsFromFlags(p));
    auto frames = selection.frames(source->size());
    sources.emplace_back(std::move(source), std::move(frames));
  }
  EvaluationOptions eval_options;
  eval_options.seed = seed;
  Evaluation evaluation(model->classes(), eval_options);
  std::size_t skipped = 0;
  for (auto& [source, frames] : sources) skipped += scoreFrames(*source, frames, *model, labeller, pixels, seed, evaluation);
  const EvaluationReport report = evaluation.report();
  std::string described = paths.front();
  for (std::size_t i = 1; i < paths.size(); ++i) described += " + " + paths[i];
  nlohmann::json j = evaluationJson(report, described, model_path, skipped);
  j["sources"] = paths;
  j["feature_set"] = model->features().name();
  j["vote_segmentation"] = {{"k", labeller.options().segmentation.k}, {"min_size_px", labeller.options().segmentation.min_size_px}};
  if (p.has("--json")) {
    std::cout << j.dump(2) << "\n";
  } else {
    std::string formats;
    for (const auto& src : sources) formats += (formats.empty() ? "" : ", ") + src.first->info().format;
    std::cout << "model " << model_path << " on " << described << " (" << formats << ", kernel " << kernel << ")\n"
              << "feature set " << model->features().name() << ", vote segmentation k " << labeller.options().segmentation.k
              << ", min size " << labeller.options().segmentation.min_size_px << " px"
              << (options.segmentation_from_model ? " (the model's)" : " (--segment-k/--segment-min)") << "\n";
    if (skipped) std::cout << skipped << " frames without labels were skipped\n";
    printEvaluation(report, std::cout);
  }
  if (auto out = p.maybe("--out")) writeEvaluationFiles(*out, report, j, model->classes());
  return 0;
}

const cli::Registrar kRegisterEval{{"eval", "Evaluate a model on labelled data (precision/recall, confusion, ROC, timing)", runEval}};

}  // namespace
}  // namespace semmap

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
#include "pipeline/appearance.hpp"
#include "pipeline/error.hpp"
#include "pipeline/frame_scoring.hpp"
#include "pipeline/labeller.hpp"
#include "pipeline/labeller_options.hpp"
#include "pipeline/metrics.hpp"
#include "pipeline/plots.hpp"
#include "pipeline/segmentation.hpp"
#include "pipeline/training.hpp"
#include "pipeline/vote.hpp"
#include "server/cli.hpp"

namespace semmap {
namespace {

Model loadModel(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(ErrorKind::kNotFound, path, "cannot open model file");
  return Model::read(in, path);
}

nlohmann::json number(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }

nlohmann::json scoresJson(const ViewReport& view) {
  nlohmann::json j = nlohmann::json::object();
  for (const auto& s : view.scores)
    j[s.name] = {{"precision", number(s.precision)}, {"recall", number(s.recall)}, {"support", s.support}, {"predicted", s.predicted}};
  return j;
}

nlohmann::json reportJson(const EvaluationReport& r, const std::string& source, const std::string& model_path, std::size_t skipped) {
  nlohmann::json j;
  j["source"] = source;
  j["model"] = model_path;
  j["frames"] = r.frames;
  j["frames_without_labels"] = skipped;
  j["points"] = r.points;
  j["ground_error"] = number(r.ground_error);
  j["voted_ground_error"] = number(r.voted_ground_error);
  j["voted_ground_as_non_ground"] = number(r.voted_ground_as_non_ground);
  j["voted_non_ground_as_ground"] = number(r.voted_non_ground_as_ground);
  j["classes"] = scoresJson(r.voted_leaves);
  j["pointwise"] = scoresJson(r.pointwise_leaves);
  j["meta"] = scoresJson(r.voted_meta);
  j["pointwise_meta"] = scoresJson(r.pointwise_meta);
  nlohmann::json roc = nlohmann::json::object();
  for (const auto& [name, c] : r.roc)
    roc[name] = {{"auc_mean", number(c.auc_mean)}, {"auc_stderr", number(c.auc_stderr)}, {"positives", c.positives}, {"negatives", c.negatives}};
  j["roc"] = roc;
  nlohmann::json timing = nlohmann::json::object();
  for (const auto& t : r.timing) timing[t.stage] = {{"mean", t.mean_ms}, {"max", t.max_ms}};
  j["timing_ms"] = timing;
  return j;
}

std::string pct(double v) {
  if (!std::isfinite(v)) return "    -";
  char buf[16];
  std::snprintf(buf, sizeof buf, "%5.1f", 100.0 * v);
  return buf;
}

void printScores(const ViewReport& pointwise, const ViewReport& voted, const std::string& title, std::ostream& out) {
  out << "\n" << title << "\n";
  out << "  class               support  point-wise P/R [%]   voted P/R [%]\n";
  for (std::size_t i = 0; i < voted.scores.size(); ++i) {
    const ClassScore& v = voted.scores[i];
    const ClassScore* p = pointwise.find(v.name);
    if (v.support == 0 && v.predicted == 0 && (!p || p->predicted == 0)) continue;
    char line[160];
    std::snprintf(line, sizeof line, "  %-18s %8.0f   %s / %s        %s / %s%s\n", v.name.c_str(), v.support,
                  pct(p ? p->precision : NAN).c_str(), pct(p ? p->recall : NAN).c_str(), pct(v.precision).c_str(),
                  pct(v.recall).c_str(), v.coarse ? "   (coarse ground truth)" : "");
    out << line;
  }
}

void printMatrix(const Eigen::MatrixXd& m, const ViewReport& view, const std::string& title, std::ostream& out) {
  out << "\n" << title << " (rows predicted, columns truth, %)\n" << std::string(16, ' ');
  for (const auto& c : view.truth_columns) out << std::setw(7) << c.substr(0, 6);
  out << "\n";
  for (Eigen::Index r = 0; r < m.rows(); ++r) {
    out << "  " << std::left << std::setw(14) << view.classes[static_cast<std::size_t>(r)].substr(0, 14) << std::right;
    for (Eigen::Index c = 0; c < m.cols(); ++c) out << std::setw(7) << pct(m(r, c));
    out << "\n";
  }
}

void printReport(const EvaluationReport& r, std::ostream& out) {
  out << "frames " << r.frames << ", scored points " << static_cast<std::size_t>(r.points) << "\n";
  out << "ground / non-ground misclassification: " << pct(r.ground_error) << " % point-wise, " << pct(r.voted_ground_error) << " % voted\n";
  out << "  voted: ground called non-ground " << pct(r.voted_ground_as_non_ground) << " %, non-ground called ground "
      << pct(r.voted_non_ground_as_ground) << " % (of all scored points)\n";
  printScores(r.pointwise_leaves, r.voted_leaves, "original classes (Table 6)", out);
  printScores(r.pointwise_meta, r.voted_meta, "meta classes (Table 7)", out);
  printMatrix(r.voted_leaves.byRows(), r.voted_leaves, "voted confusion, rows normalised = precision (Fig. 12 left)", out);
  printMatrix(r.voted_leaves.byColumns(), r.voted_leaves, "voted confusion, columns normalised = recall (Fig. 12 right)", out);
  out << "\nROC, five-fold threshold averaging (Table 5)\n  class               AUC mean   std. error   positives\n";
  for (const auto& [name, c] : r.roc) {
    char line[128];
    std::snprintf(line, sizeof line, "  %-18s  %8.4f   +- %.4f   %9zu\n", name.c_str(), c.auc_mean, c.auc_stderr, c.positives);
    out << line;
  }
  out << "\ntiming per frame (Table 8)\n  stage                 mean [ms]   max [ms]\n";
  for (const auto& t : r.timing) {
    char line[128];
    std::snprintf(line, sizeof line, "  %-20s %10.1f %10.1f\n", t.stage.c_str(), t.mean_ms, t.max_ms);
    out << line;
  }
}

void writePng(const std::filesystem::path& path, const cv::Mat& img) {
  if (!cv::imwrite(path.string(), img)) throw Error(ErrorKind::kIo, path.string(), "cannot write PNG");
}

void writeOutputs(const std::filesystem::path& dir, const EvaluationReport& r, const nlohmann::json& j, const ClassSet& classes) {
  std::filesystem::create_directories(dir);
  struct View {
    const char* name;
    const ViewReport* view;
  };
  for (const View& v : {View{"voted_classes", &r.voted_leaves}, View{"pointwise_classes", &r.pointwise_leaves},
                        View{"voted_meta", &r.voted_meta}, View{"pointwise_meta", &r.pointwise_meta}}) {
    writePng(dir / (std::string("confusion_") + v.name + "_precision.png"),
             plotConfusionMatrix(v.view->byRows(), v.view->classes, v.view->truth_columns, std::string(v.name) + ": rows normalised (precision)"));
    writePng(dir / (std::string("confusion_") + v.name + "_recall.png"),
             plotConfusionMatrix(v.view->byColumns(), v.view->classes, v.view->truth_columns, std::string(v.name) + ": columns normalised (recall)"));
  }
  writePng(dir / "roc.png", plotRocCurves(r.roc, classes, "ROC (five-fold threshold averaging)"));
  std::ofstream csv(dir / "roc.csv");
  csv << "class,threshold,fpr,tpr,tpr_stderr,auc_mean,auc_stderr\n";
  for (const auto& [name, c] : r.roc)
    for (std::size_t i = 0; i < c.fpr.size(); ++i)
      csv << name << ',' << c.thresholds[i] << ',' << c.fpr[i] << ',' << c.tpr[i] << ',' << c.tpr_stderr[i] << ',' << c.auc_mean << ','
          << c.auc_stderr << '\n';
  std::ofstream timing(dir / "timing.csv");
  timing << "stage,mean_ms,max_ms,frames\n";
  for (const auto& t : r.timing) timing << t.stage << ',' << t.mean_ms << ',' << t.max_ms << ',' << t.frames << '\n';
  std::ofstream(dir / "report.json") << j.dump(2) << '\n';
  if (!csv || !timing) throw Error(ErrorKind::kIo, dir.string(), "cannot write the CSV files");
}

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
  auto model = std::make_shared<const Model>(loadModel(model_path));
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
  for (auto& [source, frames] : sources) {
    cli::Progress progress("evaluating " + source->info().format, frames.size());
    for (std::size_t f : frames) {
      const Frame frame = source->frame(f);
      const bool labelled = !frame.point_labels.empty() || !frame.pixel_labels.empty();
      if (!labelled) {
        ++skipped;
      } else if (frame.hasScan()) {
        const ScoredFrame s = scoreScan(frame, labeller);
        evaluation.addFrame(s.truth, s.posterior, s.voted, s.timings);
      } else if (frame.hasImage()) {
        const ScoredFrame s = scoreImage(frame, *model, labeller.options(), pixels, seed + static_cast<std::uint32_t>(f));
        evaluation.addFrame(s.truth, s.posterior, s.voted, s.timings);
      } else {
        ++skipped;
      }
      progress.tick();
    }
    progress.finish();
  }
  const EvaluationReport report = evaluation.report();
  std::string described = paths.front();
  for (std::size_t i = 1; i < paths.size(); ++i) described += " + " + paths[i];
  nlohmann::json j = reportJson(report, described, model_path, skipped);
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
    printReport(report, std::cout);
  }
  if (auto out = p.maybe("--out")) writeOutputs(*out, report, j, model->classes());
  return 0;
}

const cli::Registrar kRegisterEval{{"eval", "Evaluate a model on labelled data (precision/recall, confusion, ROC, timing)", runEval}};

}  // namespace
}  // namespace semmap

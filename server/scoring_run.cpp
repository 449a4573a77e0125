#include "server/scoring_run.hpp"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <iomanip>
#include <opencv2/imgcodecs.hpp>

#include "pipeline/error.hpp"
#include "pipeline/frame_scoring.hpp"
#include "pipeline/plots.hpp"
#include "server/cli.hpp"

namespace semmap {
namespace {

nlohmann::json number(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }

nlohmann::json scoresJson(const ViewReport& view) {
  nlohmann::json j = nlohmann::json::object();
  for (const auto& s : view.scores)
    j[s.name] = {{"precision", number(s.precision)}, {"recall", number(s.recall)}, {"support", s.support}, {"predicted", s.predicted}};
  return j;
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
                  percent(p ? p->precision : NAN).c_str(), percent(p ? p->recall : NAN).c_str(), percent(v.precision).c_str(),
                  percent(v.recall).c_str(), v.coarse ? "   (coarse ground truth)" : "");
    out << line;
  }
}

void printMatrix(const Eigen::MatrixXd& m, const ViewReport& view, const std::string& title, std::ostream& out) {
  out << "\n" << title << " (rows predicted, columns truth, %)\n" << std::string(16, ' ');
  for (const auto& c : view.truth_columns) out << std::setw(7) << c.substr(0, 6);
  out << "\n";
  for (Eigen::Index r = 0; r < m.rows(); ++r) {
    out << "  " << std::left << std::setw(14) << view.classes[static_cast<std::size_t>(r)].substr(0, 14) << std::right;
    for (Eigen::Index c = 0; c < m.cols(); ++c) out << std::setw(7) << percent(m(r, c));
    out << "\n";
  }
}

}  // namespace

void writePng(const std::filesystem::path& path, const cv::Mat& img) {
  if (!cv::imwrite(path.string(), img)) throw Error(ErrorKind::kIo, path.string(), "cannot write PNG");
}

void writeJson(const std::filesystem::path& path, const nlohmann::json& j) {
  std::ofstream f(path);
  f << j.dump(2) << "\n";
  if (!f) throw Error(ErrorKind::kIo, path.string(), "cannot write");
}

Model loadModelFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(ErrorKind::kNotFound, path, "cannot open model file");
  return Model::read(in, path);
}

std::size_t scoreFrames(const FrameSource& source, const std::vector<std::size_t>& frames, const Model& model,
                        const Labeller& labeller, const PixelSampleOptions& pixels, std::uint32_t seed, Evaluation& evaluation,
                        Evaluation* also) {
  std::size_t skipped = 0;
  cli::Progress progress("evaluating " + source.info().format, frames.size());
  for (std::size_t f : frames) {
    const Frame frame = source.frame(f);
    const bool labelled = !frame.point_labels.empty() || !frame.pixel_labels.empty();
    if (!labelled) {
      ++skipped;
    } else if (frame.hasScan()) {
      const ScoredFrame s = scoreScan(frame, labeller);
      evaluation.addFrame(s.truth, s.posterior, s.voted, s.timings);
      if (also) also->addFrame(s.truth, s.posterior, s.voted, s.timings);
    } else if (frame.hasImage()) {
      const ScoredFrame s = scoreImage(frame, model, labeller.options(), pixels, seed + static_cast<std::uint32_t>(f));
      evaluation.addFrame(s.truth, s.posterior, s.voted, s.timings);
      if (also) also->addFrame(s.truth, s.posterior, s.voted, s.timings);
    } else {
      ++skipped;
    }
    progress.tick();
  }
  progress.finish();
  return skipped;
}

double intersectionOverUnion(const ClassScore& s) {
  if (!(s.support > 0)) return std::numeric_limits<double>::quiet_NaN();
  const double tp = std::isfinite(s.recall) ? s.recall * s.support : 0.0;
  return tp / (s.support + s.predicted - tp);
}

MeanIoU meanIoU(const ViewReport& view) {
  MeanIoU m;
  for (const ClassScore& s : view.scores) {
    if (!(s.support > 0)) continue;
    m.classes.emplace_back(s.name, intersectionOverUnion(s));
    m.mean += m.classes.back().second;
  }
  if (!m.classes.empty()) m.mean /= static_cast<double>(m.classes.size());
  return m;
}

nlohmann::json evaluationJson(const EvaluationReport& r, const std::string& source, const std::string& model_path,
                              std::size_t skipped) {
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
  const MeanIoU iou = meanIoU(r.voted_leaves);
  nlohmann::json per_class = nlohmann::json::object();
  for (const auto& [name, v] : iou.classes) per_class[name] = number(v);
  j["iou"] = {{"mean", iou.classes.empty() ? nlohmann::json(nullptr) : nlohmann::json(iou.mean)}, {"classes", per_class}};
  nlohmann::json roc = nlohmann::json::object();
  for (const auto& [name, c] : r.roc)
    roc[name] = {{"auc_mean", number(c.auc_mean)}, {"auc_stderr", number(c.auc_stderr)}, {"positives", c.positives}, {"negatives", c.negatives}};
  j["roc"] = roc;
  nlohmann::json timing = nlohmann::json::object();
  for (const auto& t : r.timing) timing[t.stage] = {{"mean", t.mean_ms}, {"max", t.max_ms}};
  j["timing_ms"] = timing;
  return j;
}

std::string percent(double v) {
  if (!std::isfinite(v)) return "    -";
  char buf[16];
  std::snprintf(buf, sizeof buf, "%5.1f", 100.0 * v);
  return buf;
}

void printEvaluation(const EvaluationReport& r, std::ostream& out) {
  out << "frames " << r.frames << ", scored points " << static_cast<std::size_t>(r.points) << "\n";
  out << "ground / non-ground misclassification: " << percent(r.ground_error) << " % point-wise, " << percent(r.voted_ground_error) << " % voted\n";
  out << "  voted: ground called non-ground " << percent(r.voted_ground_as_non_ground) << " %, non-ground called ground "
      << percent(r.voted_non_ground_as_ground) << " % (of all scored points)\n";
  const MeanIoU iou = meanIoU(r.voted_leaves);
  if (!iou.classes.empty()) {
    out << "voted IoU over the " << iou.classes.size() << " labelled classes: mean " << percent(iou.mean) << " % (";
    for (std::size_t i = 0; i < iou.classes.size(); ++i)
      out << (i ? ", " : "") << iou.classes[i].first << " " << percent(iou.classes[i].second);
    out << ")\n";
  }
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

void writeEvaluationFiles(const std::filesystem::path& dir, const EvaluationReport& r, const nlohmann::json& j,
                          const ClassSet& classes) {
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
  writeJson(dir / "report.json", j);
  if (!csv || !timing) throw Error(ErrorKind::kIo, dir.string(), "cannot write the CSV files");
}


}  // namespace semmap

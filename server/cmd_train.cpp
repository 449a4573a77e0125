// `semmap train --data PATH [--data PATH ...] --out M.smm`: trains a model (paper Sec. 6-7)
// from labelled frames of any source openSource() reads. docs/training.md explains the design.
#include <chrono>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <cmath>
#include <iomanip>
#include <iostream>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "pipeline/error.hpp"
#include "pipeline/training.hpp"
#include "server/cli.hpp"
#include "server/training_run.hpp"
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
      .option("--pooling-data", "PATH[@A:B,...]", "held-out frames with scan, image and labels (not training frames) on which the appearance experts' weight in the product of experts is chosen per branch (docs/training.md); repeatable; without it the weight is 1");
  addTrainingFlags(p);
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
      if (selectionsOverlap(DataSelection::parse(held_out), DataSelection::parse(trained_on)))
        std::cerr << "warning: --pooling-data " << held_out << " overlaps the training data " << trained_on
                  << ": an expert is sure of its own training rows, so the weight chosen there favours it\n";
  const std::string out_path = p.get("--out");
  TrainingRun run = trainingRunFromFlags(p);
  run.data = data;
  run.supplements = supplements;
  run.pooling = pooling;
  std::string command = "semmap train";
  for (const auto& a : raw_args) command += " " + a;
  run.options.provenance = ModelProvenance{utcNow(), command, "", kVersion};

  TrainingReport report;
  const auto start = std::chrono::steady_clock::now();
  const Model model = runTraining(run, std::cerr, &report);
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
            << seconds << " s (reading the data and training)\n";
  return 0;
}

const cli::Registrar kRegisterTrain{{"train", "Train a model from labelled data (SVM bank + Platt, Bayes ground split)", runTrain}};

}  // namespace
}  // namespace semmap

#pragma once
// Scoring labelled frames as `semmap eval` does, shared with `semmap eval-places`: the frame loop,
// the report's JSON (docs/eval.md), its text tables and its files (PNGs, CSVs, report.json).
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <ostream>
#include <string>
#include <vector>

#include "drivers/source.hpp"
#include "pipeline/labeller.hpp"
#include "pipeline/metrics.hpp"
#include "pipeline/model.hpp"
#include "pipeline/training.hpp"

namespace semmap {

/// Reads a model file; Error kNotFound / kCorrupt naming it.
Model loadModelFile(const std::string& path);

/// Scores `frames` of `source` into `evaluation`: scans through `labeller` (built on `model`),
/// labelled images without scans on the pixels `pixels` samples (seeded per frame). Returns how
/// many frames had no labels (skipped). `also`, when given, gets every frame too. Progress on stderr.
std::size_t scoreFrames(const FrameSource& source, const std::vector<std::size_t>& frames, const Model& model,
                        const Labeller& labeller, const PixelSampleOptions& pixels, std::uint32_t seed, Evaluation& evaluation,
                        Evaluation* also = nullptr);

/// Intersection over union of one class of a view: TP / (support + predicted − TP), TP =
/// recall · support (a coarse truth node counts every class it covers); NaN without support.
double intersectionOverUnion(const ClassScore& score);

/// Mean IoU over the truth classes of `view` that have support (the classes the data labels):
/// the mean, and the classes it averaged.
struct MeanIoU {
  double mean = 0.0;
  std::vector<std::pair<std::string, double>> classes;
};
MeanIoU meanIoU(const ViewReport& view);

/// The report as docs/eval.md documents it (source, model, frames, points, ground errors,
/// classes, pointwise, meta, pointwise_meta, iou, roc, timing_ms).
nlohmann::json evaluationJson(const EvaluationReport& r, const std::string& source, const std::string& model_path,
                              std::size_t skipped);

/// The text tables of `semmap eval`.
void printEvaluation(const EvaluationReport& r, std::ostream& out);

/// Confusion PNGs, roc.png / roc.csv, timing.csv and report.json (= `j`) in `dir`.
void writeEvaluationFiles(const std::filesystem::path& dir, const EvaluationReport& r, const nlohmann::json& j,
                          const ClassSet& classes);

/// `img` as a PNG / `j` as indented JSON at `path`; Error kIo naming it when it cannot be written.
void writePng(const std::filesystem::path& path, const cv::Mat& img);
void writeJson(const std::filesystem::path& path, const nlohmann::json& j);

/// "  12.3" for a fraction 0.123; "    -" for NaN.
std::string percent(double fraction);

}  // namespace semmap

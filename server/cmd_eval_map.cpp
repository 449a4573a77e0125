// `semmap eval-map PRED.db TRUTH.db --path SOURCE`: how far a planner can trust a labelled map.
// `nearest CLASS` is asked of the predicted map from points near the driven path (the source's
// poses) and each answer checked against a map of the same frames fused from ground truth
// (`semmap ingest --truth`); every predicted voxel's confidence is checked the same way (a
// reliability diagram). docs/map.md ("Answers a planner can use") documents the output.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <vector>

#include "drivers/source.hpp"
#include "drivers/source_flags.hpp"
#include "mapstore/fusion.hpp"
#include "mapstore/semantic_map.hpp"
#include "pipeline/error.hpp"
#include "pipeline/plots.hpp"
#include "server/cli.hpp"
#include "server/scoring_run.hpp"

namespace semmap {
namespace {

double quantile(std::vector<double> v, double q) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  const double at = q * static_cast<double>(v.size() - 1);
  const std::size_t i = static_cast<std::size_t>(at);
  const double f = at - static_cast<double>(i);
  return i + 1 < v.size() ? v[i] * (1 - f) + v[i + 1] * f : v[i];
}

nlohmann::json number(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }

struct ClassAnswers {
  std::string name;
  std::size_t asked = 0, answered = 0, right = 0, unverifiable = 0, truth_answered = 0;
  std::vector<double> distance_errors_m;  // |d_pred − d_truth| where both maps answered
  std::map<std::string, std::size_t> wrong_as;  // truth class of wrong answers
  double share_right() const { return answered ? static_cast<double>(right) / static_cast<double>(answered) : NAN; }
};

int runEvalMap(const std::vector<std::string>& args) {
  cli::ArgParser p("semmap eval-map",
                   "Score a labelled map against a ground-truth map of the same frames: nearest-class answers from points near the "
                   "driven path, and how well voxel confidences are calibrated.");
  p.positional("PRED", "map fused from a model's labels (semmap ingest --model)")
      .positional("TRUTH", "map of the same frames fused from the ground truth (semmap ingest --truth), same origin and resolution")
      .option("--path", "SOURCE", "the dataset both maps were fused from: its poses are the driven path (same source flags as the ingest)")
      .option("--classes", "C,C,...", "classes asked for", std::string("pavement,tarmac,grass,vehicle,foliage"))
      .option("--queries-per-frame", "N", "query points drawn around each pose of the path", std::string("4"))
      .option("--radius-m", "R", "query points lie within R of the pose, horizontally [m]", std::string("10"))
      .option("--max-distance-m", "D", "nearest: search radius [m]", std::string("50"))
      .option("--min-confidence", "P", "nearest: minimum fused confidence (as the API's min_confidence)", std::string("0"))
      .option("--min-patch", "M2", "nearest: minimum patch [m²] (as the API's min_patch_m2)", [] {
        char buf[32];
        std::snprintf(buf, sizeof buf, "%g", kDefaultMinPatchM2);
        return std::string(buf);
      }())
      .option("--seed", "S", "seed of the query points", std::string("1"))
      .flag("--json", "print one JSON object instead of tables")
      .option("--out", "DIR", "also write answers.png (share right per class), reliability.png and report.json here");
  addSourceFlags(p);
  p.epilog("Example (sequence 00, held out of the shipped model's training):\n"
           "  semmap ingest ../shared/data/semantic-kitti/sequences/00 --model models/default.smm --map pred.db --oxts OXTS --calib CAL\n"
           "  semmap ingest ../shared/data/semantic-kitti/sequences/00 --truth --map truth.db --oxts OXTS --calib CAL\n"
           "  semmap eval-map pred.db truth.db --path ../shared/data/semantic-kitti/sequences/00 --oxts OXTS --calib CAL --out out/map\n"
           "An answer is right when the truth map's voxel at it is of the class asked for; 'unverifiable' when the\n"
           "truth map has no labelled voxel there.");
  if (!p.parse(args)) return 0;
  if (!p.maybe("--path")) throw cli::UsageError("--path SOURCE is required: its poses are the driven path");
  const long long per_frame = p.getInt("--queries-per-frame");
  if (per_frame < 1 || per_frame > 1000) throw cli::UsageError("--queries-per-frame must be in [1, 1000]");
  const double radius_m = p.getDouble("--radius-m");
  if (!(radius_m >= 0 && radius_m <= 1000)) throw cli::UsageError("--radius-m must be in [0, 1000]");

  const auto pred = cli::openExistingMap(p.get("PRED"));
  const auto truth = cli::openExistingMap(p.get("TRUTH"));
  const MapInfo pi = pred->info(), ti = truth->info();
  if (std::abs(pi.resolution_m - ti.resolution_m) > 1e-9 || std::abs(pi.origin.lat_deg - ti.origin.lat_deg) > 1e-9 ||
      std::abs(pi.origin.lon_deg - ti.origin.lon_deg) > 1e-9 || std::abs(pi.origin.alt_m - ti.origin.alt_m) > 1e-6)
    throw cli::UsageError("PRED and TRUTH differ in origin or resolution: fuse both from the same source with the same flags");
  const ClassSet& classes = pred->classes();

  NearestQuery base;
  base.max_distance_m = p.getDouble("--max-distance-m");
  base.min_confidence = p.getDouble("--min-confidence");
  base.min_patch_m2 = p.getDouble("--min-patch");
  std::vector<ClassAnswers> answers;
  std::vector<ClassId> asked_classes;
  for (const std::string& name : cli::splitCommaList(p.get("--classes"))) {
    const auto c = classes.find(name);
    if (!c) throw cli::UsageError("--classes: unknown class '" + name + "' (valid: " + classes.namesList() + ")");
    asked_classes.push_back(*c);
    ClassAnswers a;
    a.name = name;
    answers.push_back(std::move(a));
  }
  if (answers.empty()) throw cli::UsageError("--classes names no class");

  // Query points: around every pose of the path, at the sensor's height.
  const auto source = openSource(p.get("--path"), sourceOptionsFromFlags(p));
  std::mt19937_64 rng(static_cast<std::uint64_t>(p.getInt("--seed")));
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::vector<Eigen::Vector3d> queries;
  for (std::size_t i = 0; i < source->size(); ++i) {
    const auto pose = source->pose(i);
    if (!pose) continue;
    const Eigen::Vector3d at = pose->T_world_lidar.translation();
    for (long long k = 0; k < per_frame; ++k) {
      const double r = radius_m * std::sqrt(unit(rng)), a = 2.0 * M_PI * unit(rng);
      queries.push_back(at + Eigen::Vector3d(r * std::cos(a), r * std::sin(a), 0.0));
    }
  }
  if (queries.empty()) throw cli::UsageError(p.get("--path") + " has no poses: it cannot give the driven path");

  cli::Progress progress("asking nearest", queries.size() * answers.size());
  for (std::size_t c = 0; c < answers.size(); ++c) {
    ClassAnswers& a = answers[c];
    NearestQuery q = base;
    q.cls = asked_classes[c];
    NearestQuery tq = q;  // the truth map's own answer, for the distance: every voxel counts there
    tq.min_confidence = 0;
    tq.min_patch_m2 = 0;
    for (const Eigen::Vector3d& at : queries) {
      ++a.asked;
      q.at_enu = tq.at_enu = at;
      const auto hits = pred->nearest(q);
      const auto truth_hits = truth->nearest(tq);
      if (!truth_hits.empty()) ++a.truth_answered;
      if (!hits.empty()) {
        ++a.answered;
        const auto there = truth->voxelAt(hits[0].enu);
        if (!there) ++a.unverifiable;
        else if (classes.covers(q.cls, there->cls)) ++a.right;
        else ++a.wrong_as[classes.info(there->cls).name];
        if (!truth_hits.empty()) a.distance_errors_m.push_back(std::abs(hits[0].distance_m - truth_hits[0].distance_m));
      }
      progress.tick();
    }
  }
  progress.finish();

  // Reliability: every predicted voxel with a truth voxel at the same place.
  constexpr int kBins = 10;
  std::vector<std::size_t> bin_count(kBins, 0), bin_right(kBins, 0);
  std::size_t voxels = 0, voxels_without_truth = 0;
  // By observations (1 .. kMaxObs, the last bucket holding more): voxels, right, summed share.
  constexpr int kMaxObs = 10;
  std::vector<double> obs_voxels(kMaxObs + 1, 0), obs_right(kMaxObs + 1, 0), obs_share(kMaxObs + 1, 0);
  pred->forEachVoxel(Eigen::AlignedBox3d(), [&](const MapVoxel& v) {
    ++voxels;
    const auto there = truth->voxelAt(v.enu);
    if (!there) {
      ++voxels_without_truth;
      return;
    }
    const ClassId cls = specificClass(v.belief, classes);
    const double confidence = fusedConfidence(v.belief, classes, cls);
    const int b = std::clamp(static_cast<int>(confidence * kBins), 0, kBins - 1);
    ++bin_count[static_cast<std::size_t>(b)];
    const bool right = classes.covers(there->cls, cls);
    if (right) ++bin_right[static_cast<std::size_t>(b)];
    const auto o = static_cast<std::size_t>(std::clamp<int>(v.belief.observations, 1, kMaxObs));
    obs_voxels[o] += 1;
    obs_right[o] += right ? 1 : 0;
    obs_share[o] += coveredProbability(v.belief, classes, cls);
  });
  std::vector<ReliabilityBin> bins(kBins);
  std::size_t above_count = 0, above_right = 0;
  for (int b = kBins - 1; b >= 0; --b) {
    ReliabilityBin& bin = bins[static_cast<std::size_t>(b)];
    bin.lo = static_cast<double>(b) / kBins;
    bin.hi = static_cast<double>(b + 1) / kBins;
    bin.count = bin_count[static_cast<std::size_t>(b)];
    bin.right = bin.count ? static_cast<double>(bin_right[static_cast<std::size_t>(b)]) / static_cast<double>(bin.count) : NAN;
    above_count += bin.count;
    above_right += bin_right[static_cast<std::size_t>(b)];
    bin.right_at_or_above = above_count ? static_cast<double>(above_right) / static_cast<double>(above_count) : NAN;
  }
  // Calibration error: the count-weighted mean |share right − bin centre| (expected calibration error).
  double ece = 0.0;
  std::size_t scored = 0;
  for (const auto& bin : bins) {
    if (!bin.count) continue;
    ece += static_cast<double>(bin.count) * std::abs(bin.right - 0.5 * (bin.lo + bin.hi));
    scored += bin.count;
  }
  ece = scored ? ece / static_cast<double>(scored) : NAN;

  nlohmann::json j;
  j["pred"] = p.get("PRED");
  j["truth"] = p.get("TRUTH");
  j["path"] = p.get("--path");
  j["queries"] = queries.size();
  j["nearest"] = {{"max_distance_m", base.max_distance_m}, {"min_confidence", base.min_confidence}, {"min_patch_m2", base.min_patch_m2}};
  nlohmann::json per_class = nlohmann::json::object();
  for (const ClassAnswers& a : answers) {
    nlohmann::json wrong = nlohmann::json::object();
    for (const auto& [name, n] : a.wrong_as) wrong[name] = n;
    per_class[a.name] = {{"asked", a.asked},
                         {"answered", a.answered},
                         {"right", a.right},
                         {"share_right", number(a.share_right())},
                         {"unverifiable", a.unverifiable},
                         {"wrong_as", wrong},
                         {"truth_answered", a.truth_answered},
                         {"distance_error_m", {{"median", number(quantile(a.distance_errors_m, 0.5))},
                                               {"p90", number(quantile(a.distance_errors_m, 0.9))},
                                               {"compared", a.distance_errors_m.size()}}}};
  }
  j["classes"] = per_class;
  nlohmann::json reliability = nlohmann::json::array();
  for (const auto& bin : bins)
    reliability.push_back({{"lo", bin.lo}, {"hi", bin.hi}, {"voxels", bin.count}, {"share_right", number(bin.right)},
                           {"share_right_at_or_above", number(bin.right_at_or_above)}});
  nlohmann::json by_observations = nlohmann::json::array();
  for (int o = 1; o <= kMaxObs; ++o) {
    const auto i = static_cast<std::size_t>(o);
    if (obs_voxels[i] == 0) continue;
    by_observations.push_back({{"observations", o == kMaxObs ? std::to_string(kMaxObs) + "+" : std::to_string(o)},
                               {"voxels", obs_voxels[i]},
                               {"share_right", obs_right[i] / obs_voxels[i]},
                               {"mean_fused_share", obs_share[i] / obs_voxels[i]}});
  }
  j["reliability"] = {{"bins", reliability},
                      {"by_observations", by_observations},
                      {"voxels", voxels},
                      {"voxels_without_truth", voxels_without_truth},
                      {"expected_calibration_error", number(ece)}};

  if (p.has("--json")) {
    std::cout << j.dump(2) << "\n";
  } else {
    std::cout << "nearest from " << queries.size() << " points near the path of " << p.get("--path") << " (max " << base.max_distance_m
              << " m, min confidence " << base.min_confidence << ", min patch " << base.min_patch_m2 << " m²)\n"
              << "  class        answered   right [%]   unverifiable   |d - d_truth| median / p90 [m]   most often wrong as\n";
    for (const ClassAnswers& a : answers) {
      std::string wrong;
      std::size_t most = 0;
      for (const auto& [name, n] : a.wrong_as)
        if (n > most) most = n, wrong = name + " (" + std::to_string(n) + ")";
      char line[200];
      std::snprintf(line, sizeof line, "  %-12s %4zu/%-4zu   %6.1f      %6zu          %6.2f / %6.2f              %s\n", a.name.c_str(),
                    a.answered, a.asked, 100.0 * a.share_right(), a.unverifiable, quantile(a.distance_errors_m, 0.5),
                    quantile(a.distance_errors_m, 0.9), wrong.c_str());
      std::cout << line;
    }
    std::cout << "\nvoxel confidence against the truth map (" << voxels - voxels_without_truth << " of " << voxels
              << " voxels have a truth voxel; expected calibration error " << std::setprecision(3) << ece << ")\n"
              << "  confidence    voxels   right [%]   right at >= lo [%]\n";
    for (const auto& bin : bins) {
      char line[120];
      std::snprintf(line, sizeof line, "  [%.1f, %.1f)  %8zu    %6.1f      %6.1f\n", bin.lo, bin.hi, bin.count, 100.0 * bin.right,
                    100.0 * bin.right_at_or_above);
      std::cout << line;
    }
  }
  if (const auto out = p.maybe("--out")) {
    const std::filesystem::path dir(*out);
    std::filesystem::create_directories(dir);
    std::vector<std::pair<std::string, double>> bars;
    for (const ClassAnswers& a : answers) bars.emplace_back(a.name, a.share_right());
    const cv::Mat answers_png = plotBars(bars, {}, classes, "nearest CLASS: share of answers truly of the class", "share right");
    const cv::Mat reliability_png = plotReliability(bins, "voxel confidence against the truth map");
    writePng(dir / "answers.png", answers_png);
    writePng(dir / "reliability.png", reliability_png);
    writeJson(dir / "report.json", j);
  }
  return 0;
}

const cli::Registrar kRegisterEvalMap{
    {"eval-map", "Score a labelled map against a ground-truth map: nearest-class answers near the path, confidence calibration", runEvalMap}};

}  // namespace
}  // namespace semmap

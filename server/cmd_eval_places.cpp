// `semmap eval-places --data PATH ... [--out DIR]`: leave-one-place-out evaluation. For every
// place (a --data argument, or each sequence of a SemanticKITTI root), a model is trained as
// `semmap train` trains one on every other place (plus --also-train data and supplements) and
// scored on the place left out; the report pools the places and names the worst one per class.
// Nothing is chosen on the place being scored. docs/eval.md documents the output and the JSON.
#include <algorithm>
#include <cctype>
#include <limits>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "drivers/source.hpp"
#include "pipeline/error.hpp"
#include "pipeline/labeller.hpp"
#include "pipeline/labeller_options.hpp"
#include "pipeline/metrics.hpp"
#include "pipeline/plots.hpp"
#include "pipeline/training.hpp"
#include "server/cli.hpp"
#include "server/scoring_run.hpp"
#include "server/training_run.hpp"

namespace semmap {
namespace {

/// One place: the frames of one data argument that were recorded there.
struct Place {
  std::string name;      // the sequence name, or the argument itself
  std::string argument;  // the --data argument it comes from
  DataSelection selection;  // its frames
};

/// Half-open ranges covering the ascending positions `frames`.
std::vector<std::pair<std::size_t, std::size_t>> toRanges(const std::vector<std::size_t>& frames) {
  std::vector<std::pair<std::size_t, std::size_t>> ranges;
  for (std::size_t f : frames) {
    if (!ranges.empty() && ranges.back().second == f) ++ranges.back().second;
    else ranges.emplace_back(f, f + 1);
  }
  return ranges;
}

/// The places of every --data argument: the argument itself, or one per place of a source that
/// spans several (SourceInfo::places). A place must hold at least one selected frame.
std::vector<Place> findPlaces(const std::vector<std::string>& data, const OpenOptions& open_options) {
  std::vector<Place> places;
  for (const auto& argument : data) {
    const DataSelection selection = DataSelection::parse(argument);
    const auto source = openSource(selection.path, open_options);
    const std::vector<std::size_t> frames = selection.frames(source->size());
    if (frames.empty()) throw cli::UsageError("--data " + argument + " selects no frame");
    if (source->info().places.size() <= 1) {
      places.push_back({argument, argument, selection});
      continue;
    }
    for (const std::string& name : source->info().places) {
      std::vector<std::size_t> here;
      for (std::size_t f : frames)
        if (source->place(f) == name) here.push_back(f);
      if (here.empty()) continue;
      places.push_back({name, argument, DataSelection{selection.path, toRanges(here)}});
    }
  }
  for (std::size_t i = 0; i < places.size(); ++i)
    for (std::size_t j = i + 1; j < places.size(); ++j)
      if (places[i].name == places[j].name)
        places[j].name += " (" + places[j].argument + ")";  // two roots with the same sequence names
  if (places.size() < 2) throw cli::UsageError("leave-one-place-out needs at least two places (got " + std::to_string(places.size()) + ")");
  return places;
}

/// The training data of the fold that leaves `out` out: every other place, as data arguments.
std::vector<std::string> trainingArguments(const std::vector<Place>& places, std::size_t out) {
  std::vector<std::string> arguments;
  for (std::size_t i = 0; i < places.size(); ++i)
    if (i != out) arguments.push_back(toArgument(places[i].selection));
  return arguments;
}

struct Worst {
  std::string place;
  double value = std::numeric_limits<double>::quiet_NaN();
};

/// The lowest precision and recall of class `name` in `view` over the places, among places where
/// the class has at least `min_points` predicted (precision) or true (recall) points.
std::pair<Worst, Worst> worstPlaces(const std::vector<EvaluationReport>& reports, const std::vector<Place>& places,
                                    ViewReport EvaluationReport::*view, const std::string& name, double min_points) {
  Worst precision, recall;
  for (std::size_t i = 0; i < reports.size(); ++i) {
    const ClassScore* s = (reports[i].*view).find(name);
    if (!s) continue;
    if (s->predicted >= min_points && std::isfinite(s->precision) && !(s->precision >= precision.value))
      precision = {places[i].name, s->precision};
    if (s->support >= min_points && std::isfinite(s->recall) && !(s->recall >= recall.value)) recall = {places[i].name, s->recall};
  }
  return {precision, recall};
}

nlohmann::json worstJson(const Worst& w) {
  if (w.place.empty()) return nullptr;
  return {{"place", w.place}, {"value", w.value}};
}

void printView(const EvaluationReport& pooled, const std::vector<EvaluationReport>& reports, const std::vector<Place>& places,
               ViewReport EvaluationReport::*view, double min_points, const std::string& title, std::ostream& out) {
  out << "\n" << title << "\n  class               support   voted P / R [%]    worst P [%] (place)    worst R [%] (place)\n";
  for (const ClassScore& s : (pooled.*view).scores) {
    if (s.support == 0 && s.predicted == 0) continue;
    const auto [wp, wr] = worstPlaces(reports, places, view, s.name, min_points);
    char line[200];
    std::snprintf(line, sizeof line, "  %-18s %8.0f    %s / %s      %s %-10s     %s %-10s%s\n", s.name.c_str(), s.support,
                  percent(s.precision).c_str(), percent(s.recall).c_str(), percent(wp.value).c_str(),
                  wp.place.empty() ? "" : ("(" + wp.place + ")").c_str(), percent(wr.value).c_str(),
                  wr.place.empty() ? "" : ("(" + wr.place + ")").c_str(), s.coarse ? "  coarse truth" : "");
    out << line;
  }
}

nlohmann::json viewJson(const EvaluationReport& pooled, const std::vector<EvaluationReport>& reports, const std::vector<Place>& places,
                        ViewReport EvaluationReport::*view, double min_points) {
  nlohmann::json j = nlohmann::json::object();
  for (const ClassScore& s : (pooled.*view).scores) {
    const auto [wp, wr] = worstPlaces(reports, places, view, s.name, min_points);
    j[s.name] = {{"worst_precision", worstJson(wp)}, {"worst_recall", worstJson(wr)}};
  }
  return j;
}

std::vector<PlaceScores> placeScores(const EvaluationReport& pooled, const std::vector<EvaluationReport>& reports,
                                     ViewReport EvaluationReport::*view, double min_points) {
  std::vector<PlaceScores> rows;
  for (const ClassScore& s : (pooled.*view).scores) {
    if (s.support < min_points) continue;
    PlaceScores row{s.name, s.precision, s.recall, {}, {}};
    for (const EvaluationReport& r : reports) {
      const ClassScore* p = (r.*view).find(s.name);
      row.precision.push_back(p && p->predicted >= min_points ? p->precision : NAN);
      row.recall.push_back(p && p->support >= min_points ? p->recall : NAN);
    }
    rows.push_back(std::move(row));
  }
  return rows;
}

int runEvalPlaces(const std::vector<std::string>& raw_args) {
  std::vector<std::string> args = raw_args;
  const std::vector<std::string> data = cli::takeRepeated(args, "--data");
  const std::vector<std::string> also_train = cli::takeRepeated(args, "--also-train");
  const std::vector<std::string> supplements = cli::takeRepeated(args, "--supplement");
  const std::vector<std::string> pooling = cli::takeRepeated(args, "--pooling-data");
  cli::ArgParser p("semmap eval-places",
                   "Leave-one-place-out: train on all places but one, score the one left out, for every place; pooled and worst-place P/R.");
  p.option("--data", "PATH[@A:B,...]", "labelled data whose places are scored: each argument is a place, a SemanticKITTI root one place per sequence (--sequences selects); repeatable")
      .option("--also-train", "PATH[@A:B,...]", "labelled data every fold trains on and none scores (e.g. CamVid, KITTI object); repeatable")
      .option("--supplement", "PATH[@A:B,...]", "as semmap train --supplement, in every fold; repeatable")
      .option("--pooling-data", "PATH[@A:B,...]", "as semmap train --pooling-data, in every fold (must not be a place); repeatable")
      .option("--folds", "PLACE[,PLACE...]", "score only these places (every other place still trains each fold); default: every place")
      .option("--min-support", "N", "a place's precision / recall of a class counts towards the worst place with at least N points predicted / labelled", std::string("500"))
      .option("--per-segment", "N", "as semmap eval: classify at most N points per image segment, the vote labels the rest (0 = every point)", std::string("0"))
      .flag("--json", "print one JSON object instead of tables (docs/eval.md)")
      .option("--out", "DIR", "also write places_meta.png and places_classes.png (per class: pooled bars, a dot per place), pooled/ (the eval files of the pooled report), report.json and training.log")
      .option("--save-models", "DIR", "also write each fold's model as DIR/PLACE.smm");
  addTrainingFlags(p);
  p.epilog("Example (SemanticKITTI's nine sequences with their images, the partial kinds as extra training data):\n"
           "  semmap eval-places --data ../shared/data/semantic-kitti --also-train ../shared/data/camvid \\\n"
           "      --also-train ../shared/data/kitti-object --feature-set extgeom-hog-remission --out out/places\n"
           "Each fold trains exactly as semmap train does (the vote's segmentation chosen on its training frames,\n"
           "the appearance weight on --pooling-data), so the figures are those of a model that never saw the place.");
  if (!p.parse(args)) return 0;
  if (data.empty()) throw cli::UsageError("at least one --data PATH is required (see 'semmap eval-places --help')");
  const long long min_support = p.getInt("--min-support");
  if (min_support < 1) throw cli::UsageError("--min-support must be >= 1");
  const long long per_segment_flag = p.getInt("--per-segment");
  if (per_segment_flag < 0 || per_segment_flag > 1'000'000) throw cli::UsageError("--per-segment must be in [0, 1000000]");
  const int per_segment = static_cast<int>(per_segment_flag);
  TrainingRun run = trainingRunFromFlags(p);
  run.supplements = supplements;
  run.pooling = pooling;
  const std::vector<Place> places = findPlaces(data, run.open_options);
  std::vector<std::size_t> folds;  // places scored, in place order
  if (const auto chosen = p.maybe("--folds")) {
    const std::vector<std::string> names = cli::splitCommaList(*chosen);
    for (std::size_t i = 0; i < places.size(); ++i)
      if (std::find(names.begin(), names.end(), places[i].name) != names.end()) folds.push_back(i);
    for (const std::string& name : names)
      if (std::none_of(places.begin(), places.end(), [&](const Place& pl) { return pl.name == name; }))
        throw cli::UsageError("--folds: no place '" + name + "'");
  } else {
    for (std::size_t i = 0; i < places.size(); ++i) folds.push_back(i);
  }
  for (const auto& held_out : pooling)
    for (const Place& place : places)
      if (selectionsOverlap(DataSelection::parse(held_out), place.selection))
        throw cli::UsageError("--pooling-data " + held_out + " overlaps place " + place.name + ": the weight would be chosen on a scored place");
  for (const auto* every_fold : {&also_train, &supplements})
    for (const auto& argument : *every_fold)
      for (const Place& place : places)
        if (selectionsOverlap(DataSelection::parse(argument), place.selection))
          throw cli::UsageError(argument + " overlaps place " + place.name + ": every fold trains on it, so the place would be scored by a model that saw it");
  const auto out_dir = p.maybe("--out");
  const auto models_dir = p.maybe("--save-models");
  if (out_dir) std::filesystem::create_directories(*out_dir);
  if (models_dir) std::filesystem::create_directories(*models_dir);

  std::cerr << places.size() << " places:";
  for (const Place& place : places) std::cerr << " " << place.name;
  std::cerr << "\n";
  PixelSampleOptions pixels;
  pixels.boundary_margin_px = 0;  // score every labelled pixel on the grid, as semmap eval does
  pixels.max_per_label = 1 << 30;
  const std::uint32_t seed = run.options.seed;
  Evaluation pooled_evaluation(ClassSet::defaultSet());
  std::vector<EvaluationReport> reports;
  std::vector<std::size_t> frames_skipped;
  std::vector<nlohmann::json> vote_choices;
  TrainingDataCache cache;
  std::ostringstream training_log;  // every fold's training log, kept out of the report
  std::vector<Place> scored;  // the places of `folds`, as reports[] holds them
  for (std::size_t fold_number = 0; fold_number < folds.size(); ++fold_number) {
    const std::size_t i = folds[fold_number];
    const Place& place = places[i];
    scored.push_back(place);
    std::cerr << "fold " << fold_number + 1 << " / " << folds.size() << ": training without " << place.name << "\n";
    TrainingRun fold = run;
    fold.data = trainingArguments(places, i);
    fold.data.insert(fold.data.end(), also_train.begin(), also_train.end());
    fold.options.provenance = ModelProvenance{"", "semmap eval-places: the fold without " + place.name, "", ""};
    training_log << "== fold without " << place.name << "\n";
    auto model = std::make_shared<const Model>(runTraining(fold, training_log, nullptr, &cache));
    if (models_dir) {
      std::string file = place.name;
      std::replace_if(file.begin(), file.end(), [](char c) { return !std::isalnum(static_cast<unsigned char>(c)) && c != '-' && c != '_'; }, '_');
      std::ofstream f(std::filesystem::path(*models_dir) / (file + ".smm"), std::ios::binary | std::ios::trunc);
      model->write(f);
      if (!f) throw Error(ErrorKind::kIo, *models_dir, "cannot write the fold's model");
    }
    LabellerOptions scoring;
    scoring.max_classified_per_segment = per_segment;
    const Labeller labeller(model, scoring);
    vote_choices.push_back({{"k", labeller.options().segmentation.k}, {"min_size_px", labeller.options().segmentation.min_size_px}});
    const auto source = openSource(place.selection.path, run.open_options);
    const std::vector<std::size_t> frames = place.selection.frames(source->size());
    Evaluation evaluation(model->classes());
    frames_skipped.push_back(scoreFrames(*source, frames, *model, labeller, pixels, seed, evaluation, &pooled_evaluation));
    reports.push_back(evaluation.report());
  }
  const EvaluationReport pooled = pooled_evaluation.report();
  const double min_points = static_cast<double>(min_support);

  nlohmann::json j;
  std::size_t skipped = 0;
  for (std::size_t n : frames_skipped) skipped += n;
  j["pooled"] = evaluationJson(pooled, "all places, each scored by the model trained without it", "", skipped);
  nlohmann::json per_place = nlohmann::json::array();
  for (std::size_t i = 0; i < scored.size(); ++i) {
    nlohmann::json r = evaluationJson(reports[i], toArgument(scored[i].selection), "", frames_skipped[i]);
    r["place"] = scored[i].name;
    r["vote_segmentation"] = vote_choices[i];
    per_place.push_back(std::move(r));
  }
  j["places"] = per_place;
  j["worst"] = {{"classes", viewJson(pooled, reports, scored, &EvaluationReport::voted_leaves, min_points)},
                {"meta", viewJson(pooled, reports, scored, &EvaluationReport::voted_meta, min_points)}};
  j["min_support"] = min_support;
  j["training"] = {{"also_train", also_train}, {"supplements", supplements}, {"pooling_data", pooling},
                   {"feature_set", run.options.features.name()}, {"per_class", run.options.per_class}};

  if (p.has("--json")) {
    std::cout << j.dump(2) << "\n";
  } else {
    std::cout << "leave-one-place-out over " << places.size() << " places, " << scored.size()
              << " scored; each scored by a model trained without it ("
              << run.options.features.name() << ")\n";
    std::cout << "  place        frames    points   ground err [%]   voted mIoU [%]\n";
    for (std::size_t i = 0; i < scored.size(); ++i) {
      char line[160];
      std::snprintf(line, sizeof line, "  %-12s %6zu %9.0f   %s            %s\n", scored[i].name.c_str(), reports[i].frames,
                    reports[i].points, percent(reports[i].voted_ground_error).c_str(), percent(meanIoU(reports[i].voted_leaves).mean).c_str());
      std::cout << line;
    }
    std::cout << "pooled: " << static_cast<std::size_t>(pooled.points) << " points, voted ground / non-ground error "
              << percent(pooled.voted_ground_error) << " %, voted mIoU " << percent(meanIoU(pooled.voted_leaves).mean) << " %\n";
    printView(pooled, reports, scored, &EvaluationReport::voted_meta, min_points, "meta classes (Table 7), pooled", std::cout);
    printView(pooled, reports, scored, &EvaluationReport::voted_leaves, min_points, "original classes (Table 6), pooled", std::cout);
  }
  if (out_dir) {
    const std::filesystem::path dir(*out_dir);
    const ClassSet& classes = ClassSet::defaultSet();
    for (const auto& [name, view] : {std::pair{"places_meta.png", &EvaluationReport::voted_meta},
                                     std::pair{"places_classes.png", &EvaluationReport::voted_leaves}}) {
      const cv::Mat img = plotPlaceScores(placeScores(pooled, reports, view, min_points), classes,
                                          "voted P/R by place left out (" + std::to_string(scored.size()) + " places)");
      writePng(dir / name, img);
    }
    writeEvaluationFiles(dir / "pooled", pooled, j["pooled"], classes);
    writeJson(dir / "report.json", j);
    std::ofstream log(dir / "training.log");
    log << training_log.str();
    if (!log) throw Error(ErrorKind::kIo, (dir / "training.log").string(), "cannot write");
  }
  return 0;
}

const cli::Registrar kRegisterEvalPlaces{
    {"eval-places", "Leave-one-place-out evaluation: train without each place, score it (pooled and worst-place P/R, PNG)", runEvalPlaces}};

}  // namespace
}  // namespace semmap

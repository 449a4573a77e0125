#pragma once
// One training run as `semmap train` does it, shared with `semmap eval-places` (which trains one
// model per place left out): read the data, train, choose the appearance weight on the pooling
// data, choose the vote's segmentation on the training frames. docs/training.md explains each step.
#include <cstddef>
#include <cstdint>
#include <map>
#include <memory>
#include <ostream>
#include <string>
#include <utility>
#include <vector>

#include "drivers/source.hpp"
#include "pipeline/model.hpp"
#include "pipeline/training.hpp"
#include "server/cli.hpp"

namespace semmap {

struct TrainingRun {
  /// `semmap train` data arguments (PATH or PATH@A:B,...).
  std::vector<std::string> data, supplements, pooling;
  TrainingOptions options;
  OpenOptions open_options;
  /// Choose the vote's segmentation on the training frames (else `fixed_vote`).
  bool vote_tuning = true;
  /// The vote's segmentation when it is not chosen (the former default k 300, 50 px).
  VoteSegmentation fixed_vote;
};

/// Training rows of frames already read, by (source path, frame position): a run over several
/// folds of the same frames reads and featurises each frame once. The rows of a frame depend only
/// on the frame, the extraction options and the seed, so a cached frame trains the same model.
class TrainingDataCache {
 public:
  const FrameTrainingData* find(const std::string& path, std::size_t frame) const;
  void put(const std::string& path, std::size_t frame, FrameTrainingData data);

 private:
  std::map<std::pair<std::string, std::size_t>, FrameTrainingData> rows_;
};

/// Declares the training flags of `semmap train` (all but --data, --supplement, --pooling-data
/// and --out, which callers take themselves) on `p`.
void addTrainingFlags(cli::ArgParser& p);
/// TrainingOptions and the vote choice from those flags; UsageError naming a bad value.
TrainingRun trainingRunFromFlags(const cli::ArgParser& p);

/// Trains a model as `semmap train` does, logging the data read, the training set and the
/// choices made to `log` (progress bars on stderr). `cache` (optional) is read and filled.
Model runTraining(const TrainingRun& run, std::ostream& log, TrainingReport* report = nullptr,
                  TrainingDataCache* cache = nullptr);

/// True when two data selections may share a frame: the same source and overlapping frame
/// ranges (no ranges = every frame).
bool selectionsOverlap(const DataSelection& a, const DataSelection& b);

/// "PATH@A:B,C:D" for a selection (just PATH when it has no ranges): DataSelection::parse's inverse.
std::string toArgument(const DataSelection& selection);

}  // namespace semmap

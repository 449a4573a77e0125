#pragma once
// Labeller::label reads like Sections 5-6 of the paper: segment planes, cull, project, extract
// features, split ground, classify, vote. Pure: no files, sockets or logging.
#include <memory>

#include "pipeline/frame.hpp"
#include "pipeline/labelled_scan.hpp"
#include "pipeline/model.hpp"

namespace semmap {

struct LabellerOptions;  // defined in pipeline/labeller_options.hpp with every parameter documented

class Labeller {
 public:
  explicit Labeller(std::shared_ptr<const Model> model);
  Labeller(std::shared_ptr<const Model> model, const LabellerOptions& options);
  ~Labeller();

  /// Labels every laser point the camera sees (all points when the frame has no image).
  /// Thread-safe: one Labeller may label several frames concurrently.
  LabelledScan label(const Frame& frame) const;

  /// The options in effect (with the model's vote segmentation unless
  /// LabellerOptions::segmentation_from_model is false).
  const LabellerOptions& options() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace semmap

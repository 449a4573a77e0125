#pragma once
// Where frames pushed over HTTP go. The API decodes a POSTed frame and hands it to a FrameSink;
// the daemon (server/daemon.cpp) implements the sink with its bounded queue, labelling workers
// and single map writer. Keeping the interface here lets api/ accept frames without knowing
// about threads, drivers or the model.
#include <cstdint>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "pipeline/frame.hpp"

namespace semmap::api {

enum class FrameState {
  kQueued,     // accepted, waiting for a labelling worker
  kLabelling,  // a worker is labelling it
  kFused,      // labelled and committed to the map: survives any later crash
  kDuplicate,  // its run already held a frame with this stamp; nothing written
  kFailed,     // labelling or fusion failed; `error` says why
};

const char* toString(FrameState state);

/// What a labelled frame contributed: the summary GET /v1/frames/{id} returns.
struct LabelSummary {
  std::int64_t points_in = 0;        // laser points in the frame
  std::int64_t points_labelled = 0;  // points the camera saw and the pipeline labelled
  std::vector<std::pair<std::string, std::int64_t>> class_counts;  // by class name, descending
  std::vector<std::pair<std::string, double>> stage_ms;            // pipeline stage timings
};

struct FrameStatus {
  std::string id;
  std::string origin;  // "http" or the source path
  std::int64_t stamp_ns = 0;
  FrameState state = FrameState::kQueued;
  std::string error;   // for kFailed: a client-safe reason
  std::optional<LabelSummary> labels;
};

struct SubmitResult {
  bool accepted = false;
  std::string id;      // set when accepted
  std::string reason;  // set when refused ("queue full", "shutting down", "ingest disabled")
  bool retryable = false;  // true when refusing for back-pressure (queue full): retry later
};

class FrameSink {
 public:
  virtual ~FrameSink() = default;
  /// Enqueues a frame without blocking. Thread-safe. Refuses (accepted = false) when the
  /// bounded queue is full, so a fast robot cannot grow memory without bound.
  virtual SubmitResult submit(Frame frame, const std::string& origin) = 0;
  /// Status of a frame submitted earlier; std::nullopt when the id is unknown (or so old that
  /// it was forgotten: the daemon keeps a bounded history). Thread-safe.
  virtual std::optional<FrameStatus> status(const std::string& id) const = 0;
};

inline const char* toString(FrameState state) {
  switch (state) {
    case FrameState::kQueued: return "queued";
    case FrameState::kLabelling: return "labelling";
    case FrameState::kFused: return "fused";
    case FrameState::kDuplicate: return "duplicate";
    case FrameState::kFailed: return "failed";
  }
  return "failed";
}

}  // namespace semmap::api

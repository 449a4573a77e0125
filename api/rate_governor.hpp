#pragma once
// Adaptive query-rate cap for a server that maps and serves on the same cores.
//
// A fixed cap (ConnectionOptions::max_requests_per_s) that leaves the pipeline enough CPU on
// one machine starves it on a slower one, or while frames are heavier (a busy street): with the
// pipeline on the time queries leave (SCHED_IDLE), the labeller falls behind, the frame queue
// fills and live frames are dropped. The governor closes that loop: once per control period it
// looks at the pipeline and
//   * behind — a frame dropped for a full queue since the last look, or the queue fuller than
//     `behind_fill`: the cap is multiplied by `decrease` (not below the floor);
//   * keeping up — nothing dropped and at most one frame waiting: the cap grows by
//     `increase_fraction` of the ceiling (not above it);
//   * otherwise it stays.
// Additive increase, multiplicative decrease (as TCP's congestion control): a sustained
// shortage halves the cap within four periods, and the queries get back the CPU the pipeline
// does not need a little at a time, so the cap moves about the rate at which frames start to
// pile up (it probes upwards, and backs off on queue spikes too: README "Measured").
// Pure: no clock, no threads; the caller samples the pipeline and applies the rate.
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>

namespace semmap::api {

struct RateGovernorOptions {
  double min_per_s = 0.0;           // floor [requests/s], > 0
  double max_per_s = 0.0;           // ceiling [requests/s], ≥ floor
  // Defaults: the best of seven settings tried on the 2-core VM (bench/http/run.sh, robot
  // profile, ceiling 16 k, floor 8 k, half-second periods; README "Measured").
  double decrease = 0.85;           // factor while behind, (0, 1)
  double increase_fraction = 0.05;  // step while keeping up, fraction of the ceiling, (0, 1]
  double behind_fill = 0.3;         // queue fill beyond which the pipeline is behind, (0, 1)

  bool isValid(std::string* why = nullptr) const;
};

/// What the governor looks at each period.
struct PipelineSample {
  std::uint64_t frames_dropped = 0;  // frames dropped or uploads refused for a full queue so far (a counter)
  std::size_t queue_depth = 0;       // frames waiting for a labelling worker now
  std::size_t queue_capacity = 0;    // the queue's bound
};

class RateGovernor {
 public:
  /// Starts at the ceiling. Precondition: options.isValid().
  explicit RateGovernor(const RateGovernorOptions& options);

  /// One control step; returns the new cap. The first sample only sets the drop baseline (and
  /// may still lower the cap on a full queue).
  double update(const PipelineSample& sample);

  double rate() const { return rate_; }

 private:
  RateGovernorOptions options_;
  double rate_;
  std::optional<std::uint64_t> last_dropped_;
};

}  // namespace semmap::api

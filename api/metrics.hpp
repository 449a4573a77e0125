#pragma once
// The daemon's counters, gauges and latency histograms, rendered in the Prometheus text
// exposition format (version 0.0.4) for GET /metrics.
//
// Thread-safe. The hot paths (one call per HTTP request, one per pipeline stage) take one
// short uncontended lock or touch atomics only; rendering takes a snapshot.
#include <array>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace semmap::api {

/// A cumulative histogram with fixed upper bounds [s] (the last bucket is +Inf). Lock-free:
/// observe() is a handful of relaxed atomic adds.
class Histogram {
 public:
  explicit Histogram(std::vector<double> upper_bounds_s);
  void observe(double seconds);
  /// Appends `name_bucket{labels,le=...}`, `name_sum`, `name_count` lines.
  void render(std::string& out, const std::string& name, const std::string& labels) const;

 private:
  std::vector<double> bounds_;
  std::unique_ptr<std::atomic<std::uint64_t>[]> counts_;  // one per bound, plus +Inf
  std::atomic<std::uint64_t> sum_ns_{0};
};

/// Request counts by status, and latency histograms by status class (2xx/3xx, 4xx, 5xx), of
/// one route. Lock-free to update.
class RouteMetrics {
 public:
  explicit RouteMetrics(const std::vector<double>& bounds_s);
  void observe(int status, double seconds);

 private:
  friend class Metrics;
  static constexpr int kMinStatus = 100, kMaxStatus = 599;
  static constexpr const char* kClassNames[3] = {"2xx", "4xx", "5xx"};  // 1xx/3xx count as 2xx
  std::array<std::atomic<std::uint64_t>, kMaxStatus - kMinStatus + 1> by_status_{};
  std::array<Histogram, 3> latency_;
};

/// CPU time [s] of this process's live threads, summed by thread name (Linux /proc; empty
/// where it cannot be read).
std::map<std::string, double> threadCpuSecondsByName();
/// CPU time [s] of the whole process, exited threads included; NaN where it cannot be read.
double processCpuSeconds();

/// What /v1/health and /metrics say about the live pipeline: how the last
/// Metrics::kRecentFrames attempts to fuse a frame into the map ended, and how fast frames
/// arrive and are done over the last Metrics::kRateWindow.
struct PipelineHealth {
  std::size_t recent_frames = 0;    ///< fusion attempts among the last kRecentFrames
  std::size_t recent_failures = 0;  ///< of which failed
  std::string last_failure;         ///< the latest failure in that window ("" when none)
  double arriving_per_s = 0;        ///< frames offered (accepted or dropped) per second
  double done_per_s = 0;            ///< frames fused, or found already in the map, per second
  /// Frames arrive faster than they are done: over a full rate window, done < 90 % of arriving.
  bool behind = false;
};

class Metrics {
 public:
  using Clock = std::chrono::steady_clock;
  static constexpr std::size_t kRecentFrames = 32;
  static constexpr std::chrono::seconds kRateWindow{10};

  Metrics();

  // ---- ingest ----
  // The `...At` forms take the time of the event (tests); the others use Clock::now().
  void frameIn() { frameInAt(Clock::now()); }
  void frameInAt(Clock::time_point now);
  void frameLabelled() { frames_labelled_.fetch_add(1, std::memory_order_relaxed); }
  /// A frame fused and committed to the map.
  void frameFused() { frameDoneAt(Clock::now(), /*fused=*/true); }
  /// A frame the map already holds (a resent or replayed frame).
  void frameDuplicate() { frameDoneAt(Clock::now(), /*fused=*/false); }
  void frameDoneAt(Clock::time_point now, bool fused);
  /// A frame whose labelling failed (bad input).
  void frameFailed() { frames_failed_.fetch_add(1, std::memory_order_relaxed); }
  /// A frame that could not be fused into the map (a server-side fault: disk full, I/O error).
  void fusionFailed(std::string_view reason);
  PipelineHealth pipelineHealth() const { return pipelineHealthAt(Clock::now()); }
  PipelineHealth pipelineHealthAt(Clock::time_point now) const;
  /// A frame refused or discarded; `reason` is a short label value ("queue_full", "no_pose").
  void frameDropped(std::string_view reason);
  void setQueueDepth(std::size_t depth) { queue_depth_.store(depth, std::memory_order_relaxed); }
  void setQueueCapacity(std::size_t capacity) { queue_capacity_.store(capacity, std::memory_order_relaxed); }
  /// Wall time of one pipeline stage ("planes", "classify", "fuse", ...).
  void observeStage(std::string_view stage, double seconds);

  // ---- HTTP ----
  /// The counters of a route, created on first use; the pointer stays valid for the life of
  /// the registry. `route` is the route pattern ("/v1/nearest"), never the raw path, so the
  /// label set stays bounded whatever clients send. Servers look routes up once and then
  /// update them without any lock.
  RouteMetrics& route(std::string_view route);
  /// One request (looks the route up: prefer route(...).observe on hot paths).
  void observeRequest(std::string_view route, int status, double seconds);
  /// A request refused by the connection guard before routing ("header_too_long", ...).
  void requestRejected(std::string_view reason);

  // ---- calibration ----
  /// Calibration drift score set by the calibration check (0 = as calibrated; larger = worse;
  /// see that module for its scale). NaN until first set.
  void setDriftScore(double score);
  double driftScore() const;

  // ---- HTTP rate cap ----
  /// The query-rate cap in effect (semmap_http_request_rate_cap); NaN (not exported) until set.
  void setRequestRateCap(double per_s);
  double requestRateCap() const;

  std::size_t queueDepth() const { return queue_depth_.load(); }
  std::size_t queueCapacity() const { return queue_capacity_.load(); }
  std::uint64_t framesIn() const { return frames_in_.load(); }
  std::uint64_t framesFused() const { return frames_fused_.load(); }
  std::uint64_t framesDropped() const;
  /// Frames dropped for one reason ("queue_full", ...).
  std::uint64_t framesDropped(std::string_view reason) const;

  /// The whole registry in Prometheus text format, with the process's CPU time
  /// (`process_cpu_seconds_total`) and that of its live threads by name
  /// (`semmap_thread_cpu_seconds{thread="semmap-label"}`, a gauge: a thread that exits takes
  /// its time with it) — what an operator sizing `http.max_requests_per_s` needs to see.
  std::string renderPrometheus() const;

 private:
  std::atomic<std::uint64_t> frames_in_{0}, frames_labelled_{0}, frames_fused_{0}, frames_failed_{0};
  std::atomic<std::size_t> queue_depth_{0}, queue_capacity_{0};
  std::atomic<std::uint64_t> drift_bits_;
  std::atomic<std::uint64_t> rate_cap_bits_;

  mutable std::mutex mutex_;  // guards the members below (the maps' values lock themselves)
  std::deque<Clock::time_point> arrivals_, done_;  // within kRateWindow of the latest event
  std::optional<Clock::time_point> first_arrival_;
  std::deque<std::string> outcomes_;  // last kRecentFrames fusion attempts: "" = ok, else the reason
  std::map<std::string, std::uint64_t, std::less<>> dropped_;
  std::map<std::string, std::uint64_t, std::less<>> rejected_;
  std::map<std::string, std::unique_ptr<Histogram>, std::less<>> stages_;
  std::map<std::string, std::unique_ptr<RouteMetrics>, std::less<>> routes_;
};

}  // namespace semmap::api

#include "server/daemon.hpp"

#include <pthread.h>
#include <sys/resource.h>
#include <unistd.h>
#include <signal.h>

#include <algorithm>
#include <cerrno>
#include <cstdint>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdlib>
#include <ctime>
#include <deque>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <mutex>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>
#include <unordered_map>

#include "api/frame_sink.hpp"
#include "api/rate_governor.hpp"
#include "drivers/source.hpp"
#include "pipeline/error.hpp"
#include "pipeline/labeller.hpp"
#include "pipeline/labeller_options.hpp"
#include "pipeline/model.hpp"
#include "server/cli.hpp"
#include "server/thread_sched.hpp"
#include "server/version.hpp"

namespace semmap::daemon {
namespace {

using Clock = std::chrono::steady_clock;
using nlohmann::json;

double secondsSince(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

/// Names the calling thread (≤ 15 characters) for top -H, perf and gdb.
void nameThisThread(const char* name) { pthread_setname_np(pthread_self(), name); }

// ---------------------------------------------------------------------------------------------
// Configuration file

[[noreturn]] void badConfig(const std::string& where, const std::string& message) {
  throw Error(ErrorKind::kInvalidArgument, where, message);
}

/// Reads one JSON object section, refusing keys it does not know (typos must not pass).
class Section {
 public:
  Section(const json& value, std::string where) : value_(value), where_(std::move(where)) {
    if (!value_.is_object()) badConfig(where_, "must be an object");
  }
  ~Section() = default;

  const json* get(const std::string& key) {
    known_.push_back(key);
    const auto it = value_.find(key);
    return it == value_.end() ? nullptr : &*it;
  }
  std::string path(const std::string& key) const { return where_ + "." + key; }

  void readString(const std::string& key, std::string& out) {
    if (const json* v = get(key)) {
      if (!v->is_string()) badConfig(path(key), "must be a string");
      out = v->get<std::string>();
    }
  }
  void readOptionalString(const std::string& key, std::optional<std::string>& out) {
    if (const json* v = get(key)) {
      if (!v->is_string()) badConfig(path(key), "must be a string");
      out = v->get<std::string>();
    }
  }
  void readBool(const std::string& key, bool& out) {
    if (const json* v = get(key)) {
      if (!v->is_boolean()) badConfig(path(key), "must be true or false");
      out = v->get<bool>();
    }
  }
  template <class T>
  void readNumber(const std::string& key, T& out, double min, double max) {
    if (const json* v = get(key)) {
      if (!v->is_number()) badConfig(path(key), "must be a number");
      const double d = v->get<double>();
      if (!(d >= min && d <= max))
        badConfig(path(key), "must be between " + std::to_string(min) + " and " + std::to_string(max));
      if constexpr (std::is_integral_v<T>) {
        if (!v->is_number_integer()) badConfig(path(key), "must be an integer");
      }
      out = static_cast<T>(d);
    }
  }
  /// Seconds in the file → milliseconds in the options.
  void readSecondsAsMs(const std::string& key, int& out_ms, double min_s, double max_s) {
    double s = out_ms / 1000.0;
    readNumber(key, s, min_s, max_s);
    out_ms = static_cast<int>(s * 1000.0);
  }

  void rejectUnknown() const {
    for (const auto& [key, v] : value_.items()) {
      if (std::find(known_.begin(), known_.end(), key) != known_.end()) continue;
      std::string list;
      for (const auto& k : known_) list += (list.empty() ? "" : ", ") + k;
      badConfig(path(key), "unknown key; known keys here: " + list);
    }
  }

 private:
  const json& value_;
  std::string where_;
  std::vector<std::string> known_;
};

void readMapCreate(Section s, MapCreateConfig& c) {
  if (const json* o = s.get("origin")) {
    if (!o->is_array() || o->size() != 3 || !(*o)[0].is_number() || !(*o)[1].is_number() || !(*o)[2].is_number())
      badConfig(s.path("origin"), "must be [lat_deg, lon_deg, alt_m]");
    GeoPoint g{(*o)[0].get<double>(), (*o)[1].get<double>(), (*o)[2].get<double>()};
    if (!g.isValid()) badConfig(s.path("origin"), "latitude must be in [-90, 90] and longitude in [-180, 180]");
    c.origin = g;
  }
  s.readNumber("resolution_m", c.resolution_m, 0.005, 10.0);
  s.readNumber("tile_size_m", c.tile_size_m, 1.0, 4096.0);
  s.rejectUnknown();
}

void readMapRuntime(Section s, MapRuntimeConfig& c) {
  s.readNumber("memory_budget_mb", c.memory_budget_mb, 16, 1 << 20);
  s.readNumber("sqlite_mmap_mb", c.sqlite_mmap_mb, 0, 1 << 20);
  s.readNumber("flush_every_frames", c.flush_every_frames, 1, 1e9);
  s.readNumber("warm_up_s", c.warm_up_s, 0.0, 3600.0);
  s.rejectUnknown();
}

void readIngest(Section s, IngestConfig& c) {
  s.readNumber("queue_capacity", c.queue_capacity, 1, 10000);
  s.readNumber("workers", c.workers, 1, 64);
  s.readNumber("labeller_threads", c.labeller_threads, 1, 2);
  s.readNumber("worker_nice", c.worker_nice, -20, 19);
  s.readNumber("worker_slice_ms", c.worker_slice_ms, 0.0, 100.0);
  if (c.worker_slice_ms > 0 && c.worker_slice_ms < 0.1) badConfig(s.path("worker_slice_ms"), "must be 0 or 0.1..100");
  s.readString("worker_policy", c.worker_policy);
  if (c.worker_policy != "nice" && c.worker_policy != "fifo" && c.worker_policy != "idle")
    badConfig(s.path("worker_policy"), "must be \"nice\", \"fifo\" or \"idle\"");
  s.readNumber("replay_speed", c.replay_speed, 0.0, 1000.0);
  s.readNumber("status_history", c.status_history, 1, 10'000'000);
  s.readBool("loop_source", c.loop_source);
  s.readBool("ray_cast_free_space", c.integrate.ray_cast_free_space);
  s.readNumber("segment_k", c.segment_k, 0.0, 1e6);
  s.readNumber("segment_min_px", c.segment_min_px, 0, 100000);
  s.readNumber("max_range_m", c.integrate.max_range_m, 1.0, 1000.0);
  s.readNumber("min_range_m", c.integrate.min_range_m, 0.0, 100.0);
  s.rejectUnknown();
}

void readHttp(Section s, api::ApiOptions& h) {
  std::string profile = h.profile == api::HttpProfile::kHardened ? "hardened" : "httplib-defaults";
  s.readString("profile", profile);
  if (profile == "hardened") {
    h.profile = api::HttpProfile::kHardened;
  } else if (profile == "httplib-defaults") {
    h.profile = api::HttpProfile::kHttplibDefaults;
  } else {
    badConfig(s.path("profile"), "must be \"hardened\" or \"httplib-defaults\"");
  }
  auto& c = h.connection;
  s.readNumber("threads", c.threads, 1, 4096);
  s.readNumber("max_waiting_connections", c.max_waiting_connections, 0, 1'000'000);
  s.readNumber("max_idle_connections", c.max_idle_connections, 0, 1'000'000);
  s.readNumber("max_active_requests", c.max_active_requests, 0, 4096);
  s.readNumber("max_requests_per_s", c.max_requests_per_s, 0, 1e7);
  s.readNumber("min_requests_per_s", c.min_requests_per_s, 0, 1e7);
  s.readNumber("request_burst", c.request_burst, 1, 1e6);
  s.readNumber("request_tick_ms", c.request_tick_ms, 0, 100);
  s.readNumber("listen_backlog", c.listen_backlog, 1, 65535);
  s.readNumber("keep_alive_max_requests", c.max_requests_per_connection, 1, 1e12);
  s.readSecondsAsMs("keep_alive_timeout_s", c.keep_alive_timeout_ms, 0.001, 3600);
  s.readSecondsAsMs("head_timeout_s", c.head_timeout_ms, 0.001, 3600);
  s.readSecondsAsMs("read_timeout_s", c.read_timeout_ms, 0.001, 3600);
  s.readSecondsAsMs("write_timeout_s", c.write_timeout_ms, 0.001, 3600);
  s.readNumber("min_body_rate_bytes_per_s", c.min_body_rate_bytes_per_s, 1, 1e12);
  s.readBool("tcp_nodelay", c.tcp_nodelay);
  double max_body_mb = static_cast<double>(c.limits.max_body_bytes) / (1 << 20);
  s.readNumber("max_body_mb", max_body_mb, 0.001, 4096);
  c.limits.max_body_bytes = static_cast<std::size_t>(max_body_mb * (1 << 20));
  s.readNumber("max_header_count", c.limits.max_header_count, 8, 1000);
  s.readNumber("max_header_line_bytes", c.limits.max_header_line_bytes, 64, 1 << 20);
  s.readNumber("max_request_line_bytes", c.limits.max_request_line_bytes, 64, 1 << 20);
  s.readNumber("max_head_bytes", c.limits.max_head_bytes, 64, 1 << 24);
  s.readString("web_dir", h.web_dir);
  if (const json* v = s.get("cors_origins")) {
    if (!v->is_array()) badConfig(s.path("cors_origins"), "must be an array of origins");
    h.cors_origins.clear();
    for (const auto& o : *v) {
      if (!o.is_string()) badConfig(s.path("cors_origins"), "must be an array of strings");
      h.cors_origins.push_back(o.get<std::string>());
    }
  }
  s.rejectUnknown();
}

void readAuth(Section s, api::AccessOptions& a) {
  s.readString("write_token", a.write_token);
  s.readString("read_token", a.read_token);
  s.readBool("reads_open", a.reads_open);
  s.rejectUnknown();
}

void readLimits(Section s, api::ApiOptions& h) {
  s.readNumber("max_k", h.query.max_k, 1, 100000);
  s.readNumber("max_distance_m", h.query.max_distance_m, 1, 1e6);
  s.readNumber("max_radius_m", h.query.max_radius_m, 0.1, 1e4);
  s.readNumber("max_page", h.query.max_page, 1, 1e7);
  s.readNumber("max_box_extent_m", h.query.box.max_extent_m, 1, 1e6);
  s.readNumber("max_costmap_cells", h.query.max_costmap_cells, 1, 1e9);
  s.readNumber("large_costmap_cells", h.query.large_costmap_cells, 1, 1e9);
  s.readNumber("max_points_per_frame", h.frames.max_points, 1, 1e8);
  s.rejectUnknown();
}

// ---------------------------------------------------------------------------------------------
// Logging: one line at a time, with a UTC timestamp.

class Log {
 public:
  explicit Log(Daemon::LogFn sink) : sink_(std::move(sink)) {}
  void operator()(const std::string& line) const {
    if (sink_) sink_(line);
  }

 private:
  Daemon::LogFn sink_;
};

/// The scheduling every pipeline thread (labelling, map writer, source feeder) shares:
/// worker_policy "idle" puts it in SCHED_IDLE; otherwise, or if the kernel refuses, it gets
/// worker_slice_ms. `what` names the thread in log lines. Returns true when it runs SCHED_IDLE.
bool schedulePipelineThread(const IngestConfig& c, const char* what, const Log& log) {
  if (c.worker_policy == "idle") {
    if (setThisThreadIdle()) return true;
    log(std::string("cannot run the ") + what + " thread SCHED_IDLE; using the normal scheduler");
  }
  if (!setThisThreadSlice(c.worker_slice_ms))
    log(std::string("cannot set the ") + what + " thread's time slice (needs Linux 6.12 or later); using the default");
  return false;
}

// ---------------------------------------------------------------------------------------------
// A bounded FIFO shared by producers and consumers; close() wakes everyone and lets consumers
// drain what is left.

template <class T>
class BoundedQueue {
 public:
  explicit BoundedQueue(std::size_t capacity) : capacity_(capacity) {}

  /// False when closed or when `limit` (at most the capacity) items are waiting already.
  bool tryPush(T item, std::size_t limit) {
    std::lock_guard lock(mutex_);
    if (closed_ || items_.size() >= std::min(limit, capacity_)) return false;
    items_.push_back(std::move(item));
    not_empty_.notify_one();
    return true;
  }
  bool tryPush(T item) { return tryPush(std::move(item), capacity_); }
  /// Waits until fewer than `limit` (at most the capacity) items wait; false when closed.
  bool push(T item, std::size_t limit) {
    std::unique_lock lock(mutex_);
    not_full_.wait(lock, [&] { return closed_ || items_.size() < std::min(limit, capacity_); });
    if (closed_) return false;
    items_.push_back(std::move(item));
    not_empty_.notify_one();
    return true;
  }
  /// Waits for space; false when closed.
  bool push(T item) {
    std::unique_lock lock(mutex_);
    not_full_.wait(lock, [&] { return closed_ || items_.size() < capacity_; });
    if (closed_) return false;
    items_.push_back(std::move(item));
    not_empty_.notify_one();
    return true;
  }
  /// Waits for an item; std::nullopt once closed and empty.
  std::optional<T> pop() {
    std::unique_lock lock(mutex_);
    not_empty_.wait(lock, [&] { return closed_ || !items_.empty(); });
    if (items_.empty()) return std::nullopt;
    T item = std::move(items_.front());
    items_.pop_front();
    not_full_.notify_one();
    return item;
  }
  void close() {
    std::lock_guard lock(mutex_);
    closed_ = true;
    not_empty_.notify_all();
    not_full_.notify_all();
  }
  std::size_t size() const {
    std::lock_guard lock(mutex_);
    return items_.size();
  }
  std::size_t capacity() const { return capacity_; }

 private:
  const std::size_t capacity_;
  mutable std::mutex mutex_;
  std::condition_variable not_empty_, not_full_;
  std::deque<T> items_;
  bool closed_ = false;
};

// ---------------------------------------------------------------------------------------------
// Poses from a source whose ENU origin differs from the map's are re-expressed in the map's
// ENU frame (translation through WGS84, rotation by the angle between the two ENU frames).


// ---------------------------------------------------------------------------------------------
// Ingest: queue, labelling workers, the single writer, frame statuses.

struct Job {
  std::string id;
  std::string origin;
  Frame frame;
};

struct LabelledJob {
  std::string id;
  std::string origin;
  LabelledScan scan;
  Pose pose;
};

class Ingest final : public api::FrameSink {
 public:
  Ingest(SemanticMap& map, std::shared_ptr<const Model> model, std::string model_id, const IngestConfig& config,
         api::Metrics& metrics, const Log& log)
      : map_(map),
        model_id_(std::move(model_id)),
        config_(config),
        metrics_(metrics),
        log_(log),
        queue_(config.queue_capacity),
        labelled_(std::max<std::size_t>(2, config.queue_capacity)) {
    const LabellerOptions options = ingestLabellerOptions(config, *model);
    labeller_ = std::make_unique<Labeller>(std::move(model), options);
    metrics_.setQueueCapacity(config.queue_capacity);
  }

  ~Ingest() override { stopAndDrain(); }

  void start() {
    for (int i = 0; i < config_.workers; ++i) workers_.emplace_back([this] {
      nameThisThread("semmap-label");
      labelLoop();
    });
    writer_ = std::thread([this] {
      nameThisThread("semmap-write");
      writeLoop();
    });
  }

  api::SubmitResult submit(Frame frame, const std::string& origin) override {
    return enqueue(std::move(frame), origin, /*wait_for_space=*/false);
  }

  /// The source feeder at replay_speed 0 waits instead of dropping.
  api::SubmitResult enqueue(Frame frame, const std::string& origin, bool wait_for_space) {
    metrics_.frameIn();
    if (!frame.pose) {
      metrics_.frameDropped("no_pose");
      return {false, "", "frame has no pose", false};
    }
    std::string id(origin == "http" ? "h" : "s");  // h = pushed over HTTP, s = from --source
    id += std::to_string(++next_id_);
    api::FrameStatus status;
    status.id = id;
    status.origin = origin;
    status.stamp_ns = frame.stamp_ns;
    remember(status);
    // Frames pushed by robots may use the whole queue; the live source only the part beyond
    // a reserve, so that a source faster than the pipeline (or replayed flat out) never locks
    // uploads out. Live frames are the ones to drop: the next scan is 100 ms away.
    const std::size_t limit = origin == "http" ? queue_.capacity() : sourceLimit();
    Job job{id, origin, std::move(frame)};
    const bool queued = wait_for_space ? queue_.push(std::move(job), limit) : queue_.tryPush(std::move(job), limit);
    metrics_.setQueueDepth(queue_.size());
    if (!queued) {
      forget(id);
      if (stopping_) {
        metrics_.frameDropped("shutting_down");
        return {false, "", "server is shutting down", false};
      }
      metrics_.frameDropped("queue_full");
      return {false, "", std::to_string(queue_.capacity()) + " frames waiting", true};
    }
    return {true, id, "", false};
  }

  std::optional<api::FrameStatus> status(const std::string& id) const override {
    std::lock_guard lock(status_mutex_);
    const auto it = statuses_.find(id);
    if (it == statuses_.end()) return std::nullopt;
    return it->second;
  }

  /// Refuses new frames, labels and commits every frame already accepted, joins the threads.
  void stopAndDrain() {
    stopping_ = true;
    queue_.close();
    for (auto& t : workers_)
      if (t.joinable()) t.join();
    workers_.clear();
    labelled_.close();
    if (writer_.joinable()) writer_.join();
  }

  std::uint64_t committed() const { return committed_.load(); }

  /// Queue slots the live source may fill: all but a quarter (at least one) kept for uploads.
  std::size_t sourceLimit() const {
    const std::size_t capacity = queue_.capacity();
    return capacity <= 1 ? capacity : capacity - std::max<std::size_t>(1, capacity / 4);
  }

 private:
  void remember(const api::FrameStatus& status) {
    std::lock_guard lock(status_mutex_);
    statuses_[status.id] = status;
    order_.push_back(status.id);
    while (order_.size() > config_.status_history) {
      statuses_.erase(order_.front());
      order_.pop_front();
    }
  }
  void forget(const std::string& id) {
    std::lock_guard lock(status_mutex_);
    statuses_.erase(id);
  }
  template <class F>
  void update(const std::string& id, F change) {
    std::lock_guard lock(status_mutex_);
    const auto it = statuses_.find(id);
    if (it != statuses_.end()) change(it->second);
  }

  enum class Stage { kLabelling, kFusion };
  void fail(Stage stage, const std::string& id, const std::string& client_reason, const std::string& detail) {
    if (stage == Stage::kFusion)
      metrics_.fusionFailed(detail);
    else
      metrics_.frameFailed();
    update(id, [&](api::FrameStatus& s) {
      s.state = api::FrameState::kFailed;
      s.error = client_reason;
    });
    log_("frame " + id + ": " + detail);
  }

  api::LabelSummary summarise(const Frame& frame, const LabelledScan& scan) const {
    api::LabelSummary summary;
    summary.points_in = static_cast<std::int64_t>(frame.points_lidar.rows());
    summary.points_labelled = static_cast<std::int64_t>(scan.size());
    std::map<std::string, std::int64_t> counts;
    const ClassSet& classes = map_.classes();
    for (ClassId c : scan.class_id)
      if (classes.contains(c)) ++counts[classes.info(c).name];
    summary.class_counts.assign(counts.begin(), counts.end());
    std::sort(summary.class_counts.begin(), summary.class_counts.end(),
              [](const auto& a, const auto& b) { return a.second > b.second; });
    summary.stage_ms = scan.timings.ms;
    return summary;
  }

  /// Scheduling of this labelling thread (IngestConfig::worker_policy); threads the Labeller
  /// starts inherit it.
  void applyWorkerPolicy() {
    if (config_.worker_policy == "fifo") {
      sched_param param{};
      param.sched_priority = 1;
      if (pthread_setschedparam(pthread_self(), SCHED_FIFO, &param) == 0) return;
      log_("cannot run the labelling thread SCHED_FIFO (needs CAP_SYS_NICE); using nice " +
           std::to_string(config_.worker_nice));
    }
    // Linux nice values are per thread (SCHED_IDLE, below, has no nice levels).
    if (config_.worker_nice != 0 && setpriority(PRIO_PROCESS, static_cast<id_t>(::gettid()), config_.worker_nice) != 0)
      log_("cannot set the labelling thread's nice value to " + std::to_string(config_.worker_nice) +
           " (a negative one needs CAP_SYS_NICE); continuing at normal priority");
    schedulePipelineThread(config_, "labelling", log_);
  }

  void labelLoop() {
    applyWorkerPolicy();
    while (auto job = queue_.pop()) {
      metrics_.setQueueDepth(queue_.size());
      update(job->id, [](api::FrameStatus& s) { s.state = api::FrameState::kLabelling; });
      const auto t0 = Clock::now();
      LabelledScan scan;
      try {
        scan = labeller_->label(job->frame);
      } catch (const Error& e) {
        fail(Stage::kLabelling, job->id, std::string("labelling failed: ") + e.what(), std::string("labelling failed: ") + e.what());
        continue;
      } catch (const std::exception& e) {
        fail(Stage::kLabelling, job->id, "labelling failed (internal error)", std::string("labelling failed: ") + e.what());
        continue;
      }
      metrics_.observeStage("label", secondsSince(t0));
      for (const auto& [stage, ms] : scan.timings.ms) metrics_.observeStage(stage, ms / 1000.0);
      metrics_.frameLabelled();
      const api::LabelSummary summary = summarise(job->frame, scan);
      update(job->id, [&](api::FrameStatus& s) { s.labels = summary; });
      labelled_.push(LabelledJob{job->id, job->origin, std::move(scan), *job->frame.pose});
    }
  }

  std::int64_t runFor(const std::string& origin) {
    const auto it = runs_.find(origin);
    if (it != runs_.end()) return it->second;
    const std::int64_t run = map_.beginRun(origin, model_id_);
    runs_[origin] = run;
    return run;
  }

  void writeLoop() {
    schedulePipelineThread(config_, "map writer", log_);
    while (auto job = labelled_.pop()) {
      const auto t0 = Clock::now();
      try {
        const bool fused = map_.integrate(runFor(job->origin), job->scan, job->pose, config_.integrate);
        metrics_.observeStage("fuse", secondsSince(t0));
        if (fused) {
          ++committed_;
          metrics_.frameFused();
        } else {
          metrics_.frameDuplicate();
        }
        update(job->id, [&](api::FrameStatus& s) {
          s.state = fused ? api::FrameState::kFused : api::FrameState::kDuplicate;
        });
      } catch (const std::exception& e) {
        fail(Stage::kFusion, job->id, "fusion into the map failed", std::string("fusion failed: ") + e.what());
      }
    }
  }

  SemanticMap& map_;
  std::unique_ptr<Labeller> labeller_;
  std::string model_id_;
  IngestConfig config_;
  api::Metrics& metrics_;
  const Log& log_;
  BoundedQueue<Job> queue_;
  BoundedQueue<LabelledJob> labelled_;
  std::vector<std::thread> workers_;
  std::thread writer_;
  std::atomic<bool> stopping_{false};
  std::atomic<std::uint64_t> next_id_{0};
  std::atomic<std::uint64_t> committed_{0};
  std::map<std::string, std::int64_t> runs_;  // writer thread only

  mutable std::mutex status_mutex_;
  std::unordered_map<std::string, api::FrameStatus> statuses_;
  std::deque<std::string> order_;
};

std::string stemOf(const std::string& path) { return std::filesystem::path(path).filename().string(); }

}  // namespace

// ---------------------------------------------------------------------------------------------

bool DaemonConfig::isValid(std::string* why) const {
  const auto fail = [&](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  if (map_path.empty()) return fail("map: a map file is required (--map)");
  if (source && !model_path) return fail("source: replaying a source needs a model (--model) to label it");
  if (ingest.queue_capacity == 0) return fail("ingest.queue_capacity must be positive");
  if (!std::isfinite(ingest.replay_speed) || ingest.replay_speed < 0) return fail("ingest.replay_speed must be >= 0");
  return http.isValid(why);
}

void applyConfigFile(const std::string& path, DaemonConfig& config) {
  std::ifstream in(path);
  if (!in) throw Error(ErrorKind::kNotFound, path, "cannot open config file");
  json root = json::parse(in, nullptr, /*allow_exceptions=*/false, /*ignore_comments=*/true);
  if (root.is_discarded()) throw Error(ErrorKind::kCorrupt, path, "not valid JSON");
  Section s(root, path);
  std::optional<std::string> map, model, source, listen;
  s.readOptionalString("map", map);
  s.readOptionalString("model", model);
  s.readOptionalString("source", source);
  s.readOptionalString("listen", listen);
  if (map) config.map_path = *map;
  if (model) config.model_path = *model;
  if (source) config.source = *source;
  if (listen) applyListen(*listen, config);
  if (const json* v = s.get("map_create")) readMapCreate(Section(*v, s.path("map_create")), config.map_create);
  if (const json* v = s.get("map_options")) readMapRuntime(Section(*v, s.path("map_options")), config.map);
  if (const json* v = s.get("ingest")) readIngest(Section(*v, s.path("ingest")), config.ingest);
  if (const json* v = s.get("http")) readHttp(Section(*v, s.path("http")), config.http);
  if (const json* v = s.get("auth")) readAuth(Section(*v, s.path("auth")), config.http.access);
  if (const json* v = s.get("limits")) readLimits(Section(*v, s.path("limits")), config.http);
  s.rejectUnknown();
}

void applyEnvironment(DaemonConfig& config) {
  const auto env = [](const char* name) -> std::optional<std::string> {
    const char* v = std::getenv(name);
    if (!v || !*v) return std::nullopt;
    return std::string(v);
  };
  if (auto v = env("SEMMAP_WRITE_TOKEN")) config.http.access.write_token = *v;
  if (auto v = env("SEMMAP_READ_TOKEN")) config.http.access.read_token = *v;
  if (auto v = env("SEMMAP_READS_OPEN")) {
    if (*v != "0" && *v != "1") badConfig("SEMMAP_READS_OPEN", "must be 0 or 1");
    config.http.access.reads_open = *v == "1";
  }
  if (auto v = env("SEMMAP_LISTEN")) applyListen(*v, config);
}

void applyListen(const std::string& listen, DaemonConfig& config) {
  const auto colon = listen.rfind(':');
  if (colon == std::string::npos || colon == 0 || colon + 1 == listen.size())
    badConfig("listen", "expected HOST:PORT, e.g. 127.0.0.1:8080, got '" + listen + "'");
  std::string host = listen.substr(0, colon);
  if (host.size() > 2 && host.front() == '[' && host.back() == ']') host = host.substr(1, host.size() - 2);
  const std::string port_text = listen.substr(colon + 1);
  int port = -1;
  try {
    std::size_t used = 0;
    port = std::stoi(port_text, &used);
    if (used != port_text.size()) port = -1;
  } catch (const std::exception&) {
    port = -1;
  }
  if (port < 0 || port > 65535) badConfig("listen", "port must be 0..65535, got '" + port_text + "'");
  config.http.host = host;
  config.http.port = port;
}

struct Daemon::Impl {
  Impl(DaemonConfig config_in, LogFn log_fn) : config(std::move(config_in)), log(std::move(log_fn)) {
    std::string why;
    if (!config.isValid(&why)) throw Error(ErrorKind::kInvalidArgument, "config", why);
    loadModel();
    openSourceIfAny();
    openMap();
    if (model) {
      ingest = std::make_unique<Ingest>(*map, model, model_id, config.ingest, metrics, log);
    }
    if (config.http.web_dir.empty()) config.http.web_dir = api::defaultWebDir();
    api = std::make_unique<api::ApiServer>(*map, metrics, ingest.get(), config.http,
                                           [this](const std::string& line) { log(line); });
    port = api->bind();
  }

  DaemonConfig config;
  Log log;
  api::Metrics metrics;
  std::shared_ptr<const Model> model;
  std::string model_id;
  std::unique_ptr<FrameSource> source;
  std::string source_identity;  // the run --source's frames are fused into (sourceIdentity)
  std::int64_t source_run = 0;
  std::unique_ptr<SemanticMap> map;
  std::unique_ptr<Ingest> ingest;
  std::unique_ptr<api::ApiServer> api;
  int port = -1;

  std::mutex stop_mutex;
  std::condition_variable stop_cv;
  bool stop_requested = false;

  void loadModel() {
    if (!config.model_path) return;
    std::ifstream in(*config.model_path, std::ios::binary);
    if (!in) throw Error(ErrorKind::kNotFound, *config.model_path, "cannot open model file");
    model = std::make_shared<const Model>(Model::read(in, *config.model_path));
    model_id = stemOf(*config.model_path);
    if (!model->provenance().created_utc.empty()) model_id += "@" + model->provenance().created_utc;
  }

  void openSourceIfAny() {
    if (!config.source) return;
    source = openSource(*config.source);
    log("source " + *config.source + ": " + source->info().format + ", " + std::to_string(source->size()) + " frames");
  }

  void openMap() {
    MapOptions options;
    options.resolution_m = config.map_create.resolution_m;
    options.tile_size_m = config.map_create.tile_size_m;
    options.memory_budget_bytes = config.map.memory_budget_mb << 20;
    options.sqlite_mmap_bytes = config.map.sqlite_mmap_mb << 20;
    options.flush_every_frames = config.map.flush_every_frames;
    options.model_id = model_id;
    options.on_warning = [this](const std::string& message) { log("map: " + message); };
    const bool exists = std::filesystem::exists(config.map_path);
    if (!exists) {
      std::optional<GeoPoint> origin = config.map_create.origin;
      if (!origin && source) origin = source->info().geo_origin;
      if (!origin)
        throw Error(ErrorKind::kInvalidArgument, config.map_path,
                    "map does not exist; to create it give map_create.origin in the config or a georeferenced --source");
      options.origin = *origin;
    }
    map = SemanticMap::open(config.map_path, options, model ? model->classes() : ClassSet::defaultSet());
    if (model && !(map->classes() == model->classes()))
      throw Error(ErrorKind::kConflict, config.map_path, "the map's class set differs from the model's");
    const MapInfo info = map->info();
    log(std::string(exists ? "opened" : "created") + " map " + config.map_path + ": " + std::to_string(info.frames) +
        " frames, " + std::to_string(info.voxels) + " voxels");
    if (source && model) {
      source_identity = sourceIdentity(*config.source);
      source_run = map->beginRun(source_identity, model_id);
    }
    warmUp(info);
  }

  /// Loads tiles (and their query indexes) before serving, centre of the map first, within
  /// the time budget, so that the first queries are as fast as the later ones.
  /// Visits the stored tiles themselves, never a grid over the map's bounds: a map whose
  /// frames lie hundreds of km apart costs its tiles, not the area between them.
  void warmUp(const MapInfo& info) {
    if (config.map.warm_up_s <= 0 || info.bounds_enu.isEmpty()) return;
    const auto t0 = Clock::now();
    std::vector<Eigen::AlignedBox3d> boxes = map->tileBounds();
    const Eigen::Vector3d centre = info.bounds_enu.center();
    std::sort(boxes.begin(), boxes.end(), [&](const auto& a, const auto& b) {
      return (a.center() - centre).squaredNorm() < (b.center() - centre).squaredNorm();
    });
    std::size_t warmed = 0, voxels = 0;
    for (const auto& box : boxes) {
      if (secondsSince(t0) > config.map.warm_up_s) break;
      map->forEachVoxel(box, [&](const MapVoxel&) { ++voxels; });
      ++warmed;
    }
    log("warmed " + std::to_string(warmed) + " of " + std::to_string(boxes.size()) + " tile areas (" +
        std::to_string(voxels) + " voxels) in " + std::to_string(secondsSince(t0)) + " s");
  }

  bool waitForStop(Clock::time_point until) {
    std::unique_lock lock(stop_mutex);
    return stop_cv.wait_until(lock, until, [&] { return stop_requested; });
  }

  /// Replays the source at its recorded rate (scaled by replay_speed), as a live sensor.
  void feedSource() {
    const double speed = config.ingest.replay_speed;
    const auto start = Clock::now();
    std::optional<std::int64_t> first_stamp;
    std::int64_t last_stamp = 0, pass_offset_ns = 0;
    std::size_t fed = 0, read = 0, known = 0;
    for (int pass = 0;; ++pass) {
      for (std::size_t i = 0; i < source->size(); ++i) {
        Frame frame;
        try {
          // A frame the map already holds (an earlier run of this daemon or `semmap ingest` of
          // the same source) is neither loaded nor labelled again.
          if (map->hasFrame(source_run, source->stamp(i) + pass_offset_ns)) {
            ++known;
            continue;
          }
          frame = source->frame(i);
        } catch (const std::exception& e) {
          log("source frame " + std::to_string(i) + " skipped: " + e.what());
          metrics.frameDropped("source_error");
          continue;
        }
        ++read;
        if (pass == 0) last_stamp = std::max(last_stamp, frame.stamp_ns);
        frame.stamp_ns += pass_offset_ns;
        if (!first_stamp) first_stamp = frame.stamp_ns;
        if (speed > 0) {
          const double offset_s = static_cast<double>(frame.stamp_ns - *first_stamp) * 1e-9 / speed;
          const auto due = start + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(offset_s));
          if (waitForStop(due)) return;
        } else if (waitForStop(Clock::now())) {
          return;
        }
        const auto result = ingest->enqueue(std::move(frame), source_identity, /*wait_for_space=*/speed == 0);
        if (result.accepted) ++fed;
      }
      if (!config.ingest.loop_source || read == 0) break;
      // Next pass: continue the clock one mean frame period after this pass's last frame.
      const std::int64_t span = last_stamp - *first_stamp;  // first_stamp is from pass 0
      const std::int64_t period = source->size() > 1 ? span / static_cast<std::int64_t>(source->size() - 1) : 100'000'000;
      pass_offset_ns += span + std::max<std::int64_t>(period, 1);
    }
    log("source finished: " + std::to_string(fed) + " of " + std::to_string(read) + " frames queued" +
        (known > 0 ? ", " + std::to_string(known) + " already in the map" : std::string()));
  }

  int run() {
    log("listening on http://" + config.http.host + ":" + std::to_string(port) + " (" +
        (ingest ? "ingest enabled" : "read-only: no model") + ")");
    if (ingest) ingest->start();
    if (ingest && config.http.connection.max_requests_per_s <= 0)
      log("note: queries are not rate-capped, so a query flood can take the CPU labelling needs (frames are "
          "then dropped and counted); on a small machine that maps and serves set http.max_requests_per_s, "
          "e.g. data/configs/robot-2core.json (docs/api.md)");
    std::thread http_thread([this] {
      nameThisThread("semmap-accept");
      api->run();
    });
    std::thread feeder;
    if (source && ingest) feeder = std::thread([this] {
      nameThisThread("semmap-feed");
      schedulePipelineThread(config.ingest, "feeder", log);
      feedSource();
    });

    waitForStopGoverningRate();
    log("stopping: no new connections or frames; finishing requests and frames in hand");
    if (feeder.joinable()) feeder.join();
    api->stop();
    http_thread.join();
    std::uint64_t committed = 0;
    if (ingest) {
      ingest->stopAndDrain();
      committed = ingest->committed();
    }
    try {
      map->flush();
    } catch (const std::exception& e) {
      // Every committed frame is durable; only the tiles written from them are not.
      log(std::string("stopping: the map's tiles could not be written (they are rebuilt from the stored frames on "
                      "the next start): ") + e.what());
      throw;
    }
    const MapInfo info = map->info();
    log("stopped: " + std::to_string(committed) + " frames committed this session (" +
        std::to_string(metrics.framesDropped()) + " dropped); map holds " + std::to_string(info.frames) + " frames");
    return 0;
  }

  /// Waits for requestStop(). Meanwhile, with an adaptive cap (http.min_requests_per_s) and a
  /// pipeline, adjusts the query-rate cap twice a second to what the pipeline leaves
  /// (api/rate_governor.hpp).
  void waitForStopGoverningRate() {
    const auto& c = config.http.connection;
    std::optional<api::RateGovernor> governor;
    if (api->requestRateCap() && ingest && c.min_requests_per_s > 0) {
      governor.emplace(api::RateGovernorOptions{.min_per_s = c.min_requests_per_s, .max_per_s = c.max_requests_per_s});
      log("query cap adapts between " + std::to_string(static_cast<long>(c.min_requests_per_s)) + " and " +
          std::to_string(static_cast<long>(c.max_requests_per_s)) + " requests/s to what labelling leaves");
    }
    const auto stopping = [&] { return stop_requested; };
    std::unique_lock lock(stop_mutex);
    if (!governor) {
      stop_cv.wait(lock, stopping);
      return;
    }
    while (!stop_cv.wait_for(lock, kRateGovernorPeriod, stopping)) {
      api->setRequestRateCap(
          governor->update({metrics.framesDropped("queue_full"), metrics.queueDepth(), metrics.queueCapacity()}));
    }
  }

  /// The governor's control period: a frame is 100 ms at 10 Hz, so half a second sees a queue
  /// growing before it overflows (bench/http/run.sh, README "Measured").
  static constexpr std::chrono::milliseconds kRateGovernorPeriod{500};

  void requestStop() {
    std::lock_guard lock(stop_mutex);
    stop_requested = true;
    stop_cv.notify_all();
  }
};

Daemon::Daemon(DaemonConfig config, LogFn log) : impl_(std::make_unique<Impl>(std::move(config), std::move(log))) {}
Daemon::~Daemon() = default;
int Daemon::port() const { return impl_->port; }
int Daemon::run() { return impl_->run(); }
void Daemon::requestStop() { impl_->requestStop(); }
api::Metrics& Daemon::metrics() { return impl_->metrics; }
void Daemon::setDriftScore(double score) { impl_->metrics.setDriftScore(score); }

// ---------------------------------------------------------------------------------------------

namespace {

std::string utcNow() {
  const auto now = std::chrono::system_clock::now();
  const std::time_t t = std::chrono::system_clock::to_time_t(now);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

}  // namespace

int runDaemonCommand(const std::vector<std::string>& args, const std::string& program) {
  cli::ArgParser parser(program,
                        "Serve a semantic map over HTTP and keep mapping: frames from --source (replayed at "
                        "their recorded rate) and frames POSTed by robots are labelled and fused live.");
  parser.option("--map", "DB", "map file (SQLite); created when missing")
      .option("--model", "M", "model file (.smm); without it the map is served read-only")
      .option("--source", "PATH", "dataset, semmap log or sim: URI to map live, e.g. 'sim:street?frames=200'")
      .option("--config", "FILE", "JSON configuration (docs/api.md, \"Configuration\")")
      .option("--listen", "HOST:PORT", "address to serve on", "127.0.0.1:8080")
      .epilog(
          "Environment: SEMMAP_WRITE_TOKEN (bearer token for POST /v1/frames), SEMMAP_READ_TOKEN,\n"
          "SEMMAP_READS_OPEN=0|1, SEMMAP_LISTEN. Precedence: defaults < --config < environment < flags.\n"
          "SIGTERM / SIGINT: stop accepting, commit every accepted frame, exit 0.\n"
          "Example:\n"
          "  SEMMAP_WRITE_TOKEN=$(openssl rand -hex 16) semmapd --map city.db --model models/default.smm \\\n"
          "      --source 'sim:street?frames=600'");
  if (!parser.parse(args)) return 0;

  DaemonConfig config;
  if (auto file = parser.maybe("--config")) applyConfigFile(*file, config);
  applyEnvironment(config);
  if (parser.has("--listen")) applyListen(parser.get("--listen"), config);
  if (auto v = parser.maybe("--map")) config.map_path = *v;
  if (auto v = parser.maybe("--model")) config.model_path = *v;
  if (auto v = parser.maybe("--source")) config.source = *v;
  if (config.map_path.empty()) throw cli::UsageError("--map DB is required");

  // Signals go to one thread that sigwait()s: block them before any other thread exists.
  sigset_t stop_signals;
  sigemptyset(&stop_signals);
  sigaddset(&stop_signals, SIGTERM);
  sigaddset(&stop_signals, SIGINT);
  pthread_sigmask(SIG_BLOCK, &stop_signals, nullptr);

  std::mutex log_mutex;
  const auto log = [&log_mutex, program](const std::string& line) {
    std::lock_guard lock(log_mutex);
    std::cerr << utcNow() << " " << program << ": " << line << std::endl;
  };
  Daemon daemon(std::move(config), log);

  std::atomic<bool> finished{false};
  std::thread signal_thread([&] {
    int sig = 0;
    while (!finished) {
      timespec wait{0, 200'000'000};
      sig = sigtimedwait(&stop_signals, nullptr, &wait);
      if (sig == SIGTERM || sig == SIGINT) {
        log(std::string("received ") + (sig == SIGTERM ? "SIGTERM" : "SIGINT"));
        daemon.requestStop();
        return;
      }
    }
  });
  // The signal thread is joined on every way out of run(), an error (a full disk failing the
  // last flush, say) included: that error then reaches main() and is printed.
  struct JoinSignalThread {
    std::atomic<bool>& finished;
    std::thread& thread;
    ~JoinSignalThread() {
      finished = true;
      if (thread.joinable()) thread.join();
    }
  } join_signal_thread{finished, signal_thread};
  return daemon.run();
}

LabellerOptions ingestLabellerOptions(const IngestConfig& config, const Model& model) {
  LabellerOptions options;
  options.threads = config.labeller_threads;
  options.overrideSegmentation(model.segmentation(), config.segment_k > 0 ? std::optional<double>(config.segment_k) : std::nullopt,
                               config.segment_min_px > 0 ? std::optional<int>(config.segment_min_px) : std::nullopt);
  return options;
}

}  // namespace semmap::daemon

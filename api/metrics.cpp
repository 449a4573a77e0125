#include "api/metrics.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <memory>
#include <optional>
#include <sstream>

namespace semmap::api {
namespace {

// HTTP answers of this server take 10 µs .. seconds; frame stages take milliseconds .. seconds.
const std::vector<double> kRequestBuckets_s = {0.0001, 0.00025, 0.0005, 0.001, 0.0025, 0.005,
                                               0.01,   0.025,   0.05,   0.1,   0.25,   0.5,  1, 2.5};
const std::vector<double> kStageBuckets_s = {0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1,
                                             0.25,  0.5,    1,     2.5,  5,     10};

std::string number(double v) {
  if (std::isnan(v)) return "NaN";
  if (std::isinf(v)) return v > 0 ? "+Inf" : "-Inf";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.9g", v);
  return buf;
}

/// utime + stime [s] from a /proc/.../stat line. The command name (field 2) is in parentheses
/// and may hold spaces or ')': the fields counted from the last ')' are unambiguous.
std::optional<double> cpuSecondsOfStat(const std::string& line) {
  const auto close = line.rfind(')');
  if (close == std::string::npos) return std::nullopt;
  std::istringstream rest(line.substr(close + 1));
  std::string field;
  double utime = 0, stime = 0;
  // After ')': state (field 3) ... utime is field 14, stime 15.
  for (int i = 3; i <= 15 && rest >> field; ++i) {
    if (i == 14) utime = std::strtod(field.c_str(), nullptr);
    if (i == 15) stime = std::strtod(field.c_str(), nullptr);
  }
  if (!rest) return std::nullopt;
  const long ticks = ::sysconf(_SC_CLK_TCK);
  return (utime + stime) / static_cast<double>(ticks > 0 ? ticks : 100);
}

std::string firstLine(const std::filesystem::path& p) {
  std::ifstream in(p);
  std::string line;
  std::getline(in, line);
  return line;
}

/// Label values come from our own code (route patterns, stage names), but escape anyway.
std::string escapeLabel(std::string_view v) {
  std::string out;
  for (char c : v) {
    if (c == '\\' || c == '"') out += '\\';
    if (c == '\n') {
      out += "\\n";
      continue;
    }
    out += c;
  }
  return out;
}

void header(std::string& out, const char* name, const char* type, const char* help) {
  out += "# HELP ";
  out += name;
  out += ' ';
  out += help;
  out += "\n# TYPE ";
  out += name;
  out += ' ';
  out += type;
  out += '\n';
}

void sample(std::string& out, const std::string& name, const std::string& labels, double value) {
  out += name;
  if (!labels.empty()) out += "{" + labels + "}";
  out += ' ';
  out += number(value);
  out += '\n';
}

}  // namespace

Histogram::Histogram(std::vector<double> upper_bounds_s)
    : bounds_(std::move(upper_bounds_s)), counts_(new std::atomic<std::uint64_t>[bounds_.size() + 1]) {
  for (std::size_t i = 0; i <= bounds_.size(); ++i) counts_[i].store(0, std::memory_order_relaxed);
}

void Histogram::observe(double seconds) {
  std::size_t i = 0;
  while (i < bounds_.size() && seconds > bounds_[i]) ++i;
  counts_[i].fetch_add(1, std::memory_order_relaxed);
  const double ns = std::max(0.0, seconds) * 1e9;
  sum_ns_.fetch_add(static_cast<std::uint64_t>(std::min(ns, 1.8e19)), std::memory_order_relaxed);
}

void Histogram::render(std::string& out, const std::string& name, const std::string& labels) const {
  const std::string prefix = labels.empty() ? "" : labels + ",";
  std::uint64_t cumulative = 0;
  for (std::size_t i = 0; i <= bounds_.size(); ++i) {
    cumulative += counts_[i].load(std::memory_order_relaxed);
    const std::string le = i < bounds_.size() ? number(bounds_[i]) : "+Inf";
    sample(out, name + "_bucket", prefix + "le=\"" + le + "\"", static_cast<double>(cumulative));
  }
  // The count is the +Inf bucket as rendered, so the two always agree within one scrape.
  sample(out, name + "_sum", labels, static_cast<double>(sum_ns_.load(std::memory_order_relaxed)) * 1e-9);
  sample(out, name + "_count", labels, static_cast<double>(cumulative));
}

RouteMetrics::RouteMetrics(const std::vector<double>& bounds_s)
    : latency_{Histogram(bounds_s), Histogram(bounds_s), Histogram(bounds_s)} {}

void RouteMetrics::observe(int status, double seconds) {
  const int s = std::clamp(status, kMinStatus, kMaxStatus);
  by_status_[static_cast<std::size_t>(s - kMinStatus)].fetch_add(1, std::memory_order_relaxed);
  latency_[s >= 500 ? 2 : (s >= 400 ? 1 : 0)].observe(seconds);
}

Metrics::Metrics()
    : drift_bits_(std::bit_cast<std::uint64_t>(std::numeric_limits<double>::quiet_NaN())),
      rate_cap_bits_(std::bit_cast<std::uint64_t>(std::numeric_limits<double>::quiet_NaN())) {}

void Metrics::frameDropped(std::string_view reason) {
  std::lock_guard lock(mutex_);
  auto it = dropped_.find(reason);
  if (it == dropped_.end()) it = dropped_.emplace(std::string(reason), 0).first;
  ++it->second;
}

std::uint64_t Metrics::framesDropped() const {
  std::lock_guard lock(mutex_);
  std::uint64_t n = 0;
  for (const auto& [reason, count] : dropped_) n += count;
  return n;
}

std::uint64_t Metrics::framesDropped(std::string_view reason) const {
  std::lock_guard lock(mutex_);
  const auto it = dropped_.find(reason);
  return it == dropped_.end() ? 0 : it->second;
}

void Metrics::setRequestRateCap(double per_s) { rate_cap_bits_.store(std::bit_cast<std::uint64_t>(per_s)); }

double Metrics::requestRateCap() const { return std::bit_cast<double>(rate_cap_bits_.load()); }

void Metrics::observeStage(std::string_view stage, double seconds) {
  Histogram* h = nullptr;
  {
    std::lock_guard lock(mutex_);
    auto it = stages_.find(stage);
    if (it == stages_.end()) it = stages_.emplace(std::string(stage), std::make_unique<Histogram>(kStageBuckets_s)).first;
    h = it->second.get();
  }
  h->observe(seconds);  // entries are never erased, so the pointer stays valid
}

RouteMetrics& Metrics::route(std::string_view route) {
  std::lock_guard lock(mutex_);
  auto it = routes_.find(route);
  if (it == routes_.end()) it = routes_.emplace(std::string(route), std::make_unique<RouteMetrics>(kRequestBuckets_s)).first;
  return *it->second;  // entries are never erased
}

void Metrics::observeRequest(std::string_view name, int status, double seconds) { route(name).observe(status, seconds); }

void Metrics::requestRejected(std::string_view reason) {
  std::lock_guard lock(mutex_);
  auto it = rejected_.find(reason);
  if (it == rejected_.end()) it = rejected_.emplace(std::string(reason), 0).first;
  ++it->second;
}

void Metrics::setDriftScore(double score) { drift_bits_.store(std::bit_cast<std::uint64_t>(score)); }

double Metrics::driftScore() const { return std::bit_cast<double>(drift_bits_.load()); }

std::map<std::string, double> threadCpuSecondsByName() {
  std::map<std::string, double> by_name;
  std::error_code ec;
  for (const auto& task : std::filesystem::directory_iterator("/proc/self/task", ec)) {
    const std::string name = firstLine(task.path() / "comm");
    const auto seconds = cpuSecondsOfStat(firstLine(task.path() / "stat"));
    if (!name.empty() && seconds) by_name[name] += *seconds;  // a thread may exit meanwhile
  }
  return by_name;
}

double processCpuSeconds() {
  return cpuSecondsOfStat(firstLine("/proc/self/stat")).value_or(std::numeric_limits<double>::quiet_NaN());
}

namespace {

void dropBefore(std::deque<Metrics::Clock::time_point>& events, Metrics::Clock::time_point cutoff) {
  while (!events.empty() && events.front() < cutoff) events.pop_front();
}

void keepRecent(std::deque<std::string>& outcomes, std::string outcome) {
  outcomes.push_back(std::move(outcome));
  if (outcomes.size() > Metrics::kRecentFrames) outcomes.pop_front();
}

}  // namespace

void Metrics::frameInAt(Clock::time_point now) {
  frames_in_.fetch_add(1, std::memory_order_relaxed);
  std::lock_guard lock(mutex_);
  if (!first_arrival_) first_arrival_ = now;
  arrivals_.push_back(now);
  dropBefore(arrivals_, now - kRateWindow);
}

void Metrics::frameDoneAt(Clock::time_point now, bool fused) {
  if (fused) frames_fused_.fetch_add(1, std::memory_order_relaxed);
  std::lock_guard lock(mutex_);
  done_.push_back(now);
  dropBefore(done_, now - kRateWindow);
  keepRecent(outcomes_, "");
}

void Metrics::fusionFailed(std::string_view reason) {
  frames_failed_.fetch_add(1, std::memory_order_relaxed);
  std::lock_guard lock(mutex_);
  keepRecent(outcomes_, reason.empty() ? std::string("unknown error") : std::string(reason));
}

PipelineHealth Metrics::pipelineHealthAt(Clock::time_point now) const {
  PipelineHealth h;
  std::lock_guard lock(mutex_);
  h.recent_frames = outcomes_.size();
  for (const auto& o : outcomes_)
    if (!o.empty()) {
      ++h.recent_failures;
      h.last_failure = o;
    }
  const auto cutoff = now - kRateWindow;
  const auto count = [&](const std::deque<Clock::time_point>& events) {
    return static_cast<double>(std::count_if(events.begin(), events.end(), [&](auto t) { return t >= cutoff; }));
  };
  // Rates over the window, or over the time since the first frame while it is shorter.
  const double span_s = first_arrival_
                            ? std::clamp(std::chrono::duration<double>(now - *first_arrival_).count(), 1.0,
                                         std::chrono::duration<double>(kRateWindow).count())
                            : 1.0;
  h.arriving_per_s = count(arrivals_) / span_s;
  h.done_per_s = count(done_) / span_s;
  const bool full_window = first_arrival_ && now - *first_arrival_ >= kRateWindow;
  h.behind = full_window && h.arriving_per_s > 0 && h.done_per_s < 0.9 * h.arriving_per_s;
  return h;
}

std::string Metrics::renderPrometheus() const {
  std::string out;
  out.reserve(8192);
  const auto counter = [&](const char* name, const char* help, std::uint64_t v) {
    header(out, name, "counter", help);
    sample(out, name, "", static_cast<double>(v));
  };
  counter("semmap_frames_in_total", "Frames received from the live source or over HTTP.", frames_in_.load());
  counter("semmap_frames_labelled_total", "Frames labelled by the pipeline.", frames_labelled_.load());
  counter("semmap_frames_fused_total", "Frames fused and committed to the map.", frames_fused_.load());
  counter("semmap_frames_failed_total", "Frames whose labelling or fusion failed.", frames_failed_.load());
  header(out, "semmap_queue_depth", "gauge", "Frames waiting for a labelling worker.");
  sample(out, "semmap_queue_depth", "", static_cast<double>(queue_depth_.load()));
  header(out, "semmap_queue_capacity", "gauge", "Bound of the frame queue (back-pressure beyond it).");
  sample(out, "semmap_queue_capacity", "", static_cast<double>(queue_capacity_.load()));
  header(out, "semmap_calibration_drift_score", "gauge",
         "Camera-lidar calibration drift score from the drift check (NaN until measured).");
  sample(out, "semmap_calibration_drift_score", "", driftScore());
  if (const double cap = requestRateCap(); !std::isnan(cap)) {
    header(out, "semmap_http_request_rate_cap", "gauge",
           "Requests per second the server starts at most now (http.max_requests_per_s; lowered while the "
           "pipeline falls behind when http.min_requests_per_s is set).");
    sample(out, "semmap_http_request_rate_cap", "", cap);
  }
  const PipelineHealth pipeline = pipelineHealth();
  header(out, "semmap_frames_arriving_per_second", "gauge",
         "Frames offered by the live source or over HTTP (accepted or dropped) per second, last 10 s.");
  sample(out, "semmap_frames_arriving_per_second", "", pipeline.arriving_per_s);
  header(out, "semmap_frames_done_per_second", "gauge",
         "Frames fused into the map (or found already there) per second, last 10 s.");
  sample(out, "semmap_frames_done_per_second", "", pipeline.done_per_s);
  header(out, "semmap_pipeline_behind", "gauge",
         "1 while frames arrive faster than the pipeline fuses them (done < 90 % of arriving over 10 s).");
  sample(out, "semmap_pipeline_behind", "", pipeline.behind ? 1 : 0);
  header(out, "semmap_recent_fusion_failures", "gauge", "Failed attempts among the last 32 to fuse a frame into the map.");
  sample(out, "semmap_recent_fusion_failures", "", static_cast<double>(pipeline.recent_failures));
  header(out, "process_cpu_seconds_total", "counter", "User and system CPU time of the process.");
  sample(out, "process_cpu_seconds_total", "", processCpuSeconds());
  header(out, "semmap_thread_cpu_seconds", "gauge",
         "User and system CPU time of the live threads, by thread name (semmap-http, semmap-label, "
         "semmap-write, semmap-feed, ...).");
  for (const auto& [name, seconds] : threadCpuSecondsByName())
    sample(out, "semmap_thread_cpu_seconds", "thread=\"" + escapeLabel(name) + "\"", seconds);

  std::lock_guard lock(mutex_);
  header(out, "semmap_frames_dropped_total", "counter", "Frames refused or discarded, by reason.");
  if (dropped_.empty()) sample(out, "semmap_frames_dropped_total", "reason=\"queue_full\"", 0);
  for (const auto& [reason, n] : dropped_)
    sample(out, "semmap_frames_dropped_total", "reason=\"" + escapeLabel(reason) + "\"", static_cast<double>(n));
  header(out, "semmap_stage_duration_seconds", "histogram", "Wall time per pipeline stage.");
  for (const auto& [stage, h] : stages_) h->render(out, "semmap_stage_duration_seconds", "stage=\"" + escapeLabel(stage) + "\"");
  header(out, "semmap_http_requests_total", "counter", "HTTP requests answered, by route pattern and status.");
  for (const auto& [route, r] : routes_)
    for (std::size_t i = 0; i < r->by_status_.size(); ++i)
      if (const std::uint64_t n = r->by_status_[i].load(std::memory_order_relaxed); n > 0)
        sample(out, "semmap_http_requests_total",
               "route=\"" + escapeLabel(route) + "\",status=\"" + std::to_string(RouteMetrics::kMinStatus + static_cast<int>(i)) +
                   "\"",
               static_cast<double>(n));
  header(out, "semmap_http_request_duration_seconds", "histogram",
         "Time from routing to response ready, by route pattern and status class.");
  for (const auto& [route, r] : routes_)
    for (std::size_t c = 0; c < r->latency_.size(); ++c)
      r->latency_[c].render(out, "semmap_http_request_duration_seconds",
                            "route=\"" + escapeLabel(route) + "\",status=\"" + RouteMetrics::kClassNames[c] + "\"");
  header(out, "semmap_http_rejected_total", "counter",
         "Requests refused by the connection guard before routing, by reason.");
  for (const auto& [reason, n] : rejected_)
    sample(out, "semmap_http_rejected_total", "reason=\"" + escapeLabel(reason) + "\"", static_cast<double>(n));
  return out;
}

}  // namespace semmap::api

#pragma once
// semmapd: the live semantic-mapping server.
//
//   source feeder ──▶ bounded frame queue ──▶ labelling workers ──▶ single map writer
//   POST /v1/frames ─┘   (full: refuse + count)   (Labeller::label)     (SemanticMap::integrate)
//   HTTP readers ─────────────────────────────────────────────── queries on the same map ──┘
//
// Frames from `--source` (any driver, log or `sim:` scene) are replayed at their recorded rate,
// as a live sensor would deliver them; robots may push frames over HTTP as well. Labelling
// runs on worker threads, one writer fuses and commits each frame in its own transaction, and
// HTTP queries read the map concurrently, so a query never waits for a frame to be labelled.
// When the queue is full a frame is refused (HTTP 503 + Retry-After) or, from the live source,
// dropped; both are counted in /metrics.
//
// SIGTERM / SIGINT: stop accepting connections and frames, let requests in flight finish,
// label and commit every frame already accepted (the queue is bounded, so this is bounded),
// flush the map and exit 0. A frame answered 202 is therefore in the map after a clean stop;
// GET /v1/frames/{id} says "fused" once it is committed and survives even a SIGKILL.
//
// Configuration: defaults < JSON config file (--config) < environment < command-line flags.
// Every key is documented in docs/api.md ("Configuration"); unknown keys are errors.
#include <cstddef>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "api/metrics.hpp"
#include "api/server.hpp"
#include "mapstore/semantic_map.hpp"
#include "pipeline/geo.hpp"
#include "pipeline/labeller_options.hpp"
#include "pipeline/model.hpp"

namespace semmap::daemon {

struct IngestConfig {
  /// Frames waiting for a worker; beyond: refused / dropped. The live source may fill all but
  /// a quarter of it (at least one slot), which is kept for frames pushed over HTTP.
  std::size_t queue_capacity = 8;
  int workers = 1;                  // labelling threads (each labels one frame at a time)
  int labeller_threads = 2;         // threads inside one Labeller::label call
  /// Nice value of the labelling threads (−20..19; below 0 needs CAP_SYS_NICE). 0, the
  /// default, shares the CPU fairly with the HTTP threads: a mapping server's first job is to
  /// keep up with its sensor (under a 16-connection query flood on 2 cores it labels ~80 % of
  /// frames, p99 ~7 ms; nice 10 labels ~25 %, p99 ~6 ms — README "Measured"). To serve a
  /// fixed query rate *and* every frame, cap the rate (http.max_requests_per_s) instead.
  int worker_nice = 0;
  /// Time slice the fair scheduler (EEVDF, Linux ≥ 6.12, sched_setattr's sched_runtime) gives
  /// the pipeline threads — labelling, map writer, source feeder — [ms]; 0 = the kernel's default
  /// (0.75 ms × (1 + log₂ cores): 1.4 ms read on this 2-core VM). A query that wakes while both cores run pipeline work waits up to a slice, so
  /// a short slice (0.1–0.5) cuts the queries' tail latency while frames are mapped, for a little
  /// more switching (README "Measured", docs/api.md). Range 0 or 0.1..100.
  double worker_slice_ms = 0.0;
  /// "nice": the labelling threads run under the normal scheduler at worker_nice. "fifo": they
  /// run SCHED_FIFO (priority 1, needs CAP_SYS_NICE or RLIMIT_RTPRIO; falls back to "nice"
  /// with a log line): labelling then owns the core it runs on and can no longer be starved by
  /// a flood of queries, while queries keep every other core and never wait behind it. With
  /// labeller_threads = 1 that keeps ingest at its rate and queries fast on a 2-core machine
  /// (bench/http/run.sh, README "Measured"). "idle": the labelling threads, the map writer
  /// and the source feeder run SCHED_IDLE (no privilege needed): queries always come first —
  /// a query thread that wakes preempts pipeline work at once instead of waiting up to a
  /// scheduler tick (4 ms at HZ=250) — and the pipeline runs on the CPU time queries leave.
  /// For a server that must keep a query latency *and* map: with http.max_requests_per_s
  /// below what the cores serve, the pipeline still gets its CPU (docs/api.md); without a cap
  /// a query flood starves it (frames are dropped and counted). worker_nice and
  /// worker_slice_ms do not apply then.
  std::string worker_policy = "nice";
  /// Replay speed of --source relative to its recorded stamps: 1 = real time (a live sensor),
  /// 2 = twice as fast, 0 = as fast as the pipeline takes frames (no frame is dropped: the
  /// feeder waits for queue space instead).
  double replay_speed = 1.0;
  /// Replay --source again and again (stamps shifted by the source's duration each pass, so
  /// every pass adds new frames): a robot driving the same loop; soak tests and benchmarks.
  bool loop_source = false;
  std::size_t status_history = 10000;  // frame statuses remembered for GET /v1/frames/{id}
  /// The vote's image segmentation (FH k, minimum segment [px at half scale]); 0 = the model's,
  /// chosen in training. A finer minimum (20) labels held-out data better at ~40 % more time a
  /// frame (docs/pipeline.md): for machines with cores to spare.
  double segment_k = 0.0;
  int segment_min_px = 0;
  IntegrateOptions integrate;
};

/// The Labeller options ingest runs with: labeller_threads, and the segmentation of
/// segment_k / segment_min_px where set (the model's otherwise).
LabellerOptions ingestLabellerOptions(const IngestConfig& config, const Model& model);

/// Fixed when a map is created (an existing map keeps its own).
struct MapCreateConfig {
  /// Geodetic origin of a new map. Unset: the source's ENU origin (its first GPS fix).
  std::optional<GeoPoint> origin;
  double resolution_m = 0.1;
  double tile_size_m = 64.0;
};

/// How this process uses the map.
struct MapRuntimeConfig {
  std::size_t memory_budget_mb = 512;  // LRU budget of loaded tiles
  /// The map writer reads the file through a memory map of up to this size (MapOptions::
  /// sqlite_mmap_bytes): ~6 ms less CPU per fused frame on a busy street, for RSS that counts
  /// the mapped page cache. 0 = off (default).
  std::size_t sqlite_mmap_mb = 0;
  /// Tiles are written back every this many fused frames (frames themselves are committed one
  /// by one, and a clean stop flushes). The write-back holds the map's exclusive lock for
  /// about a second on a 1 km map (measured, docs/api.md), so a live server flushes rarely:
  /// the price is a longer replay of unflushed frames when a tile is loaded after a crash.
  std::size_t flush_every_frames = 500;
  /// Before serving, load tiles (nearest the map's centre first) for up to this long, so the
  /// first queries do not pay for loading them. 0 = load lazily.
  double warm_up_s = 30.0;
};

struct DaemonConfig {
  std::string map_path;                  // --map (required)
  std::optional<std::string> model_path; // --model; without it the server is read-only
  std::optional<std::string> source;     // --source: dataset path, log or sim: URI
  MapCreateConfig map_create;
  MapRuntimeConfig map;
  IngestConfig ingest;
  api::ApiOptions http;                  // host / port from --listen

  bool isValid(std::string* why = nullptr) const;
};

/// Reads a JSON config file into `config` (only the keys present change). Throws
/// semmap::Error naming the file and key on unknown keys, wrong types or bad values.
void applyConfigFile(const std::string& path, DaemonConfig& config);
/// SEMMAP_WRITE_TOKEN, SEMMAP_READ_TOKEN, SEMMAP_READS_OPEN (0/1), SEMMAP_LISTEN.
void applyEnvironment(DaemonConfig& config);
/// "HOST:PORT" → http.host / http.port. Throws Error(kInvalidArgument, "listen").
void applyListen(const std::string& listen, DaemonConfig& config);

class Daemon {
 public:
  /// Logs one line (server-side only; library code never prints).
  using LogFn = std::function<void(const std::string&)>;

  /// Opens (or creates) the map, loads the model, opens the source and binds the port; throws
  /// semmap::Error when any of them fails, before any thread starts.
  Daemon(DaemonConfig config, LogFn log);
  ~Daemon();

  /// The bound port (useful with port 0).
  int port() const;
  /// Serves until requestStop(); then drains and commits, returns 0 (1 on a fatal fault).
  int run();
  /// Asynchronous-signal-unsafe; call from a normal thread (the signal thread does).
  void requestStop();

  api::Metrics& metrics();
  /// For the calibration drift check: published as semmap_calibration_drift_score.
  void setDriftScore(double score);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// `semmapd` and `semmap serve`: flags, config, signals, run. Returns the exit code.
int runDaemonCommand(const std::vector<std::string>& args, const std::string& program);

}  // namespace semmap::daemon

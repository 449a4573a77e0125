#pragma once
// Connection-level settings of the hardened HTTP server (GuardedServer), kept apart from the
// server itself so that configuration code need not include cpp-httplib.
//
// Defaults are tuned for a 2-core robot computer serving planners on a LAN: many keep-alive
// clients at once, small fast requests, and frame uploads of a few megabytes.
#include <cstddef>
#include <string>

#include "api/request_head.hpp"

namespace semmap::api {

struct ConnectionOptions {
  HeadLimits limits;
  int head_timeout_ms = 5000;         // the whole head must arrive within this
  int keep_alive_timeout_ms = 5000;   // idle time allowed between requests on one connection
  int read_timeout_ms = 5000;         // longest wait for the next body bytes
  int write_timeout_ms = 5000;        // longest wait for the client to accept response bytes
  std::size_t min_body_rate_bytes_per_s = 65536;  // body deadline = 10 s + length / rate
  std::size_t max_requests_per_connection = 100000;
  std::size_t threads = 128;                 // connections served at once (one thread each)
  std::size_t max_waiting_connections = 256;  // accepted but not yet served; beyond → 503
  /// Connections parked while they wait for their client (under load); beyond, one waits on
  /// its thread. Each costs a file descriptor and its buffered bytes, no thread.
  std::size_t max_idle_connections = 4096;
  /// Requests processed at once across all connections (head check, handler, response); the
  /// others wait their turn with their head read. 0 = no limit. On a small machine that also
  /// maps (semmapd with a live source), cores − 1 keeps a core for the pipeline however many
  /// queries arrive, instead of letting a query flood starve ingest.
  std::size_t max_active_requests = 0;
  /// Requests started per second across all connections (RequestPacer); the others wait for
  /// their slot with their head read. 0 = no cap. Unlike max_active_requests this leaves the
  /// machine's CPU idle rather than busy with queries beyond the cap, so the pipeline gets it
  /// at normal priority, and requests within the cap keep their latency (README "Measured").
  double max_requests_per_s = 0;
  /// Floor of an adaptive cap: with max_requests_per_s > 0 and this > 0, the server's owner may
  /// lower the cap down to here and raise it back (semmapd does, while its pipeline falls behind
  /// and keeps up again: api/rate_governor.hpp, docs/api.md). 0 = the cap stays fixed.
  double min_requests_per_s = 0;
  /// Requests allowed back to back before the cap spaces them (≥ 1).
  std::size_t request_burst = 32;
  /// With the cap, requests waiting for their slot wake on a grid of this period (ms; 0 =
  /// each at its own slot): those due within one tick wake together, which saves a timer
  /// interrupt and an exit from idle per request (RequestPacer). Costs each waiting request
  /// up to one tick of latency.
  double request_tick_ms = 0;
  int listen_backlog = 1024;
  bool tcp_nodelay = true;

  bool isValid(std::string* why = nullptr) const;
};

}  // namespace semmap::api

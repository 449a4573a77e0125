#pragma once
// The HTTP API of a semantic map: routes, access control, error mapping, metrics, viewer.
//
//   GET  /v1/health  /v1/map  /v1/classes  /v1/nearest  /v1/voxels  /v1/describe
//   GET  /v1/costmap  /v1/export  /v1/frames/{id}  /metrics  /  (viewer)
//   POST /v1/frames  (bearer write token)
//   OPTIONS on any route: 204 with Allow (and the CORS preflight answer for allowed origins)
// The contract of every endpoint is api/openapi.yaml; docs/api.md explains deployment.
//
// Threading: run() serves on a pool of connection threads; every handler only reads the map
// (SemanticMap allows concurrent readers next to its single writer) or hands a frame to the
// FrameSink, so queries never wait for a frame to be labelled.
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "api/endpoints.hpp"
#include "api/frame_sink.hpp"
#include "api/http_options.hpp"
#include "api/metrics.hpp"
#include "mapstore/semantic_map.hpp"

namespace semmap::api {

/// How the connection layer is set up. kHardened is the product; kHttplibDefaults is
/// cpp-httplib exactly as it ships (Nagle on, 5 requests per keep-alive connection, 8-thread
/// pool, none of our connection guards) and exists only so benchmarks can measure the
/// difference in one run. Never expose kHttplibDefaults to an untrusted network.
enum class HttpProfile { kHardened, kHttplibDefaults };

struct AccessOptions {
  /// Bearer token that POST /v1/frames needs. Empty: uploads are refused (403).
  std::string write_token;
  /// When false, every GET except /v1/health needs `read_token` (or the write token).
  bool reads_open = true;
  std::string read_token;
};

struct ApiOptions {
  std::string host = "127.0.0.1";  // loopback by default: expose deliberately (docs/api.md)
  int port = 8080;                 // 0 = any free port (see ApiServer::bind)
  HttpProfile profile = HttpProfile::kHardened;
  ConnectionOptions connection;
  AccessOptions access;
  QueryLimits query;
  FrameLimits frames;
  /// Folder with the viewer (index.html, viewer.js, viewer.css); empty = no viewer.
  std::string web_dir;
  /// Browser origins (scheme://host[:port]) allowed to call the API from another site (CORS),
  /// e.g. a planner UI; "*" allows any origin. Empty (default): no CORS headers, browsers keep
  /// other sites out. Tokens still apply: CORS only lets a page read what it may request.
  std::vector<std::string> cors_origins;

  bool isValid(std::string* why = nullptr) const;
};

/// The viewer folder of the source tree this library was built from.
std::string defaultWebDir();

class ApiServer {
 public:
  /// Receives one line per server-side fault (5xx) with the detail the client does not see.
  using LogFn = std::function<void(const std::string& line)>;

  /// `map` and `metrics` must outlive the server; `sink` may be null (read-only server).
  /// Throws semmap::Error(kInvalidArgument) for invalid options.
  ApiServer(const SemanticMap& map, Metrics& metrics, FrameSink* sink, ApiOptions options, LogFn log = {});
  ~ApiServer();
  ApiServer(const ApiServer&) = delete;
  ApiServer& operator=(const ApiServer&) = delete;

  /// Binds the listening socket; returns the port (useful with port 0). Throws Error(kIo).
  int bind();
  /// Serves until stop(); returns after the last connection is closed.
  void run();
  /// Stops accepting; requests in flight finish. Safe from any thread, idempotent, and also
  /// before run() has started (run() then returns at once).
  void stop();
  int port() const;
  /// The request-rate cap in effect [requests/s]; nullopt when the server has none (no
  /// ConnectionOptions::max_requests_per_s, or the kHttplibDefaults profile).
  std::optional<double> requestRateCap() const;
  /// Changes the cap (clamped to ConnectionOptions' min_requests_per_s..max_requests_per_s when
  /// a floor is set, else to (0, max]) and the metrics' gauge with it; false when the server has
  /// none. Safe from any thread.
  bool setRequestRateCap(double per_s);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace semmap::api

#include "api/server.hpp"

#include <httplib.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <map>
#include <mutex>
#include <sstream>
#include <thread>

#include "api/auth.hpp"
#include "api/errors.hpp"
#include "api/guarded_server.hpp"
#include "pipeline/error.hpp"

#ifndef SEMMAP_WEB_DIR
#define SEMMAP_WEB_DIR ""
#endif

namespace semmap::api {
namespace {

using Clock = std::chrono::steady_clock;

enum class Access { kOpen, kRead, kWrite };

struct StaticFile {
  std::string content_type;
  std::string body;
};

// The viewer: a fixed list, read once at start-up, so no request path ever reaches the file
// system.
const std::pair<const char*, const char*> kWebFiles[] = {
    {"index.html", "text/html; charset=utf-8"},
    {"viewer.js", "text/javascript; charset=utf-8"},
    {"viewer.css", "text/css; charset=utf-8"},
};

std::map<std::string, StaticFile> loadWebFiles(const std::string& dir) {
  std::map<std::string, StaticFile> files;
  if (dir.empty()) return files;
  for (const auto& [name, type] : kWebFiles) {
    std::ifstream in(dir + "/" + name, std::ios::binary);
    if (!in) continue;
    std::ostringstream body;
    body << in.rdbuf();
    files[name] = StaticFile{type, body.str()};
  }
  return files;
}

void apply(const Reply& reply, httplib::Response& res) {
  res.status = reply.status;
  for (const auto& [name, value] : reply.headers) {
    res.headers.erase(name);  // a reply's header replaces a default one (Cache-Control)
    res.set_header(name.c_str(), value);
  }
  res.set_content(reply.body, reply.content_type.c_str());
}

Reply errorReply(const ApiError& e) {
  Reply r;
  r.status = e.status;
  r.body = errorBody(e);
  if (e.status == 401) r.headers.emplace_back("WWW-Authenticate", "Bearer realm=\"semmap\"");
  return r;
}

/// Body for statuses httplib produces by itself (no route, payload too large, parse errors).
ApiError errorForBareStatus(int status) {
  switch (status) {
    case 404: return clientError(404, "not_found", "no such endpoint; see /v1/health and api/openapi.yaml");
    case 405: return clientError(405, "method_not_allowed", "method not allowed on this endpoint");
    case 413: return clientError(413, "body_too_large", "request body too large");
    case 414: return clientError(414, "uri_too_long", "request target too long");
    case 416: return clientError(416, "range_not_satisfiable", "ranges are not served");
    default:
      if (status >= 500) return internalError();
      return clientError(status, "bad_request", "malformed request");
  }
}

}  // namespace

bool ApiOptions::isValid(std::string* why) const {
  const auto fail = [&](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  if (host.empty()) return fail("host must not be empty");
  if (port < 0 || port > 65535) return fail("port must be 0..65535");
  if (!connection.isValid(why)) return false;
  if (!access.reads_open && access.read_token.empty() && access.write_token.empty())
    return fail("reads are closed but no read or write token is configured");
  if (query.max_k < 1 || query.max_page < 1 || query.default_page > query.max_page)
    return fail("query limits: max_k and max_page must be positive, default_page <= max_page");
  for (const auto& o : cors_origins)
    if (o != "*" && (o.find("://") == std::string::npos || o.find_first_of(" \t\r\n,") != std::string::npos ||
                     o.back() == '/'))
      return fail("cors_origins: '" + o + "' is not an origin (scheme://host[:port], or *)");
  return true;
}

std::string defaultWebDir() { return SEMMAP_WEB_DIR; }

struct ApiServer::Impl {
  Impl(const SemanticMap& map_in, Metrics& metrics_in, FrameSink* sink_in, ApiOptions options_in, LogFn log_in)
      : metrics(metrics_in),
        sink(sink_in),
        options(std::move(options_in)),
        log(std::move(log_in)),
        endpoints(map_in, sink_in, options.query, options.frames),
        web(loadWebFiles(options.web_dir)) {
    if (options.profile == HttpProfile::kHardened) {
      auto guarded = std::make_unique<GuardedServer>(options.connection, [this](const HeadRejection& r) {
        metrics.requestRejected(r.reason);
        metrics.observeRequest("(guard)", r.status, 0.0);
      });
      guarded_ = guarded.get();
      if (guarded_->pacer()) metrics.setRequestRateCap(guarded_->pacer()->rate());
      http = std::move(guarded);
    } else {
      http = std::make_unique<httplib::Server>();
    }
    installHooks();
    installRoutes();
  }

  Metrics& metrics;
  FrameSink* sink;
  ApiOptions options;
  LogFn log;
  Endpoints endpoints;
  std::map<std::string, StaticFile> web;
  std::unique_ptr<httplib::Server> http;
  GuardedServer* guarded_ = nullptr;
  int port = -1;
  /// run() / stop() hand-over (see stop()).
  enum class RunState { kIdle, kStarting, kDone };
  std::mutex run_mutex;
  RunState run_state = RunState::kIdle;
  bool stop_requested = false;

  void logFault(const std::string& route, const std::string& what) {
    if (log) log("HTTP " + route + ": internal error: " + what);
  }

  /// Reads need the read token (or the write token) only when reads are closed.
  std::optional<Reply> checkAccess(const httplib::Request& req, Access access) const {
    if (access == Access::kOpen || (access == Access::kRead && options.access.reads_open)) return std::nullopt;
    const std::string header = req.get_header_value("Authorization");
    AuthResult result = checkBearer(header, options.access.write_token);
    if (access == Access::kRead && result != AuthResult::kAllowed) {
      const AuthResult as_reader = checkBearer(header, options.access.read_token);
      if (as_reader == AuthResult::kAllowed || result == AuthResult::kDisabled) result = as_reader;
    }
    switch (result) {
      case AuthResult::kAllowed: return std::nullopt;
      case AuthResult::kDisabled:
        return errorReply(clientError(403, "forbidden", "uploads are disabled: the server has no write token configured"));
      case AuthResult::kMissing:
        return errorReply(clientError(401, "unauthorized", "send 'Authorization: Bearer <token>'", "Authorization"));
      case AuthResult::kWrong: return errorReply(clientError(401, "unauthorized", "invalid token", "Authorization"));
    }
    return errorReply(internalError());
  }

  /// The origin to echo in Access-Control-Allow-Origin, if the request's Origin is allowed.
  std::optional<std::string> allowedOrigin(const httplib::Request& req) const {
    if (options.cors_origins.empty() || !req.has_header("Origin")) return std::nullopt;
    const std::string origin = req.get_header_value("Origin");
    for (const auto& o : options.cors_origins)
      if (o == "*" || o == origin) return origin;
    return std::nullopt;
  }

  void addCors(const httplib::Request& req, httplib::Response& res) const {
    if (options.cors_origins.empty()) return;
    res.set_header("Vary", "Origin");
    if (const auto origin = allowedOrigin(req)) res.set_header("Access-Control-Allow-Origin", *origin);
  }

  /// OPTIONS: which methods a route takes (RFC 9110 §9.3.7) and, for an allowed origin, the
  /// CORS preflight answer. Unknown paths are 404 like any other method.
  void answerOptions(const httplib::Request& req, httplib::Response& res) {
    const std::string& p = req.path;
    std::string allow;
    if (p == "/v1/frames") {
      allow = "POST, OPTIONS";
    } else if (p.rfind("/v1/", 0) == 0 || p == "/metrics" || p == "/" || p == "/index.html" || p.rfind("/web/", 0) == 0) {
      allow = "GET, HEAD, OPTIONS";
    }
    if (allow.empty()) {
      metrics.observeRequest("(options)", 404, 0.0);
      apply(errorReply(errorForBareStatus(404)), res);
      return;
    }
    res.status = 204;
    res.set_header("Allow", allow);
    addCors(req, res);
    if (allowedOrigin(req)) {
      res.set_header("Access-Control-Allow-Methods", allow);
      res.set_header("Access-Control-Allow-Headers", "Authorization, Content-Type");
      res.set_header("Access-Control-Max-Age", "600");
    }
    metrics.observeRequest("(options)", 204, 0.0);
  }

  /// Every route goes through here: access check, the one error mapping, metrics.
  template <class F>
  httplib::Server::Handler wrap(const char* route, Access access, F handler) {
    RouteMetrics* counters = &metrics.route(route);
    return [this, route, counters, access, handler](const httplib::Request& req, httplib::Response& res) {
      const auto t0 = Clock::now();
      Reply reply;
      try {
        if (auto denied = checkAccess(req, access)) {
          reply = std::move(*denied);
        } else {
          reply = handler(req);
        }
      } catch (const ServerError& e) {
        const ApiError api = toApiError(e, ErrorOrigin::kServer);
        if (api.status >= 500) logFault(route, e.what());
        reply = errorReply(api);
      } catch (const Error& e) {
        const ApiError api = toApiError(e, ErrorOrigin::kRequest);
        if (api.status >= 500) logFault(route, e.what());
        reply = errorReply(api);
      } catch (const std::exception& e) {
        logFault(route, e.what());
        reply = errorReply(internalError());
      } catch (...) {
        logFault(route, "unknown exception");
        reply = errorReply(internalError());
      }
      apply(reply, res);
      addCors(req, res);
      counters->observe(res.status, std::chrono::duration<double>(Clock::now() - t0).count());
    };
  }

  void installHooks() {
    http->set_default_headers({{"X-Content-Type-Options", "nosniff"},
                               {"Cache-Control", "no-store"},
                               {"Referrer-Policy", "no-referrer"}});
    http->set_payload_max_length(options.connection.limits.max_body_bytes);
    // Backstop only: wrap() catches everything. Without an exception handler httplib 0.11.4
    // copies e.what() into a response header (CVE-2026-28434).
    http->set_exception_handler([this](const httplib::Request&, httplib::Response& res, std::exception_ptr) {
      logFault("(exception handler)", "exception escaped a handler");
      apply(errorReply(internalError()), res);
    });
    http->set_pre_routing_handler([this](const httplib::Request& req, httplib::Response& res) {
      return preRoute(req, res);
    });
    // "100 Continue" invites the body: only a request that routing would accept gets it; any
    // other (a wrong token, say) is answered with its refusal at once.
    http->set_expect_100_continue_handler([this](const httplib::Request& req, httplib::Response& res) {
      return preRoute(req, res) == httplib::Server::HandlerResponse::Handled ? res.status : 100;
    });
    http->set_error_handler(httplib::Server::HandlerWithResponse([this](const httplib::Request&, httplib::Response& res) {
      if (!res.body.empty()) return httplib::Server::HandlerResponse::Unhandled;  // ours, already JSON
      metrics.observeRequest("(unmatched)", res.status, 0.0);
      apply(errorReply(errorForBareStatus(res.status)), res);
      return httplib::Server::HandlerResponse::Handled;
    }));
  }

  /// Runs before httplib reads any body. In the hardened profile GuardedServer has already
  /// refused all of this; here it is the last line for the httplib-defaults profile.
  httplib::Server::HandlerResponse preRoute(const httplib::Request& req, httplib::Response& res) {
    std::optional<ApiError> refusal;
    if (req.has_header("Transfer-Encoding")) {
      refusal = clientError(501, "transfer_encoding", "Transfer-Encoding (chunked bodies) is not accepted");
    } else if (req.has_header("Content-Encoding") && req.get_header_value("Content-Encoding") != "identity") {
      refusal = clientError(415, "content_encoding", "compressed request bodies are not accepted");
    } else if (req.get_header_value_count("REMOTE_ADDR") > 1 || req.get_header_value_count("REMOTE_PORT") > 1 ||
               req.get_header_value_count("LOCAL_ADDR") > 1 || req.get_header_value_count("LOCAL_PORT") > 1) {
      refusal = clientError(400, "reserved_header", "REMOTE_* / LOCAL_* headers are set by the server, not by clients");
    } else if (req.method == "POST") {
      if (req.path != "/v1/frames") {
        refusal = clientError(404, "not_found", "no such endpoint accepts POST");
      } else if (auto denied = checkAccess(req, Access::kWrite)) {
        // Refuse before a 64 MB body is read from an unauthenticated client.
        metrics.observeRequest("/v1/frames", denied->status, 0.0);
        apply(*denied, res);
        return httplib::Server::HandlerResponse::Handled;
      }
    }
    if (!refusal) return httplib::Server::HandlerResponse::Unhandled;
    metrics.requestRejected(refusal->code);
    metrics.observeRequest("(pre-routing)", refusal->status, 0.0);
    apply(errorReply(*refusal), res);
    return httplib::Server::HandlerResponse::Handled;
  }

  void installRoutes() {
    // Most frequent first: httplib tries the patterns in order.
    http->Get("/v1/nearest", wrap("/v1/nearest", Access::kRead, [this](const httplib::Request& r) {
      return endpoints.nearest(r.params);
    }));
    http->Get("/v1/describe", wrap("/v1/describe", Access::kRead, [this](const httplib::Request& r) {
      return endpoints.describe(r.params);
    }));
    http->Get("/v1/voxels", wrap("/v1/voxels", Access::kRead, [this](const httplib::Request& r) {
      return endpoints.voxels(r.params);
    }));
    http->Get("/v1/costmap", wrap("/v1/costmap", Access::kRead, [this](const httplib::Request& r) {
      return endpoints.costmap(r.params);
    }));
    http->Get("/v1/export", wrap("/v1/export", Access::kRead, [this](const httplib::Request& r) {
      return endpoints.exportMap(r.params);
    }));
    http->Get("/v1/map", wrap("/v1/map", Access::kRead, [this](const httplib::Request& r) {
      return endpoints.mapInfo(r.params);
    }));
    http->Get("/v1/classes", wrap("/v1/classes", Access::kRead, [this](const httplib::Request& r) {
      return endpoints.classes(r.params);
    }));
    http->Get("/v1/health", wrap("/v1/health", Access::kOpen, [this](const httplib::Request& r) {
      return endpoints.health(r.params, metrics.queueDepth(), metrics.pipelineHealth());
    }));
    http->Get(R"(/v1/frames/([A-Za-z0-9._:-]{1,64}))", wrap("/v1/frames/{id}", Access::kRead, [this](const httplib::Request& r) {
      return endpoints.frameStatus(r.matches[1].str());
    }));
    http->Post("/v1/frames", wrap("/v1/frames", Access::kWrite, [this](const httplib::Request& r) {
      return postFrame(r);
    }));
    http->Get("/metrics", wrap("/metrics", Access::kRead, [this](const httplib::Request&) {
      Reply reply;
      reply.content_type = "text/plain; version=0.0.4; charset=utf-8";
      reply.body = metrics.renderPrometheus();
      return reply;
    }));
    http->Get(R"(/(|index\.html|web/[a-z_]+\.(?:js|css|html)))", wrap("/ (viewer)", Access::kOpen, [this](const httplib::Request& r) {
      return staticFile(r.path);
    }));
    http->Options(R"(/.*)", [this](const httplib::Request& req, httplib::Response& res) { answerOptions(req, res); });
  }

  Reply postFrame(const httplib::Request& req) const {
    std::optional<FrameParts> parts;
    if (req.is_multipart_form_data()) {
      const auto meta = req.files.find("meta");
      if (meta == req.files.end()) throw Error(ErrorKind::kInvalidArgument, "meta", "multipart body needs a 'meta' part");
      FrameParts p;
      p.meta_json = meta->second.content;
      if (const auto it = req.files.find("image"); it != req.files.end()) p.image = it->second.content;
      if (const auto it = req.files.find("scan"); it != req.files.end()) p.scan = it->second.content;
      parts = p;
    }
    return endpoints.postFrame(req.get_header_value("Content-Type"), req.body, parts);
  }

  Reply staticFile(const std::string& path) const {
    std::string name = path == "/" || path == "/index.html" ? "index.html" : path.substr(path.rfind('/') + 1);
    const auto it = web.find(name);
    if (it == web.end()) return errorReply(clientError(404, "not_found", "the viewer is not installed on this server"));
    Reply r;
    r.content_type = it->second.content_type;
    r.body = it->second.body;
    r.headers = {{"Content-Security-Policy",
                  "default-src 'self'; img-src 'self' data:; style-src 'self'; script-src 'self'; frame-ancestors 'none'"},
                 {"Cache-Control", "no-cache"}};
    return r;
  }
};

ApiServer::ApiServer(const SemanticMap& map, Metrics& metrics, FrameSink* sink, ApiOptions options, LogFn log) {
  std::string why;
  if (!options.isValid(&why)) throw Error(ErrorKind::kInvalidArgument, "http", why);
  impl_ = std::make_unique<Impl>(map, metrics, sink, std::move(options), std::move(log));
}

ApiServer::~ApiServer() {
  if (impl_) stop();
}

int ApiServer::bind() {
  Impl& m = *impl_;
  if (m.guarded_) {
    m.port = m.guarded_->bindTo(m.options.host, m.options.port);
  } else {
    m.port = m.options.port == 0 ? m.http->bind_to_any_port(m.options.host)
                                 : (m.http->bind_to_port(m.options.host, m.options.port) ? m.options.port : -1);
    if (m.port <= 0)
      throw Error(ErrorKind::kIo, "listen", "cannot bind " + m.options.host + ":" + std::to_string(m.options.port));
  }
  return m.port;
}

void ApiServer::run() {
  {
    std::lock_guard lock(impl_->run_mutex);
    if (impl_->stop_requested) return;
    impl_->run_state = Impl::RunState::kStarting;
  }
  impl_->http->listen_after_bind();
  std::lock_guard lock(impl_->run_mutex);
  impl_->run_state = Impl::RunState::kDone;
}

void ApiServer::stop() {
  {
    std::lock_guard lock(impl_->run_mutex);
    impl_->stop_requested = true;  // a run() that has not started yet returns at once
  }
  // httplib's stop() does nothing until its accept loop runs, so a stop between run()'s start
  // and that loop would be lost and run() would never return: wait for the loop (or its end).
  while (!impl_->http->is_running()) {
    {
      std::lock_guard lock(impl_->run_mutex);
      if (impl_->run_state != Impl::RunState::kStarting) break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  if (impl_->guarded_) {
    impl_->guarded_->shutdownGracefully();
  } else {
    impl_->http->stop();
  }
}

int ApiServer::port() const { return impl_->port; }

std::optional<double> ApiServer::requestRateCap() const {
  const RequestPacer* pacer = impl_->guarded_ ? impl_->guarded_->pacer() : nullptr;
  if (!pacer) return std::nullopt;
  return pacer->rate();
}

bool ApiServer::setRequestRateCap(double per_s) {
  RequestPacer* pacer = impl_->guarded_ ? impl_->guarded_->pacer() : nullptr;
  if (!pacer || !std::isfinite(per_s)) return false;
  const ConnectionOptions& c = impl_->options.connection;
  const double floor = c.min_requests_per_s > 0 ? c.min_requests_per_s : 1.0;
  pacer->setRate(std::clamp(per_s, std::min(floor, c.max_requests_per_s), c.max_requests_per_s));
  impl_->metrics.setRequestRateCap(pacer->rate());
  return true;
}

}  // namespace semmap::api

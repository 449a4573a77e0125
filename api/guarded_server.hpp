#pragma once
// cpp-httplib's Server with our own connection loop in front of its request parser.
//
// httplib::Server::process_and_close_socket() is virtual (SSLServer overrides it), so this
// subclass takes over each accepted socket: it reads every request head itself under hard
// limits and deadlines (request_head.hpp), answers what we do not accept with a 4xx and
// closes, and passes only a validated, rebuilt head plus exactly Content-Length body bytes to
// httplib's process_request() through its own Stream. On top of that it
//  * sets TCP_NODELAY on every connection (httplib's default is Nagle on),
//  * bounds the whole head by a deadline (slowloris) and the body by a minimum rate,
//  * serves many requests per connection (httplib's default is 5) with an idle timeout,
//  * runs connections on a fixed pool with a bounded backlog of waiting connections; beyond
//    it new connections get an immediate 503 instead of queueing without bound,
//  * under load (connections waiting for a thread) parks connections that wait for their
//    client — idle keep-alive, no head yet, a head arriving slowly — on one epoll thread
//    (fd_parker.hpp) with their deadlines, so idle or slow clients cannot hold the threads,
//  * raises the listen backlog (httplib hard-codes 5) and binds without SO_REUSEPORT (which
//    would let another local process bind the same port and take a share of the clients),
//  * stops promptly: shutdownGracefully() lets requests in flight finish, then closes idle
//    keep-alive connections at once instead of waiting out their timeout.
// Include this header after any Eigen header: httplib.h brings in <resolv.h>, whose `_res`
// macro breaks Eigen headers included after it (api/server.hpp keeps httplib out of sight).
//
// Handlers must still catch their own exceptions (see ApiServer): this class only guarantees
// that nothing escapes into httplib's worker threads.
#include <httplib.h>

#include <atomic>
#include <cstddef>
#include <functional>
#include <memory>
#include <semaphore>
#include <string>

#include "api/fd_parker.hpp"
#include "api/http_options.hpp"
#include "api/request_head.hpp"
#include "api/request_pacer.hpp"

namespace semmap::api {

class GuardedServer : public httplib::Server {
 public:
  /// Called (from connection threads) for every request refused before routing.
  using RejectionObserver = std::function<void(const HeadRejection&)>;

  explicit GuardedServer(ConnectionOptions options, RejectionObserver on_reject = {});
  ~GuardedServer() override;

  /// Binds `host:port` (port 0 = any free port) and returns the bound port. Throws
  /// semmap::Error(kIo, "listen") when the address cannot be bound.
  int bindTo(const std::string& host, int port);

  /// Stops accepting, lets requests in flight finish, closes idle connections. Returns at
  /// once; listen_after_bind() returns when the last connection thread is done.
  void shutdownGracefully();

  /// The request-rate cap, or null when there is none (ConnectionOptions::max_requests_per_s
  /// = 0). Its rate may be changed at any time (RequestPacer::setRate).
  RequestPacer* pacer() { return pacer_.get(); }

  /// Open connections, on a thread or parked (for tests and metrics).
  std::size_t activeConnections() const { return active_.load(); }
  /// Of those, the ones parked while they wait for their client.
  std::size_t parkedConnections() const { return parker_->size(); }

 private:
  struct Session;  // an accepted connection and what was read of it (guarded_server.cpp)
  bool process_and_close_socket(socket_t sock) override;
  void serve(const std::shared_ptr<Session>& session);
  void serveRequests(Session& session, const std::shared_ptr<Session>& self);
  /// Hands the session to the parker until its client sends more; false when it is full.
  bool park(const std::shared_ptr<Session>& session);
  /// A parked session whose client sent more: back onto the pool.
  void resume(const std::shared_ptr<Session>& session);
  void refuse(socket_t sock, const HeadRejection& rejection);

  ConnectionOptions options_;
  RejectionObserver on_reject_;
  std::atomic<bool> stopping_{false};
  std::atomic<std::size_t> active_{0};
  /// Admission of requests to processing (ConnectionOptions::max_active_requests; null: none).
  std::unique_ptr<std::counting_semaphore<>> admission_;
  /// The request-rate cap (ConnectionOptions::max_requests_per_s; null: none).
  std::unique_ptr<RequestPacer> pacer_;
  int stop_pipe_[2] = {-1, -1};  // written once on shutdown: wakes every idle connection
  std::atomic<std::size_t> waiting_jobs_{0};  // connections waiting for a pool thread
  int pressure_fd_ = -1;                      // eventfd, readable while waiting_jobs_ > 0
  std::mutex pool_mutex_;                     // guards pool_
  httplib::TaskQueue* pool_ = nullptr;        // httplib owns it; null once it shuts down
  std::unique_ptr<FdParker> parker_;
};

}  // namespace semmap::api

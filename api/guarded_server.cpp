#include "api/guarded_server.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <pthread.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdint>
#include <cstring>
#include <deque>
#include <mutex>
#include <thread>
#include <vector>

#include "api/errors.hpp"
#include "pipeline/error.hpp"

namespace semmap::api {
namespace {

using Clock = std::chrono::steady_clock;

// Set while the accept thread runs a connection that the pool had no room for: such a
// connection is answered 503 at once (see SheddingPool::enqueue).
thread_local bool tl_shed_connection = false;

enum class Wait { kReady, kTimeout, kStopped, kError, kPark };

/// Waits until `fd` is ready for `events`, the stop pipe fires (when `stop_fd` >= 0) or
/// `deadline` passes.
Wait waitFor(int fd, short events, int stop_fd, Clock::time_point deadline) {
  while (true) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count();
    if (left <= 0) return Wait::kTimeout;
    pollfd fds[2] = {{fd, events, 0}, {stop_fd, POLLIN, 0}};
    const int n = ::poll(fds, stop_fd >= 0 ? 2 : 1, static_cast<int>(std::min<long long>(left, 1 << 30)));
    if (n < 0) {
      if (errno == EINTR) continue;
      return Wait::kError;
    }
    if (n == 0) continue;  // re-check the deadline
    if (stop_fd >= 0 && (fds[1].revents & POLLIN)) return Wait::kStopped;
    if (fds[0].revents & (events | POLLHUP | POLLERR)) return Wait::kReady;
  }
}

void addressOf(int fd, bool peer, std::string& ip, int& port) {
  sockaddr_storage addr{};
  socklen_t len = sizeof addr;
  const int rc = peer ? ::getpeername(fd, reinterpret_cast<sockaddr*>(&addr), &len)
                      : ::getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &len);
  ip.clear();
  port = -1;
  if (rc != 0) return;
  char buf[INET6_ADDRSTRLEN] = {};
  if (addr.ss_family == AF_INET) {
    const auto* a = reinterpret_cast<const sockaddr_in*>(&addr);
    ::inet_ntop(AF_INET, &a->sin_addr, buf, sizeof buf);
    port = ntohs(a->sin_port);
  } else if (addr.ss_family == AF_INET6) {
    const auto* a = reinterpret_cast<const sockaddr_in6*>(&addr);
    ::inet_ntop(AF_INET6, &a->sin6_addr, buf, sizeof buf);
    port = ntohs(a->sin6_port);
  }
  ip = buf;
}

/// Sends all of `data` or fails; never raises SIGPIPE.
bool sendAll(int fd, const char* data, std::size_t size, int timeout_ms) {
  while (size > 0) {
    const ssize_t n = ::send(fd, data, size, MSG_NOSIGNAL | MSG_DONTWAIT);
    if (n > 0) {
      data += n;
      size -= static_cast<std::size_t>(n);
      continue;
    }
    if (n < 0 && errno == EINTR) continue;
    if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) {
      if (waitFor(fd, POLLOUT, -1, Clock::now() + std::chrono::milliseconds(timeout_ms)) != Wait::kReady) return false;
      continue;
    }
    return false;
  }
  return true;
}

/// Closes after a final response without losing it to a TCP reset: half-close, then discard
/// what the client still sends, for at most `budget_ms` and `max_bytes`. Closing with unread
/// bytes would make the kernel reset the connection, and a client still sending its body
/// would never read our answer.
void lingeringClose(int fd, int budget_ms, std::size_t max_bytes) {
  ::shutdown(fd, SHUT_WR);
  const auto deadline = Clock::now() + std::chrono::milliseconds(budget_ms);
  char sink[16384];
  std::size_t drained = 0;
  while (drained < max_bytes && waitFor(fd, POLLIN, -1, deadline) == Wait::kReady) {
    const ssize_t n = ::recv(fd, sink, sizeof sink, MSG_DONTWAIT);
    if (n <= 0) break;
    drained += static_cast<std::size_t>(n);
  }
  ::close(fd);
}

std::string rawResponse(int status, const std::string& reason_label, const std::string& message) {
  const std::string body = errorBody(clientError(status, reason_label, message));
  std::string out = "HTTP/1.1 " + std::to_string(status) + " " + reasonPhrase(status) + "\r\n";
  out += "Content-Type: application/json\r\nContent-Length: " + std::to_string(body.size()) + "\r\n";
  if (status == 503) out += "Retry-After: 1\r\n";
  out += "Connection: close\r\n\r\n";
  return out + body;
}

/// One accepted socket: the bytes received but not yet consumed, and the httplib::Stream that
/// httplib's process_request() reads the current request through.
class Connection final : public httplib::Stream {
 public:
  /// `pressure_fd`: readable while connections wait for a thread (SheddingPool); -1: none.
  Connection(int fd, const ConnectionOptions& options, int stop_fd, int pressure_fd = -1)
      : fd_(fd), options_(options), stop_fd_(stop_fd), pressure_fd_(pressure_fd) {
    addressOf(fd, true, remote_ip_, remote_port_);
    addressOf(fd, false, local_ip_, local_port_);
  }

  enum class HeadState { kHead, kIdle, kClosed, kStopped, kRejected, kPark };
  struct HeadResult {
    HeadState state = HeadState::kClosed;
    std::size_t head_bytes = 0;
    HeadRejection rejection;
  };

  /// Reads the next request head: waits for it to start until `idle_deadline`, then for the
  /// whole head until head_timeout_ms after its first byte. `try_first`: the request has
  /// probably arrived already (the caller slept for its rate slot), so read before polling —
  /// one system call fewer when it has. While it waits, whenever the pool is under load it asks
  /// `park_now`; true → kPark, with what was read kept for the next call (the head's deadline too).
  HeadResult readHead(Clock::time_point idle_deadline, bool try_first, const std::function<bool()>& park_now) {
    dropLeadingEmptyLines();
    if (pending() == 0 && try_first && receive() == Received::kClosed) return {HeadState::kClosed, 0, {}};
    if (pending() == 0 && !head_started_) {
      const Wait w = waitReadable(idle_deadline, park_now);
      if (w == Wait::kPark) return {HeadState::kPark, 0, {}};
      if (w == Wait::kStopped) return {HeadState::kStopped, 0, {}};
      if (w != Wait::kReady) return {HeadState::kIdle, 0, {}};
      if (receive() == Received::kClosed) return {HeadState::kClosed, 0, {}};  // read before polling again
    }
    if (!head_started_) {
      head_started_ = true;
      head_deadline_ = Clock::now() + std::chrono::milliseconds(options_.head_timeout_ms);
    }
    while (true) {
      dropLeadingEmptyLines();
      const HeadScan scan = scanHead(view(), options_.limits);
      if (scan.state == HeadScanState::kComplete) {
        head_started_ = false;
        return {HeadState::kHead, scan.head_bytes, {}};
      }
      if (scan.state == HeadScanState::kRejected) return {HeadState::kRejected, 0, scan.rejection};
      const Wait w = waitReadable(head_deadline_, park_now);
      if (w == Wait::kPark) return {HeadState::kPark, 0, {}};
      if (w == Wait::kTimeout) return {HeadState::kRejected, 0, headTimeout()};
      if (w != Wait::kReady || receive() == Received::kClosed) return {HeadState::kClosed, 0, {}};
    }
  }

  static HeadRejection headTimeout() { return {408, "head_timeout", "request head not received in time"}; }
  /// A head has begun to arrive (and must be complete by headDeadline()).
  bool headStarted() const { return head_started_; }
  Clock::time_point headDeadline() const { return head_deadline_; }

  /// Prepares the Stream to serve `sanitized` (in place of the raw head of `raw_head_bytes`)
  /// followed by exactly `content_length` body bytes.
  void beginRequest(std::string sanitized, std::size_t raw_head_bytes, std::size_t content_length) {
    consume(raw_head_bytes);
    replay_ = std::move(sanitized);
    replay_pos_ = 0;
    body_left_ = content_length;
    const auto budget_s = 10.0 + static_cast<double>(content_length) / static_cast<double>(options_.min_body_rate_bytes_per_s);
    body_deadline_ = Clock::now() + std::chrono::milliseconds(static_cast<long long>(budget_s * 1000));
  }

  /// The first `n` buffered bytes (the head found by readHead).
  std::string_view front(std::size_t n) const { return view().substr(0, n); }

  bool bodyConsumed() const { return body_left_ == 0 && replay_pos_ == replay_.size(); }
  bool broken() const { return broken_; }
  /// The body stopped arriving before its deadline (body_deadline_ or read_timeout_ms).
  bool bodyTimedOut() const { return body_timed_out_; }
  /// Drops a response not yet sent (httplib's answer to a body that never came).
  void discardOutput() { out_.clear(); }

  bool flush() {
    if (out_.empty()) return !broken_;
    if (!broken_ && !sendAll(fd_, out_.data(), out_.size(), options_.write_timeout_ms)) broken_ = true;
    out_.clear();
    return !broken_;
  }

  // ---- httplib::Stream ----
  bool is_readable() const override { return replay_pos_ < replay_.size() || body_left_ > 0; }
  bool is_writable() const override { return !broken_; }

  ssize_t read(char* ptr, std::size_t size) override {
    if (!flush()) return -1;  // e.g. "100 Continue" must reach the client before its body comes
    if (replay_pos_ < replay_.size()) {
      const std::size_t n = std::min(size, replay_.size() - replay_pos_);
      std::memcpy(ptr, replay_.data() + replay_pos_, n);
      replay_pos_ += n;
      return static_cast<ssize_t>(n);
    }
    // Never past this request's body: what follows belongs to the next request.
    size = std::min(size, body_left_);
    if (size == 0) return 0;
    while (pending() == 0) {
      const auto deadline = std::min(body_deadline_, Clock::now() + std::chrono::milliseconds(options_.read_timeout_ms));
      const Wait wait = waitFor(fd_, POLLIN, -1, deadline);
      if (wait == Wait::kTimeout) body_timed_out_ = true;  // answered 408, not httplib's 400
      if (wait != Wait::kReady || receive() == Received::kClosed) return -1;
    }
    const std::size_t n = std::min(size, pending());
    std::memcpy(ptr, in_.data() + in_pos_, n);
    consume(n);
    body_left_ -= n;
    return static_cast<ssize_t>(n);
  }

  ssize_t write(const char* ptr, std::size_t size) override {
    if (broken_) return -1;
    out_.append(ptr, size);
    // One send per response when it fits: headers and body leave in the same segment.
    if (out_.size() >= (64u << 10) && !flush()) return -1;
    return static_cast<ssize_t>(size);
  }

  void get_remote_ip_and_port(std::string& ip, int& port) const override {
    ip = remote_ip_;
    port = remote_port_;
  }
  void get_local_ip_and_port(std::string& ip, int& port) const override {
    ip = local_ip_;
    port = local_port_;
  }
  socket_t socket() const override { return fd_; }

 private:
  /// Waits until the socket is readable, the stop pipe fires or `deadline`. With `park_now`,
  /// it also wakes when the pool's pressure signal rises: under load a connection with nothing
  /// to read parks at once (kPark) instead of holding its thread.
  Wait waitReadable(Clock::time_point deadline, const std::function<bool()>& park_now) {
    const bool can_park = static_cast<bool>(park_now) && pressure_fd_ >= 0;
    while (true) {
      if (can_park && park_now()) {
        pollfd now{fd_, POLLIN, 0};
        if (::poll(&now, 1, 0) == 0) return Wait::kPark;
      }
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count();
      if (left <= 0) return Wait::kTimeout;
      pollfd fds[3] = {{fd_, POLLIN, 0}, {stop_fd_, POLLIN, 0}, {pressure_fd_, POLLIN, 0}};
      const int n = ::poll(fds, can_park ? 3 : 2, static_cast<int>(std::min<long long>(left, 1 << 30)));
      if (n < 0) {
        if (errno == EINTR) continue;
        return Wait::kError;
      }
      if (fds[1].revents & POLLIN) return Wait::kStopped;
      if (fds[0].revents & (POLLIN | POLLHUP | POLLERR)) return Wait::kReady;
      // A timeout re-checks the deadline; pressure re-checks park_now().
    }
  }

  std::string_view view() const { return std::string_view(in_).substr(in_pos_); }
  std::size_t pending() const { return in_.size() - in_pos_; }

  void consume(std::size_t n) {
    in_pos_ += n;
    if (in_pos_ == in_.size()) {
      in_.clear();
      in_pos_ = 0;
    } else if (in_pos_ > (64u << 10)) {
      in_.erase(0, in_pos_);
      in_pos_ = 0;
    }
  }

  /// RFC 9112 §2.2: a server SHOULD ignore at least one empty line before a request line.
  void dropLeadingEmptyLines() {
    while (pending() >= 2 && in_[in_pos_] == '\r' && in_[in_pos_ + 1] == '\n') consume(2);
  }

  enum class Received { kData, kAgain, kClosed };
  /// One non-blocking recv into the buffer. kAgain: nothing there after all (poll said
  /// readable spuriously); kClosed: end of stream or an error.
  Received receive() {
    char buf[16384];
    while (true) {
      const ssize_t n = ::recv(fd_, buf, sizeof buf, MSG_DONTWAIT);
      if (n < 0 && errno == EINTR) continue;
      if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) return Received::kAgain;
      if (n <= 0) return Received::kClosed;
      in_.append(buf, static_cast<std::size_t>(n));
      return Received::kData;
    }
  }

  int fd_;
  const ConnectionOptions& options_;
  int stop_fd_;
  int pressure_fd_;
  std::string in_;
  std::size_t in_pos_ = 0;
  std::string replay_;
  std::size_t replay_pos_ = 0;
  std::size_t body_left_ = 0;
  Clock::time_point body_deadline_;
  std::string out_;
  bool broken_ = false;
  bool body_timed_out_ = false;
  bool head_started_ = false;
  Clock::time_point head_deadline_;
  std::string remote_ip_, local_ip_;
  int remote_port_ = -1, local_port_ = -1;
};

/// httplib::ThreadPool with a bound on connections waiting for a thread. Its own queue is
/// unbounded: a flood of connections would pile up file descriptors and memory while every
/// thread is busy. Beyond the bound, the connection is answered 503 on the accept thread.
class SheddingPool final : public httplib::TaskQueue {
 public:
  /// `waiting` mirrors the number of jobs waiting for a thread; `on_shutdown` runs once, before
  /// the workers are joined (the server stops handing parked connections back).
  /// `pressure_fd` (an eventfd) is made readable while jobs wait for a thread.
  SheddingPool(std::size_t threads, std::size_t max_waiting, std::atomic<std::size_t>* waiting, int pressure_fd,
               std::function<void()> on_shutdown)
      : max_waiting_(max_waiting), waiting_(waiting), pressure_fd_(pressure_fd), on_shutdown_(std::move(on_shutdown)) {
    for (std::size_t i = 0; i < threads; ++i) workers_.emplace_back([this] {
      pthread_setname_np(pthread_self(), "semmap-http");  // top -H, perf, gdb tell threads apart
      work();
    });
  }
  ~SheddingPool() override { shutdown(); }

  void enqueue(std::function<void()> fn) override {
    {
      std::lock_guard lock(mutex_);
      // Jobs an idle worker is about to take are not waiting for a thread.
      if (!stopping_ && jobs_.size() < max_waiting_ + idle_) {
        jobs_.push_back(std::move(fn));
        updateWaiting();
        cond_.notify_one();
        return;
      }
    }
    tl_shed_connection = true;  // fn() closes the socket: run it, in 503 mode
    fn();
    tl_shed_connection = false;
  }

  void shutdown() override {
    if (on_shutdown_) std::exchange(on_shutdown_, nullptr)();
    {
      std::lock_guard lock(mutex_);
      if (stopping_ && workers_.empty()) return;
      stopping_ = true;
    }
    cond_.notify_all();
    for (auto& t : workers_) t.join();
    workers_.clear();
  }

 private:
  void work() {
    while (true) {
      std::function<void()> fn;
      {
        std::unique_lock lock(mutex_);
        ++idle_;
        cond_.wait(lock, [&] { return stopping_ || !jobs_.empty(); });
        --idle_;
        if (jobs_.empty()) return;  // stopping, and every accepted connection was served
        fn = std::move(jobs_.front());
        jobs_.pop_front();
        updateWaiting();
      }
      fn();
    }
  }

  /// Under mutex_: publishes how many jobs wait for a thread, and raises or clears the pressure
  /// signal when that changes between zero and more.
  void updateWaiting() {
    const std::size_t waiting = jobs_.size() > idle_ ? jobs_.size() - idle_ : 0;
    waiting_->store(waiting, std::memory_order_relaxed);
    if ((waiting > 0) == signalled_) return;
    signalled_ = waiting > 0;
    std::uint64_t v = 1;
    [[maybe_unused]] const auto n = signalled_ ? ::write(pressure_fd_, &v, sizeof v) : ::read(pressure_fd_, &v, sizeof v);
  }

  std::size_t max_waiting_;
  std::atomic<std::size_t>* waiting_;
  int pressure_fd_;
  bool signalled_ = false;
  std::function<void()> on_shutdown_;
  std::mutex mutex_;
  std::condition_variable cond_;
  std::deque<std::function<void()>> jobs_;
  std::size_t idle_ = 0;  // workers waiting for a job
  std::vector<std::thread> workers_;
  bool stopping_ = false;
};

}  // namespace

bool ConnectionOptions::isValid(std::string* why) const {
  const auto fail = [&](const char* m) {
    if (why) *why = m;
    return false;
  };
  if (!limits.isValid(why)) return false;
  if (head_timeout_ms <= 0 || keep_alive_timeout_ms <= 0 || read_timeout_ms <= 0 || write_timeout_ms <= 0)
    return fail("timeouts must be positive");
  if (min_body_rate_bytes_per_s == 0) return fail("min_body_rate_bytes_per_s must be positive");
  if (max_requests_per_connection == 0) return fail("max_requests_per_connection must be positive");
  if (threads == 0 || threads > 4096) return fail("threads must be 1..4096");
  if (listen_backlog <= 0) return fail("listen_backlog must be positive");
  if (max_active_requests > 4096) return fail("max_active_requests must be 0..4096");
  if (!(std::isfinite(max_requests_per_s) && max_requests_per_s >= 0 && max_requests_per_s <= 1e7))
    return fail("max_requests_per_s must be 0..1e7");
  if (!(std::isfinite(min_requests_per_s) && min_requests_per_s >= 0 && min_requests_per_s <= max_requests_per_s))
    return fail("min_requests_per_s must be 0..max_requests_per_s");
  if (min_requests_per_s > 0 && max_requests_per_s <= 0)
    return fail("min_requests_per_s needs max_requests_per_s");
  if (request_burst == 0 || request_burst > 1'000'000) return fail("request_burst must be 1..1000000");
  if (!(std::isfinite(request_tick_ms) && request_tick_ms >= 0 && request_tick_ms <= 100))
    return fail("request_tick_ms must be 0..100");
  return true;
}

GuardedServer::GuardedServer(ConnectionOptions options, RejectionObserver on_reject)
    : options_(std::move(options)), on_reject_(std::move(on_reject)) {
  std::string why;
  if (!options_.isValid(&why)) throw Error(ErrorKind::kInvalidArgument, "http", why);
  if (::pipe2(stop_pipe_, O_CLOEXEC | O_NONBLOCK) != 0)
    throw Error(ErrorKind::kIo, "http", std::string("cannot create stop pipe: ") + std::strerror(errno));
  pressure_fd_ = ::eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK);
  if (pressure_fd_ < 0)
    throw Error(ErrorKind::kIo, "http", std::string("cannot create the load signal: ") + std::strerror(errno));
  new_task_queue = [this] {
    auto* pool = new SheddingPool(options_.threads, options_.max_waiting_connections, &waiting_jobs_, pressure_fd_, [this] {
      std::lock_guard lock(pool_mutex_);
      pool_ = nullptr;
    });
    std::lock_guard lock(pool_mutex_);
    pool_ = pool;
    return pool;
  };
  parker_ = std::make_unique<FdParker>(options_.max_idle_connections);
  if (options_.max_active_requests > 0)
    admission_ = std::make_unique<std::counting_semaphore<>>(static_cast<std::ptrdiff_t>(options_.max_active_requests));
  if (options_.max_requests_per_s > 0)
    pacer_ = std::make_unique<RequestPacer>(
        options_.max_requests_per_s, options_.request_burst,
        std::chrono::nanoseconds(std::llround(options_.request_tick_ms * 1e6)));
  set_socket_options([](socket_t sock) {
    int yes = 1;
    ::setsockopt(sock, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof yes);
  });
  set_tcp_nodelay(options_.tcp_nodelay);
  // Our loop enforces these; httplib only uses them for the Keep-Alive header it writes,
  // which should tell clients the truth.
  set_keep_alive_max_count(options_.max_requests_per_connection);
  set_keep_alive_timeout(std::max<time_t>(1, options_.keep_alive_timeout_ms / 1000));
  set_payload_max_length(options_.limits.max_body_bytes);  // second line of defence
}

GuardedServer::~GuardedServer() {
  for (int& fd : stop_pipe_)
    if (fd >= 0) ::close(std::exchange(fd, -1));
  if (pressure_fd_ >= 0) ::close(std::exchange(pressure_fd_, -1));
}

int GuardedServer::bindTo(const std::string& host, int port) {
  int bound = -1;
  if (port == 0) {
    bound = bind_to_any_port(host);
  } else if (bind_to_port(host, port)) {
    bound = port;
  }
  if (bound <= 0) throw Error(ErrorKind::kIo, "listen", "cannot bind " + host + ":" + std::to_string(port));
  // httplib listens with a backlog of 5: with dozens of clients connecting at once the kernel
  // drops SYNs and clients wait a full retransmission second. Listening again resizes it.
  ::listen(svr_sock_, options_.listen_backlog);
  return bound;
}

void GuardedServer::shutdownGracefully() {
  if (stopping_.exchange(true)) return;
  const char byte = 1;
  [[maybe_unused]] const auto n = ::write(stop_pipe_[1], &byte, 1);
  parker_->stop();  // parked (idle) connections close now
  stop();
}

void GuardedServer::refuse(socket_t sock, const HeadRejection& rejection) {
  if (on_reject_) on_reject_(rejection);
  const std::string response = rawResponse(rejection.status, rejection.reason, rejection.message);
  sendAll(sock, response.data(), response.size(), options_.write_timeout_ms);
  // Refused requests get a short linger: enough for the answer to arrive, not enough to
  // spend bandwidth on an attacker's body.
  lingeringClose(sock, 200, 256u << 10);
}

/// An accepted connection between two steps of its life: on a connection thread, or parked.
struct GuardedServer::Session {
  Session(socket_t s, const ConnectionOptions& options, int stop_fd, int pressure_fd, std::atomic<std::size_t>& open)
      : sock(s), conn(s, options, stop_fd, pressure_fd), open_connections(open) {
    ++open_connections;
    if (options.tcp_nodelay) {
      int yes = 1;
      ::setsockopt(sock, IPPROTO_TCP, TCP_NODELAY, &yes, sizeof yes);
    }
  }
  ~Session() {
    close();
    --open_connections;
  }
  void close() {
    if (sock < 0) return;
    ::shutdown(sock, SHUT_RDWR);
    ::close(std::exchange(sock, -1));
  }
  socket_t sock;
  Connection conn;
  std::size_t served = 0;                // requests answered on this connection
  bool paced = false;                    // the next request's rate slot is taken
  bool try_first = false;                // ... and it was a wait: read before polling
  Clock::time_point idle_deadline;       // the next request must start by then
  std::atomic<std::size_t>& open_connections;
};

bool GuardedServer::process_and_close_socket(socket_t sock) {
  if (tl_shed_connection) {
    // Non-blocking best effort: this runs on the accept thread and must not stall it.
    if (on_reject_) on_reject_(HeadRejection{503, "overloaded", "server busy"});
    const std::string response = rawResponse(503, "overloaded", "server busy; retry shortly");
    [[maybe_unused]] const auto n = ::send(sock, response.data(), response.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
    ::shutdown(sock, SHUT_RDWR);
    ::close(sock);
    return true;
  }
  auto session = std::make_shared<Session>(sock, options_, stop_pipe_[0], pressure_fd_, active_);
  session->idle_deadline = Clock::now() + std::chrono::milliseconds(options_.head_timeout_ms);
  serve(session);
  return true;
}

void GuardedServer::serve(const std::shared_ptr<Session>& s) {
  try {
    serveRequests(*s, s);
  } catch (...) {
    // Nothing may escape into httplib's worker thread (std::terminate). The client sees the
    // connection end.
    s->close();
  }
}

void GuardedServer::serveRequests(Session& s, const std::shared_ptr<Session>& self) {
  Connection& conn = s.conn;
  // Under load (connections wait for a thread) a connection waiting for its client gives its
  // thread up: idle keep-alive clients and slow heads then cost a parked socket, not a thread.
  const std::function<bool()> park_now = [this] { return waiting_jobs_.load(std::memory_order_relaxed) > 0; };
  while (s.served < options_.max_requests_per_connection && !stopping_) {
    // The rate cap: sleep until this connection's next slot *before* waiting for its request,
    // which then is usually in already and is read without a poll: sleep + recv + send per
    // request, as many system calls as without the cap (measured: 83 µs of server CPU a
    // request at the cap, against 95 µs sleeping after the poll). An idle keep-alive client
    // costs the others one slot per idle period.
    if (!s.paced) {
      s.try_first = pacer_ && pacer_->wait(&stopping_) > RequestPacer::Clock::duration::zero();
      s.paced = true;
    }
    auto head = conn.readHead(s.idle_deadline, s.try_first, park_now);
    s.try_first = false;
    if (head.state == Connection::HeadState::kPark) {
      if (park(self)) return;
      head = conn.readHead(s.idle_deadline, false, nullptr);  // no room to park: wait here
    }
    if (head.state == Connection::HeadState::kRejected) {
      refuse(s.sock, head.rejection);
      s.sock = -1;  // refuse() closed it
      return;
    }
    if (head.state != Connection::HeadState::kHead) return;
    // Admission: at most max_active_requests requests are processed at once; the others wait
    // here with their head read (the slot is released before the next head is awaited).
    struct Slot {
      std::counting_semaphore<>* s;
      explicit Slot(std::counting_semaphore<>* sem) : s(sem) { if (s) s->acquire(); }
      ~Slot() { if (s) s->release(); }
      Slot(const Slot&) = delete;
      Slot& operator=(const Slot&) = delete;
    } slot(admission_.get());
    HeadCheck check = checkHead(conn.front(head.head_bytes), options_.limits);
    if (check.rejection) {
      refuse(s.sock, *check.rejection);
      s.sock = -1;
      return;
    }

    conn.beginRequest(std::move(check.sanitized), head.head_bytes, check.head.content_length);
    const bool last = s.served + 1 >= options_.max_requests_per_connection || stopping_;
    bool client_closes = false;
    const bool ok = process_request(conn, last, client_closes, nullptr);
    if (conn.bodyTimedOut()) {
      conn.discardOutput();
      refuse(s.sock, {408, "body_timeout", "request body not received in time"});
      s.sock = -1;
      return;
    }
    conn.flush();
    // A body the handler did not read (a 401 before reading) would be parsed as the next
    // request: close instead, but linger so that a client still sending it reads the answer.
    if (ok && !conn.broken() && !conn.bodyConsumed()) {
      lingeringClose(std::exchange(s.sock, -1), 2000, 16u << 20);
      return;
    }
    if (!ok || client_closes || last || conn.broken()) return;
    ++s.served;
    s.paced = false;
    s.idle_deadline = Clock::now() + std::chrono::milliseconds(options_.keep_alive_timeout_ms);
  }
}

bool GuardedServer::park(const std::shared_ptr<Session>& s) {
  const bool head_started = s->conn.headStarted();
  const auto deadline = head_started ? s->conn.headDeadline() : s->idle_deadline;
  return parker_->park(s->sock, deadline, [this, s, head_started](FdParker::Wake wake) {
    if (wake == FdParker::Wake::kReadable) return resume(s);
    if (wake == FdParker::Wake::kDeadline && head_started) {
      // Non-blocking best effort: this runs on the parker's thread.
      const HeadRejection timeout = Connection::headTimeout();
      if (on_reject_) on_reject_(timeout);
      const std::string response = rawResponse(timeout.status, timeout.reason, timeout.message);
      [[maybe_unused]] const auto n = ::send(s->sock, response.data(), response.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
    }
    // Idle too long, or stopping: the session closes with its last reference.
  });
}

void GuardedServer::resume(const std::shared_ptr<Session>& s) {
  std::lock_guard lock(pool_mutex_);
  if (!pool_ || stopping_) return;  // shutting down: the session closes
  pool_->enqueue([this, s] {
    if (tl_shed_connection) {
      // No thread free and the wait bound reached: refuse, as a new connection would be.
      if (on_reject_) on_reject_(HeadRejection{503, "overloaded", "server busy"});
      const std::string response = rawResponse(503, "overloaded", "server busy; retry shortly");
      [[maybe_unused]] const auto n = ::send(s->sock, response.data(), response.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
      return;
    }
    serve(s);
  });
}

}  // namespace semmap::api

// Attacks on the hardened HTTP front, over raw loopback sockets: each known flaw of Debian's
// cpp-httplib 0.11.4 gets a request that exploits it. The server must answer 4xx (or close),
// stay up, and keep serving other clients.
#include "api/guarded_server.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <condition_variable>
#include <memory>
#include <mutex>
#include <functional>
#include <thread>
#include <vector>

#include "pipeline/error.hpp"
#include "tests/api/raw_client.hpp"

namespace semmap::api {
namespace {

using namespace std::chrono_literals;
using test::RawConnection;
using test::simpleGet;
using test::statusOf;

ConnectionOptions fastOptions() {
  ConnectionOptions o;
  o.head_timeout_ms = 300;
  o.read_timeout_ms = 300;
  o.keep_alive_timeout_ms = 2000;
  o.threads = 8;
  return o;
}

/// A GuardedServer with three routes, listening on a free loopback port.
class Running {
 public:
  /// `extra_routes` are added before the server starts listening.
  explicit Running(ConnectionOptions options = fastOptions(),
                   const std::function<void(GuardedServer&)>& extra_routes = {})
      : server_(std::move(options), [this](const HeadRejection& r) {
          rejected_++;
          last_reason_ = r.reason;
        }) {
    server_.Get("/ok", [](const httplib::Request&, httplib::Response& res) { res.set_content("ok", "text/plain"); });
    server_.Get("/whoami", [](const httplib::Request& req, httplib::Response& res) {
      res.set_content(req.remote_addr + "|" + req.get_header_value("REMOTE_ADDR"), "text/plain");
    });
    server_.Post("/echo", [](const httplib::Request& req, httplib::Response& res) {
      res.set_content(std::to_string(req.body.size()), "text/plain");
    });
    if (extra_routes) extra_routes(server_);
    port_ = server_.bindTo("127.0.0.1", 0);
    thread_ = std::thread([this] { server_.listen_after_bind(); });
    // httplib's stop() is lost before its accept loop runs: wait for it, so that a test which
    // ends without a request cannot leave the destructor waiting for ever.
    while (!server_.is_running()) std::this_thread::sleep_for(1ms);
  }
  ~Running() {
    server_.shutdownGracefully();
    thread_.join();
  }
  int port() const { return port_; }
  GuardedServer& server() { return server_; }
  int rejected() const { return rejected_.load(); }
  std::string lastReason() const { return last_reason_; }

 private:
  GuardedServer server_;
  std::thread thread_;
  int port_ = 0;
  std::atomic<int> rejected_{0};
  std::string last_reason_;
};

/// Sends `bytes` on a fresh connection; returns the status answered (0 if none) and whether
/// the server then closed the connection.
std::pair<int, bool> attack(int port, const std::string& bytes) {
  RawConnection c(port);
  EXPECT_TRUE(c.ok());
  c.send(bytes);
  const std::string reply = c.receive(3s, "\r\n\r\n");
  const bool closed = c.closedByPeer(3s);
  return {statusOf(reply), closed};
}

struct Attack {
  const char* name;
  std::string bytes;
  int status;
};

/// gtest prints a parameter in test listings and failures: the name, not the raw attack bytes.
void PrintTo(const Attack& a, std::ostream* os) { *os << a.name; }

class AttackTest : public ::testing::TestWithParam<Attack> {};

TEST_P(AttackTest, IsRefusedWhileOthersAreStillServed) {
  Running s;
  const Attack& a = GetParam();
  const auto [status, closed] = attack(s.port(), a.bytes);
  EXPECT_EQ(status, a.status) << a.name;
  EXPECT_TRUE(closed) << a.name << ": connection left open";
  EXPECT_GE(s.rejected(), 1);
  EXPECT_EQ(simpleGet(s.port(), "/ok"), 200) << a.name << ": server stopped serving";
}

std::string manyHeaders(int n) {
  std::string h = "GET /ok HTTP/1.1\r\nHost: x\r\n";
  for (int i = 0; i < n; ++i) h += "X-Filler-" + std::to_string(i) + ": y\r\n";
  return h + "\r\n";
}

INSTANTIATE_TEST_SUITE_P(
    Cves, AttackTest,
    ::testing::Values(
        // CVE-2025-53628: no line-length limit (the line never ends; we stop at 8 KiB).
        Attack{"endless_request_line", "GET /" + std::string(20000, 'a'), 414},
        Attack{"endless_header_line", "GET /ok HTTP/1.1\r\nX-Long: " + std::string(20000, 'b'), 431},
        // No cap on the number of header fields.
        Attack{"header_count", manyHeaders(500), 431},
        // CVE-2025-46728: unbounded chunked body.
        Attack{"chunked_body", "POST /echo HTTP/1.1\r\nHost: x\r\nTransfer-Encoding: chunked\r\n\r\n100000\r\n" + std::string(4096, 'c'), 501},
        // CVE-2026-45352: negative chunk size.
        Attack{"negative_chunk", "POST /echo HTTP/1.1\r\nHost: x\r\nTransfer-Encoding: chunked\r\n\r\n-10\r\nxx\r\n0\r\n\r\n", 501},
        // CVE-2025-46728: a body without any length, read until the client closes.
        Attack{"lengthless_body", "POST /echo HTTP/1.1\r\nHost: x\r\n\r\n" + std::string(4096, 'd'), 411},
        // CVE-2026-22776 / CVE-2026-28435: compressed bodies inflated past the payload limit.
        Attack{"gzip_body", "POST /echo HTTP/1.1\r\nHost: x\r\nContent-Encoding: gzip\r\nContent-Length: 4\r\n\r\n\x1f\x8b\x08\x00", 415},
        Attack{"brotli_body", "POST /echo HTTP/1.1\r\nHost: x\r\nContent-Encoding: br\r\nContent-Length: 4\r\n\r\nabcd", 415},
        Attack{"deflate_body", "POST /echo HTTP/1.1\r\nHost: x\r\nContent-Encoding: deflate\r\nContent-Length: 4\r\n\r\nabcd", 415},
        // CVE-2025-66570: client headers shadowing the server's REMOTE_ADDR / LOCAL_*.
        Attack{"remote_addr_spoof", "GET /whoami HTTP/1.1\r\nHost: x\r\nREMOTE_ADDR: 10.1.2.3\r\n\r\n", 400},
        Attack{"local_port_spoof", "GET /whoami HTTP/1.1\r\nHost: x\r\nlocal_port: 1\r\n\r\n", 400},
        // Payload limit announced up front.
        Attack{"huge_content_length", "POST /echo HTTP/1.1\r\nHost: x\r\nContent-Length: 99999999999\r\n\r\n", 413},
        // Parser confusion / smuggling shapes.
        Attack{"duplicate_content_length", "POST /echo HTTP/1.1\r\nContent-Length: 1\r\nContent-Length: 2\r\n\r\nab", 400},
        Attack{"bare_lf", "GET /ok HTTP/1.1\nHost: x\n\n", 400},
        Attack{"obs_fold", "GET /ok HTTP/1.1\r\nHost: x\r\n  folded\r\n\r\n", 400},
        Attack{"http2_preface", "PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n", 400},
        Attack{"absolute_target", "GET http://other.example/ HTTP/1.1\r\n\r\n", 400},
        // A raw '=' inside a value: httplib would keep its last piece (tarmac=x=vehicle → vehicle).
        Attack{"equals_in_value", "GET /ok?class=tarmac=garbage=vehicle HTTP/1.1\r\nHost: x\r\n\r\n", 400},
        Attack{"method_not_served", "PUT /ok HTTP/1.1\r\nContent-Length: 0\r\n\r\n", 501}),
    [](const ::testing::TestParamInfo<Attack>& info) { return std::string(info.param.name); });

TEST(GuardedServer, ServesTheRealPeerAddress) {
  Running s;
  RawConnection c(s.port());
  c.send("GET /whoami HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n");
  const std::string reply = c.receive(3s);
  EXPECT_EQ(statusOf(reply), 200);
  EXPECT_NE(reply.find("\r\n\r\n127.0.0.1|127.0.0.1"), std::string::npos) << reply;
}

TEST(GuardedServer, AFloodWithoutLineBreaksIsCutOffEarly) {
  Running s;
  RawConnection c(s.port());
  std::size_t sent = 0;
  const std::string chunk(64 << 10, 'z');
  c.send("GET /");
  while (sent < (16u << 20) && c.send(chunk)) sent += chunk.size();
  // The server stopped reading long before 16 MB went through.
  EXPECT_LT(sent, 16u << 20);
  EXPECT_EQ(simpleGet(s.port(), "/ok"), 200);
}

TEST(GuardedServer, SlowlorisHeadTimesOutWithoutBlockingOthers) {
  Running s;
  RawConnection slow(s.port());
  slow.send("GET /ok HTTP/1.1\r\nHost: x\r\nX-Slow: ");
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_EQ(simpleGet(s.port(), "/ok"), 200);
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 250ms);
  const std::string reply = slow.receive(3s, "\r\n\r\n");
  EXPECT_EQ(statusOf(reply), 408);
  EXPECT_TRUE(slow.closedByPeer(2s));
}

TEST(GuardedServer, StalledBodyIsDropped) {
  Running s;
  RawConnection slow(s.port());
  slow.send("POST /echo HTTP/1.1\r\nHost: x\r\nContent-Length: 1000\r\n\r\n0123456789");
  const std::string reply = slow.receive(3s);
  EXPECT_EQ(statusOf(reply), 408) << reply;  // the client was too slow: not a malformed request
  EXPECT_NE(reply.find("body_timeout"), std::string::npos) << reply;
  EXPECT_TRUE(slow.closedByPeer(3s));
  EXPECT_EQ(simpleGet(s.port(), "/ok"), 200);
}

TEST(GuardedServer, RangeHeadersAreIgnoredNotParsed) {
  Running s;
  RawConnection c(s.port());
  c.send("GET /ok HTTP/1.1\r\nHost: x\r\nRange: bytes=99999999999999999999999-\r\nConnection: close\r\n\r\n");
  const std::string reply = c.receive(3s);
  EXPECT_EQ(statusOf(reply), 200);
  EXPECT_EQ(reply.substr(reply.size() - 2), "ok");
}

TEST(GuardedServer, KeepsConnectionsAliveAndAnswersPipelinedRequests) {
  Running s;
  {
    RawConnection c(s.port());
    // Three requests in one segment; the last asks to close, so the reply stream ends.
    const std::string get = "GET /ok HTTP/1.1\r\nHost: x\r\n";
    ASSERT_TRUE(c.send(get + "\r\n" + get + "\r\n" + get + "Connection: close\r\n\r\n"));
    const std::string replies = c.receive(3s);
    std::size_t count = 0;
    for (auto p = replies.find("HTTP/1.1 200"); p != std::string::npos; p = replies.find("HTTP/1.1 200", p + 1)) ++count;
    EXPECT_EQ(count, 3u) << replies;
  }
  RawConnection c(s.port());
  // More requests on the same connection than httplib's default of 5.
  for (int i = 0; i < 20; ++i) {
    ASSERT_TRUE(c.send("GET /ok HTTP/1.1\r\nHost: x\r\n\r\n")) << i;
    EXPECT_EQ(statusOf(c.receive(2s, "ok")), 200) << i;
  }
}

TEST(GuardedServer, PostBodiesArriveIntact) {
  Running s;
  RawConnection c(s.port());
  const std::string body(100000, 'q');
  c.send("POST /echo HTTP/1.1\r\nHost: x\r\nContent-Length: " + std::to_string(body.size()) + "\r\n\r\n" + body +
         "GET /ok HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n");
  const std::string replies = c.receive(3s);
  EXPECT_NE(replies.find("\r\n\r\n100000"), std::string::npos) << replies;
  EXPECT_NE(replies.rfind("ok"), std::string::npos);
}

/// A route whose handler blocks until released: threads that are really busy.
struct Gate {
  std::mutex m;
  std::condition_variable cv;
  int inside = 0;
  bool open = false;
  void add(GuardedServer& server) {
    server.Get("/slow", [this](const httplib::Request&, httplib::Response& res) {
      std::unique_lock lock(m);
      ++inside;
      cv.notify_all();
      cv.wait(lock, [&] { return open; });
      res.set_content("slow", "text/plain");
    });
  }
  bool waitInside(int n) {
    std::unique_lock lock(m);
    return cv.wait_for(lock, 5s, [&] { return inside >= n; });
  }
  void release() {
    std::lock_guard lock(m);
    open = true;
    cv.notify_all();
  }
};

TEST(GuardedServer, ShedsConnectionsBeyondTheWaitingBound) {
  ConnectionOptions o = fastOptions();
  o.threads = 2;
  o.max_waiting_connections = 1;
  Gate gate;
  Running s(o, [&](GuardedServer& server) { gate.add(server); });
  // Two requests being processed occupy both threads, a third connection waits; the fourth is refused.
  std::vector<std::unique_ptr<RawConnection>> busy;
  for (int i = 0; i < 2; ++i) {
    busy.push_back(std::make_unique<RawConnection>(s.port()));
    busy.back()->send("GET /slow HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n");
  }
  ASSERT_TRUE(gate.waitInside(2));
  RawConnection waiting(s.port());
  std::this_thread::sleep_for(100ms);
  RawConnection refused(s.port());
  EXPECT_EQ(statusOf(refused.receive(2s, "\r\n\r\n")), 503);
  gate.release();  // frees the threads: the waiting connection is served
  waiting.send("GET /ok HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n");
  EXPECT_EQ(statusOf(waiting.receive(3s, "ok")), 200);
  for (auto& c : busy) EXPECT_EQ(statusOf(c->receive(3s, "slow")), 200);
}

TEST(GuardedServer, IdleKeepAliveClientsDoNotHoldTheThreads) {
  ConnectionOptions o = fastOptions();
  o.threads = 2;
  o.max_waiting_connections = 4;
  o.keep_alive_timeout_ms = 5000;
  Running s(o);
  // Twenty clients keep their connections open after one request, idle, each of them long
  // enough to hold a thread for 5 s if idle connections kept theirs.
  std::vector<std::unique_ptr<RawConnection>> idle;
  for (int i = 0; i < 20; ++i) {
    idle.push_back(std::make_unique<RawConnection>(s.port()));
    idle.back()->send("GET /ok HTTP/1.1\r\nHost: x\r\n\r\n");
    ASSERT_EQ(statusOf(idle.back()->receive(3s, "ok")), 200) << "client " << i;
  }
  // Others are still served, at once, while they idle.
  const auto t0 = std::chrono::steady_clock::now();
  for (int i = 0; i < 10; ++i) EXPECT_EQ(simpleGet(s.port(), "/ok"), 200) << i;
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 2s);
  EXPECT_GT(s.server().parkedConnections(), 0u);
  // An idle client that comes back is served on its own connection.
  idle.front()->send("GET /ok HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n");
  EXPECT_EQ(statusOf(idle.front()->receive(3s, "ok")), 200);
}

TEST(GuardedServer, SlowHeadsWaitParkedAndStillTimeOut) {
  ConnectionOptions o = fastOptions();
  o.threads = 2;
  o.max_waiting_connections = 4;
  o.head_timeout_ms = 1500;
  Running s(o);
  // Thirty slowloris connections, each with part of a head: more than threads + waiting.
  std::vector<std::unique_ptr<RawConnection>> slow;
  for (int i = 0; i < 30; ++i) {
    slow.push_back(std::make_unique<RawConnection>(s.port()));
    slow.back()->send("GET /ok HTTP/1.1\r\nHo");
    std::this_thread::sleep_for(2ms);
  }
  for (int i = 0; i < 5; ++i) EXPECT_EQ(simpleGet(s.port(), "/ok"), 200) << i;
  // Their deadline still holds: each is answered 408 when it passes.
  for (auto& c : slow) EXPECT_EQ(statusOf(c->receive(4s, "\r\n\r\n")), 408);
}

TEST(GuardedServer, ShutdownDoesNotWaitForIdleKeepAlive) {
  ConnectionOptions o = fastOptions();
  o.keep_alive_timeout_ms = 60000;
  auto s = std::make_unique<Running>(o);
  RawConnection idle(s->port());
  idle.send("GET /ok HTTP/1.1\r\nHost: x\r\n\r\n");
  ASSERT_EQ(statusOf(idle.receive(2s, "ok")), 200);
  const auto t0 = std::chrono::steady_clock::now();
  s.reset();  // shutdownGracefully + join
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 2s);
}

TEST(GuardedServer, ManyConcurrentClients) {
  Running s;
  std::atomic<int> ok{0};
  std::vector<std::thread> clients;
  for (int t = 0; t < 16; ++t)
    clients.emplace_back([&] {
      RawConnection c(s.port());
      for (int i = 0; i < 25; ++i) {
        if (!c.send("GET /ok HTTP/1.1\r\nHost: x\r\n\r\n")) return;
        if (statusOf(c.receive(3s, "ok")) == 200) ++ok;
      }
    });
  for (auto& t : clients) t.join();
  EXPECT_EQ(ok.load(), 16 * 25);
}

TEST(ConnectionOptions, ValidatesItself) {
  std::string why;
  EXPECT_TRUE(ConnectionOptions{}.isValid(&why));
  ConnectionOptions bad;
  bad.threads = 0;
  EXPECT_FALSE(bad.isValid(&why));
  EXPECT_NE(why.find("threads"), std::string::npos);
  EXPECT_THROW({ GuardedServer server(bad); }, Error);
}

}  // namespace
}  // namespace semmap::api

namespace semmap::api {
namespace {

/// Most requests in a /slow handler at the same moment, over `clients` parallel clients.
int mostAtOnce(ConnectionOptions options, int clients) {
  std::atomic<int> now{0}, most{0};
  Running s(std::move(options), [&](GuardedServer& server) {
    server.Get("/slow", [&](const httplib::Request&, httplib::Response& res) {
      const int n = ++now;
      for (int m = most.load(); n > m && !most.compare_exchange_weak(m, n);) {
      }
      std::this_thread::sleep_for(30ms);
      --now;
      res.set_content("slow", "text/plain");
    });
  });
  std::vector<std::thread> threads;
  std::atomic<int> ok{0};
  for (int i = 0; i < clients; ++i)
    threads.emplace_back([&] {
      for (int k = 0; k < 3; ++k) ok += simpleGet(s.port(), "/slow") == 200 ? 1 : 0;
    });
  for (auto& t : threads) t.join();
  EXPECT_EQ(ok.load(), clients * 3);
  return most.load();
}

TEST(GuardedServer, AdmitsAtMostMaxActiveRequestsAtOnce) {
  ConnectionOptions limited = fastOptions();
  limited.max_active_requests = 1;
  EXPECT_EQ(mostAtOnce(limited, 4), 1);
  EXPECT_GT(mostAtOnce(fastOptions(), 4), 1);  // unlimited: they overlap
  ConnectionOptions bad = fastOptions();
  bad.max_active_requests = 5000;
  EXPECT_FALSE(bad.isValid());
}

TEST(GuardedServer, CapsTheRequestRate) {
  // 60 requests over 3 clients at 200/s with a burst of 5: at least 55 intervals (275 ms),
  // waking at each slot or on a 5 ms grid.
  for (const double tick_ms : {0.0, 5.0}) {
    ConnectionOptions capped = fastOptions();
    capped.max_requests_per_s = 200;
    capped.request_burst = 5;
    capped.request_tick_ms = tick_ms;
    Running s(capped);
    const auto start = std::chrono::steady_clock::now();
    std::vector<std::thread> clients;
    std::atomic<int> ok{0};
    for (int c = 0; c < 3; ++c)
      clients.emplace_back([&] {
        for (int i = 0; i < 20; ++i) ok += simpleGet(s.port(), "/ok") == 200 ? 1 : 0;
      });
    for (auto& t : clients) t.join();
    EXPECT_EQ(ok.load(), 60) << tick_ms;
    EXPECT_GE(std::chrono::steady_clock::now() - start, 275ms) << tick_ms;
  }
  for (const double bad_rate : {-1.0, std::nan(""), 2e7}) {
    ConnectionOptions bad = fastOptions();
    bad.max_requests_per_s = bad_rate;
    EXPECT_FALSE(bad.isValid()) << bad_rate;
  }
  ConnectionOptions no_burst = fastOptions();
  no_burst.request_burst = 0;
  EXPECT_FALSE(no_burst.isValid());
  ConnectionOptions floor_without_cap = fastOptions();
  floor_without_cap.min_requests_per_s = 100;
  EXPECT_FALSE(floor_without_cap.isValid());
  ConnectionOptions floor_above_cap = fastOptions();
  floor_above_cap.max_requests_per_s = 100;
  floor_above_cap.min_requests_per_s = 200;
  EXPECT_FALSE(floor_above_cap.isValid());
  floor_above_cap.min_requests_per_s = 50;
  EXPECT_TRUE(floor_above_cap.isValid());
  for (const double bad_tick : {-1.0, std::nan(""), 101.0}) {
    ConnectionOptions bad = fastOptions();
    bad.request_tick_ms = bad_tick;
    EXPECT_FALSE(bad.isValid()) << bad_tick;
  }
}

TEST(GuardedServer, ACapLoweredWhileServingSpacesTheNextRequests) {
  ConnectionOptions capped = fastOptions();
  capped.max_requests_per_s = 1000;
  capped.request_burst = 1;
  Running s(capped);
  ASSERT_NE(s.server().pacer(), nullptr);
  EXPECT_EQ(simpleGet(s.port(), "/ok"), 200);
  s.server().pacer()->setRate(50);  // 20 ms apart: 10 more requests take at least 180 ms
  const auto start = std::chrono::steady_clock::now();
  for (int i = 0; i < 10; ++i) EXPECT_EQ(simpleGet(s.port(), "/ok"), 200);
  EXPECT_GE(std::chrono::steady_clock::now() - start, 180ms);
  GuardedServer uncapped(fastOptions());  // never listens
  EXPECT_EQ(uncapped.pacer(), nullptr);
}

}  // namespace
}  // namespace semmap::api

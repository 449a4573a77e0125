#include "api/server.hpp"

#include <gtest/gtest.h>
#include <httplib.h>

#include <condition_variable>
#include <filesystem>
#include <functional>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include "api/base64.hpp"
#include "pipeline/error.hpp"
#include "tests/api/map_fixture.hpp"
#include "tests/api/raw_client.hpp"
#include "tests/common/test_data.hpp"

namespace semmap::api {
namespace {

using namespace std::chrono_literals;
using nlohmann::json;

/// The real map, except that nearest() fails the way we tell it to.
class FaultyMap : public SemanticMap {
 public:
  explicit FaultyMap(SemanticMap& inner) : inner_(inner) {}
  enum class Fault { kNone, kStdException, kCorruptTile, kBadArgument } fault = Fault::kNone;

  std::vector<VoxelHit> nearest(const NearestQuery& q) const override {
    switch (fault) {
      case Fault::kStdException: throw std::runtime_error("SECRET-/var/lib/semmap/tile_7.blob");
      case Fault::kCorruptTile: throw Error(ErrorKind::kCorrupt, "/var/lib/semmap/SECRET.db", "tile 7 truncated");
      case Fault::kBadArgument: throw Error(ErrorKind::kInvalidArgument, "k", "store says no");
      case Fault::kNone: break;
    }
    return inner_.nearest(q);
  }
  std::int64_t beginRun(const std::string& s, const std::string& m) override { return inner_.beginRun(s, m); }
  bool integrate(std::int64_t r, const LabelledScan& s, const Pose& p, const IntegrateOptions& o) override {
    return inner_.integrate(r, s, p, o);
  }
  void removeRun(std::int64_t r) override { inner_.removeRun(r); }
  void flush() override { inner_.flush(); }
  MapInfo info() const override { return inner_.info(); }
  std::vector<Eigen::AlignedBox3d> tileBounds() const override { return inner_.tileBounds(); }
  bool hasFrame(std::int64_t r, std::int64_t s) const override { return inner_.hasFrame(r, s); }
  std::string integrityCheck() const override { return inner_.integrityCheck(); }
  const ClassSet& classes() const override { return inner_.classes(); }
  std::vector<VoxelHit> box(const BoxQuery& q) const override { return inner_.box(q); }
  PlaceDescription describe(const Eigen::Vector3d& a, double r) const override { return inner_.describe(a, r); }
  PlaceDescription describe(const Eigen::Vector3d& a, double r, const DescribeOptions& o) const override {
    return inner_.describe(a, r, o);
  }
  std::optional<VoxelHit> voxelAt(const Eigen::Vector3d& e) const override { return inner_.voxelAt(e); }
  void forEachVoxel(const Eigen::AlignedBox3d& b, const std::function<void(const MapVoxel&)>& v) const override {
    inner_.forEachVoxel(b, v);
  }
  Costmap costmap(const CostmapRequest& r) const override {
    if (before_costmap) before_costmap();
    return inner_.costmap(r);
  }
  std::function<void()> before_costmap;  // runs in the serving thread before each costmap
  Eigen::Vector3d toEnu(const GeoPoint& p) const override { return inner_.toEnu(p); }
  GeoPoint toWgs84(const Eigen::Vector3d& e) const override { return inner_.toWgs84(e); }

 private:
  SemanticMap& inner_;
};

/// Accepts every frame.
class CountingSink : public FrameSink {
 public:
  SubmitResult submit(Frame, const std::string&) override {
    std::string id = "h";
    id += std::to_string(++count);
    return {true, id, "", false};
  }
  std::optional<FrameStatus> status(const std::string&) const override { return std::nullopt; }
  std::atomic<int> count{0};
};

struct Served {
  explicit Served(SemanticMap& map, ApiOptions options, FrameSink* sink)
      : server(map, metrics, sink, std::move(options), [this](const std::string& line) {
          std::lock_guard lock(log_mutex);
          log.push_back(line);
        }) {
    port = server.bind();
    thread = std::thread([this] { server.run(); });
  }
  ~Served() {
    server.stop();
    thread.join();
  }
  httplib::Client client() const {
    httplib::Client c("127.0.0.1", port);
    c.set_read_timeout(5, 0);
    return c;
  }
  std::string logText() {
    std::lock_guard lock(log_mutex);
    std::string all;
    for (const auto& l : log) all += l + "\n";
    return all;
  }
  Metrics metrics;
  ApiServer server;
  int port = 0;
  std::thread thread;
  std::mutex log_mutex;
  std::vector<std::string> log;
};

class ServerTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { fixture_ = new test::TestMap(test::makeTestMap("server")); }
  static void TearDownTestSuite() {
    delete fixture_;
    fixture_ = nullptr;
  }
  static ApiOptions options() {
    ApiOptions o;
    o.port = 0;
    o.access.write_token = "w-token-123";
    o.connection.threads = 8;
    return o;
  }
  static test::TestMap* fixture_;
  FaultyMap map_{*fixture_->map};
  CountingSink sink_;
};
test::TestMap* ServerTest::fixture_ = nullptr;

std::string frameBody() {
  std::string scan(16, '\0');
  const float p[4] = {5, 0, 0, 0.5f};
  std::memcpy(scan.data(), p, 16);
  return json{{"stamp_ns", 5},
              {"pose", {{"T_world_lidar", {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1}}}},
              {"scan", {{"data", base64Encode(scan)}}}}
      .dump();
}

TEST_F(ServerTest, AnswersQueriesAsJson) {
  Served s(map_, options(), &sink_);
  auto c = s.client();
  auto r = c.Get("/v1/nearest?class=pavement&x=0&y=0&k=2");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  EXPECT_EQ(r->get_header_value("Content-Type"), "application/json");
  EXPECT_EQ(r->get_header_value("X-Content-Type-Options"), "nosniff");
  EXPECT_EQ(json::parse(r->body)["results"].size(), 2u);
  for (const char* path : {"/v1/health", "/v1/map", "/v1/classes", "/v1/describe?x=5&y=0&radius_m=3",
                           "/v1/voxels?bbox=0,0,5,5&limit=5", "/v1/costmap?bbox=0,-5,14,5&costs=tarmac:254&format=png"}) {
    auto rr = c.Get(path);
    ASSERT_TRUE(rr) << path;
    EXPECT_EQ(rr->status, 200) << path << " " << rr->body;
  }
  auto head = c.Head("/v1/health");
  ASSERT_TRUE(head);
  EXPECT_EQ(head->status, 200);
  EXPECT_TRUE(head->body.empty());
}

TEST_F(ServerTest, TheRequestRateCapMovesBetweenItsFloorAndCeiling) {
  ApiOptions capped = options();
  capped.connection.max_requests_per_s = 5000;
  capped.connection.min_requests_per_s = 1000;
  Served s(map_, capped, &sink_);
  ASSERT_EQ(s.server.requestRateCap(), std::optional<double>(5000));
  EXPECT_TRUE(s.server.setRequestRateCap(2500));
  EXPECT_DOUBLE_EQ(*s.server.requestRateCap(), 2500);
  EXPECT_TRUE(s.server.setRequestRateCap(10));  // clamped to the floor
  EXPECT_DOUBLE_EQ(*s.server.requestRateCap(), 1000);
  EXPECT_TRUE(s.server.setRequestRateCap(1e9));  // and to the ceiling
  EXPECT_DOUBLE_EQ(*s.server.requestRateCap(), 5000);
  EXPECT_FALSE(s.server.setRequestRateCap(std::nan("")));
  EXPECT_DOUBLE_EQ(*s.server.requestRateCap(), 5000);
  auto c = s.client();
  EXPECT_EQ(c.Get("/v1/health")->status, 200);  // still serving

  Served uncapped(map_, options(), &sink_);
  EXPECT_EQ(uncapped.server.requestRateCap(), std::nullopt);
  EXPECT_FALSE(uncapped.server.setRequestRateCap(100));
}

TEST_F(ServerTest, LargeCostmapsAreBuiltOneAtATimeAndSmallOnesAreNotHeldUp) {
  std::mutex m;
  std::condition_variable cv;
  bool entered = false, release = false;
  map_.before_costmap = [&] {
    std::unique_lock lock(m);
    entered = true;
    cv.notify_all();
    cv.wait(lock, [&] { return release; });
  };
  Served s(map_, options(), &sink_);
  // 1,000 m x 1,000 m at 0.5 m: 4 M cells, over the 1 M-cell threshold for one at a time.
  const std::string large = "/v1/costmap?bbox=-500,-500,500,500&resolution_m=0.5&costs=tarmac:254&format=json";
  std::thread first([&] {
    auto c = s.client();
    auto r = c.Get(large);
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 200);
    const json body = json::parse(r->body);
    EXPECT_EQ(body["cells"].size(), 2000u * 2000u);
  });
  {
    std::unique_lock lock(m);
    ASSERT_TRUE(cv.wait_for(lock, 30s, [&] { return entered; }));
  }
  auto c = s.client();
  auto busy = c.Get(large);
  ASSERT_TRUE(busy);
  EXPECT_EQ(busy->status, 503) << busy->body;
  EXPECT_EQ(busy->get_header_value("Retry-After"), "1");
  EXPECT_EQ(json::parse(busy->body)["error"]["code"], "busy") << busy->body;
  {
    std::lock_guard lock(m);
    release = true;  // a small one runs alongside without waiting
  }
  cv.notify_all();
  auto small = c.Get("/v1/costmap?bbox=0,-5,14,5&costs=tarmac:254&format=json");
  ASSERT_TRUE(small);
  EXPECT_EQ(small->status, 200);
  first.join();
  map_.before_costmap = nullptr;
}

TEST_F(ServerTest, StopsWhenStoppedBeforeItsAcceptLoopRuns) {
  // Served starts run() on a thread and its destructor stops at once: httplib ignores a stop
  // that comes before its accept loop, which used to leave run() (and this test) hanging.
  for (int i = 0; i < 20; ++i) Served s(map_, options(), &sink_);
  Metrics metrics;
  ApiServer never_run(map_, metrics, &sink_, options());
  never_run.bind();
  never_run.stop();
  never_run.run();  // returns at once
  SUCCEED();
}

TEST_F(ServerTest, ClientErrorsAreJsonNamingTheField) {
  Served s(map_, options(), &sink_);
  auto c = s.client();
  auto r = c.Get("/v1/nearest?class=lava&x=0&y=0");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 400);
  const json e = json::parse(r->body)["error"];
  EXPECT_EQ(e["field"], "class");
  EXPECT_NE(e["message"].get<std::string>().find("pavement"), std::string::npos);
  auto missing = c.Get("/v1/no-such-thing");
  ASSERT_TRUE(missing);
  EXPECT_EQ(missing->status, 404);
  EXPECT_EQ(json::parse(missing->body)["error"]["code"], "not_found");
  auto bad_id = c.Get("/v1/frames/../../etc/passwd");
  ASSERT_TRUE(bad_id);
  EXPECT_EQ(bad_id->status, 404);
}

TEST_F(ServerTest, ServerFaultsAre500WithoutInternals) {
  Served s(map_, options(), &sink_);
  auto c = s.client();
  for (auto fault : {FaultyMap::Fault::kStdException, FaultyMap::Fault::kCorruptTile}) {
    map_.fault = fault;
    auto r = c.Get("/v1/nearest?class=pavement&x=0&y=0");
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 500);
    EXPECT_EQ(r->body.find("SECRET"), std::string::npos) << r->body;
    for (const auto& [name, value] : r->headers) {
      EXPECT_EQ(value.find("SECRET"), std::string::npos) << name;
      EXPECT_NE(name, "EXCEPTION_WHAT");  // CVE-2026-28434
    }
  }
  EXPECT_NE(s.logText().find("SECRET"), std::string::npos) << "the detail belongs in the server log";
  map_.fault = FaultyMap::Fault::kBadArgument;
  auto r = c.Get("/v1/nearest?class=pavement&x=0&y=0");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 400);
  map_.fault = FaultyMap::Fault::kNone;
  EXPECT_EQ(c.Get("/v1/nearest?class=pavement&x=0&y=0")->status, 200);
}

TEST_F(ServerTest, UploadsNeedTheWriteToken) {
  Served s(map_, options(), &sink_);
  auto c = s.client();
  auto none = c.Post("/v1/frames", frameBody(), "application/json");
  ASSERT_TRUE(none);
  EXPECT_EQ(none->status, 401);
  EXPECT_EQ(none->get_header_value("WWW-Authenticate"), "Bearer realm=\"semmap\"");
  auto wrong = c.Post("/v1/frames", {{"Authorization", "Bearer w-token-124"}}, frameBody(), "application/json");
  ASSERT_TRUE(wrong);
  EXPECT_EQ(wrong->status, 401);
  auto right = c.Post("/v1/frames", {{"Authorization", "Bearer w-token-123"}}, frameBody(), "application/json");
  ASSERT_TRUE(right);
  EXPECT_EQ(right->status, 202) << right->body;
  EXPECT_EQ(right->get_header_value("Location"), "/v1/frames/h1");
  EXPECT_EQ(sink_.count.load(), 1);
}

TEST_F(ServerTest, UnauthenticatedUploadIsRefusedBeforeItsBodyIsRead) {
  Served s(map_, options(), &sink_);
  test::RawConnection raw(s.port);
  raw.send("POST /v1/frames HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nContent-Length: 50000000\r\n\r\n");
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_EQ(test::statusOf(raw.receive(3s, "\r\n\r\n")), 401);
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 1s);
  EXPECT_TRUE(raw.closedByPeer(2s));
}

TEST_F(ServerTest, ExpectContinueWithAWrongTokenGetsTheRefusalNotAnInvitation) {
  Served s(map_, options(), &sink_);
  test::RawConnection raw(s.port);
  raw.send("POST /v1/frames HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer wrong\r\nExpect: 100-continue\r\n"
           "Content-Type: application/json\r\nContent-Length: 5000\r\n\r\n");
  const std::string reply = raw.receive(3s, "\r\n\r\n");
  EXPECT_EQ(test::statusOf(reply), 401) << reply;
  EXPECT_EQ(reply.find("100 Continue"), std::string::npos) << reply;
  // With the right token the client is invited to send its body.
  test::RawConnection ok(s.port);
  ok.send("POST /v1/frames HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer w-token-123\r\nExpect: 100-continue\r\n"
          "Content-Type: application/json\r\nContent-Length: 5000\r\n\r\n");
  EXPECT_EQ(test::statusOf(ok.receive(3s, "\r\n\r\n")), 100);
}

TEST_F(ServerTest, UploadsAreForbiddenWithoutAConfiguredToken) {
  ApiOptions o = options();
  o.access.write_token.clear();
  Served s(map_, o, &sink_);
  auto r = s.client().Post("/v1/frames", {{"Authorization", "Bearer anything"}}, frameBody(), "application/json");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 403);
}

TEST_F(ServerTest, ClosedReadsNeedAToken) {
  ApiOptions o = options();
  o.access.reads_open = false;
  o.access.read_token = "r-token";
  Served s(map_, o, &sink_);
  auto c = s.client();
  EXPECT_EQ(c.Get("/v1/nearest?class=pavement&x=0&y=0")->status, 401);
  EXPECT_EQ(c.Get("/metrics")->status, 401);
  EXPECT_EQ(c.Get("/v1/nearest?class=pavement&x=0&y=0", {{"Authorization", "Bearer r-token"}})->status, 200);
  EXPECT_EQ(c.Get("/v1/map", {{"Authorization", "Bearer w-token-123"}})->status, 200);
  EXPECT_EQ(c.Get("/v1/health")->status, 200);
}

TEST_F(ServerTest, OptionsListsTheMethodsAndAnswersCorsPreflightsForAllowedOrigins) {
  {
    Served s(map_, options(), &sink_);  // no CORS configured
    auto c = s.client();
    const auto r = c.Options("/v1/nearest");
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 204);
    EXPECT_EQ(r->get_header_value("Allow"), "GET, HEAD, OPTIONS");
    EXPECT_EQ(c.Options("/v1/frames")->get_header_value("Allow"), "POST, OPTIONS");
    EXPECT_EQ(c.Options("/nowhere")->status, 404);
    const auto get = c.Get("/v1/health", {{"Origin", "https://ui.example"}});
    EXPECT_FALSE(get->has_header("Access-Control-Allow-Origin"));
  }
  ApiOptions o = options();
  o.cors_origins = {"https://ui.example"};
  Served s(map_, o, &sink_);
  auto c = s.client();
  const auto pre = c.Options("/v1/nearest", {{"Origin", "https://ui.example"}, {"Access-Control-Request-Method", "GET"}});
  ASSERT_TRUE(pre);
  EXPECT_EQ(pre->status, 204);
  EXPECT_EQ(pre->get_header_value("Access-Control-Allow-Origin"), "https://ui.example");
  EXPECT_NE(pre->get_header_value("Access-Control-Allow-Headers").find("Authorization"), std::string::npos);
  const auto get = c.Get("/v1/nearest?class=pavement&x=0&y=0", {{"Origin", "https://ui.example"}});
  EXPECT_EQ(get->status, 200);
  EXPECT_EQ(get->get_header_value("Access-Control-Allow-Origin"), "https://ui.example");
  EXPECT_EQ(get->get_header_value("Vary"), "Origin");
  const auto other = c.Get("/v1/nearest?class=pavement&x=0&y=0", {{"Origin", "https://evil.example"}});
  EXPECT_FALSE(other->has_header("Access-Control-Allow-Origin"));
  const auto other_pre = c.Options("/v1/nearest", {{"Origin", "https://evil.example"}});
  EXPECT_FALSE(other_pre->has_header("Access-Control-Allow-Methods"));
}

TEST_F(ServerTest, MetricsCountRequestsByRouteAndStatus) {
  Served s(map_, options(), &sink_);
  auto c = s.client();
  for (int i = 0; i < 3; ++i) c.Get("/v1/nearest?class=pavement&x=0&y=0");
  c.Get("/v1/nearest?class=lava&x=0&y=0");
  test::RawConnection raw(s.port);
  raw.send("GET / HTTP/1.1\r\nREMOTE_ADDR: 1.2.3.4\r\n\r\n");
  raw.receive(2s, "\r\n\r\n");
  const std::string text = c.Get("/metrics")->body;
  EXPECT_NE(text.find("semmap_http_requests_total{route=\"/v1/nearest\",status=\"200\"} 3\n"), std::string::npos) << text;
  EXPECT_NE(text.find("semmap_http_requests_total{route=\"/v1/nearest\",status=\"400\"} 1\n"), std::string::npos);
  EXPECT_NE(text.find("semmap_http_rejected_total{reason=\"reserved_header\"} 1\n"), std::string::npos);
  EXPECT_NE(text.find("semmap_http_request_duration_seconds_bucket{route=\"/v1/nearest\",status=\"2xx\",le=\"+Inf\"} 3\n"),
            std::string::npos);
  EXPECT_NE(text.find("semmap_http_request_duration_seconds_bucket{route=\"/v1/nearest\",status=\"4xx\",le=\"+Inf\"} 1\n"),
            std::string::npos);
}

TEST_F(ServerTest, ServesTheViewerWithAContentSecurityPolicy) {
  const std::string dir = test::tempDir("web");
  std::ofstream(dir + "/index.html") << "<!doctype html><title>semmap</title>";
  std::ofstream(dir + "/viewer.js") << "console.log(1);";
  ApiOptions o = options();
  o.web_dir = dir;
  Served s(map_, o, &sink_);
  auto c = s.client();
  auto index = c.Get("/");
  ASSERT_TRUE(index);
  EXPECT_EQ(index->status, 200);
  EXPECT_NE(index->body.find("semmap"), std::string::npos);
  EXPECT_NE(index->get_header_value("Content-Security-Policy").find("default-src 'self'"), std::string::npos);
  EXPECT_EQ(c.Get("/web/viewer.js")->status, 200);
  EXPECT_EQ(c.Get("/web/viewer.css")->status, 404);  // not in the folder
  EXPECT_EQ(c.Get("/web/..%2f..%2fetc%2fpasswd")->status, 404);
}

TEST_F(ServerTest, HttplibDefaultsProfileStillRefusesWhatPreRoutingCanSee) {
  ApiOptions o = options();
  o.profile = HttpProfile::kHttplibDefaults;
  Served s(map_, o, &sink_);
  EXPECT_EQ(test::simpleGet(s.port, "/v1/health"), 200);
  test::RawConnection chunked(s.port);
  chunked.send("POST /v1/frames HTTP/1.1\r\nHost: x\r\nTransfer-Encoding: chunked\r\n\r\n5\r\nhello\r\n0\r\n\r\n");
  EXPECT_EQ(test::statusOf(chunked.receive(3s, "\r\n\r\n")), 501);
  test::RawConnection spoof(s.port);
  spoof.send("GET /v1/health HTTP/1.1\r\nHost: x\r\nREMOTE_ADDR: 10.0.0.1\r\n\r\n");
  EXPECT_EQ(test::statusOf(spoof.receive(3s, "\r\n\r\n")), 400);
}

TEST_F(ServerTest, EveryEndpointIsInTheOpenApiDocument) {
  std::ifstream in(test::sourceDir() + "/api/openapi.yaml");
  ASSERT_TRUE(in) << "api/openapi.yaml missing";
  std::stringstream yaml;
  yaml << in.rdbuf();
  ApiOptions o = options();
  o.web_dir = test::tempDir("web-openapi");
  std::ofstream(o.web_dir + "/index.html") << "<!doctype html>";
  Served s(map_, o, &sink_);
  auto c = s.client();
  // Each documented path, and a request that the server must route (not 404).
  const std::pair<const char*, const char*> endpoints[] = {
      {"/v1/health", "/v1/health"},
      {"/v1/map", "/v1/map"},
      {"/v1/classes", "/v1/classes"},
      {"/v1/nearest", "/v1/nearest?class=tarmac&x=0&y=0"},
      {"/v1/voxels", "/v1/voxels?bbox=0,0,1,1"},
      {"/v1/describe", "/v1/describe?x=0&y=0"},
      {"/v1/costmap", "/v1/costmap?bbox=0,0,4,4&costs=tarmac:1"},
      {"/v1/export", "/v1/export?format=geojson"},
      {"/v1/frames/{id}", nullptr},
      {"/metrics", "/metrics"},
      {"/", "/"}};
  for (const auto& [path, probe] : endpoints) {
    EXPECT_NE(yaml.str().find(std::string("\n  ") + path + ":\n"), std::string::npos) << path << " not documented";
    if (!probe) continue;
    auto r = c.Get(probe);
    ASSERT_TRUE(r) << probe;
    EXPECT_EQ(r->status, 200) << probe << " " << r->body;
  }
  EXPECT_NE(yaml.str().find("\n  /v1/frames:\n"), std::string::npos);
  auto unknown_frame = c.Get("/v1/frames/h1");  // routed; the sink does not know the id
  EXPECT_EQ(unknown_frame->status, 404);
  EXPECT_NE(unknown_frame->body.find("no frame"), std::string::npos) << unknown_frame->body;
}

TEST(ApiOptions, ValidatesItself) {
  std::string why;
  ApiOptions o;
  EXPECT_TRUE(o.isValid(&why));
  o.access.reads_open = false;
  EXPECT_FALSE(o.isValid(&why));
  EXPECT_NE(why.find("token"), std::string::npos);
  o = ApiOptions{};
  o.port = 70000;
  EXPECT_FALSE(o.isValid(&why));
  o = ApiOptions{};
  o.cors_origins = {"https://ui.example", "*"};
  EXPECT_TRUE(o.isValid(&why)) << why;
  o.cors_origins = {"ui.example"};
  EXPECT_FALSE(o.isValid(&why));
  EXPECT_NE(why.find("cors_origins"), std::string::npos);
}

}  // namespace
}  // namespace semmap::api

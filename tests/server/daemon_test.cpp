#include "server/daemon.hpp"

#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>
#include <thread>

#include "pipeline/error.hpp"
#include "tests/common/test_data.hpp"
// After Eigen (via the headers above): httplib.h brings in <resolv.h>, whose `_res` macro
// breaks Eigen headers included after it.
#include <httplib.h>

namespace semmap::daemon {
namespace {

std::string writeConfig(const std::string& text) {
  const std::string path = test::tempDir("daemon-config") + "/config.json";
  std::ofstream(path) << text;
  return path;
}

/// Expects applyConfigFile to fail naming `where` in its message.
void expectConfigError(const std::string& text, const std::string& where) {
  DaemonConfig c;
  try {
    applyConfigFile(writeConfig(text), c);
    ADD_FAILURE() << "accepted: " << text;
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(where), std::string::npos) << e.what();
  }
}

TEST(ApplyConfigFile, ReadsEverySection) {
  DaemonConfig c;
  applyConfigFile(writeConfig(R"({
      "map": "m.db", "model": "x.smm", "source": "sim:street?frames=3", "listen": "127.0.0.1:9001",
      "map_create": {"origin": [51.7, -1.2, 100], "resolution_m": 0.2},
      "map_options": {"memory_budget_mb": 64, "flush_every_frames": 200, "warm_up_s": 0, "sqlite_mmap_mb": 256},
      "ingest": {"queue_capacity": 3, "workers": 2, "replay_speed": 0, "loop_source": true, "worker_nice": -5,
                 "worker_policy": "fifo", "worker_slice_ms": 0.3, "segment_min_px": 20},
      "http": {"profile": "httplib-defaults", "threads": 32, "keep_alive_timeout_s": 1.5, "max_body_mb": 8,
               "cors_origins": ["https://ui.example"], "max_requests_per_s": 11000, "request_burst": 8,
               "min_requests_per_s": 6000,
               "request_tick_ms": 1},
      "auth": {"write_token": "w", "reads_open": false, "read_token": "r"},
      "limits": {"max_k": 10, "max_box_extent_m": 500}
    })"),
                  c);
  EXPECT_EQ(c.map_path, "m.db");
  EXPECT_EQ(c.model_path, std::optional<std::string>("x.smm"));
  EXPECT_EQ(c.http.port, 9001);
  EXPECT_DOUBLE_EQ(c.map_create.origin->lat_deg, 51.7);
  EXPECT_DOUBLE_EQ(c.map_create.resolution_m, 0.2);
  EXPECT_EQ(c.map.memory_budget_mb, 64u);
  EXPECT_EQ(c.map.sqlite_mmap_mb, 256u);
  EXPECT_EQ(c.map.flush_every_frames, 200u);
  EXPECT_DOUBLE_EQ(c.map.warm_up_s, 0.0);
  EXPECT_EQ(c.ingest.queue_capacity, 3u);
  EXPECT_EQ(c.ingest.workers, 2);
  EXPECT_TRUE(c.ingest.loop_source);
  EXPECT_EQ(c.ingest.worker_nice, -5);
  EXPECT_DOUBLE_EQ(c.ingest.worker_slice_ms, 0.3);
  EXPECT_DOUBLE_EQ(c.http.connection.max_requests_per_s, 11000);
  EXPECT_DOUBLE_EQ(c.http.connection.min_requests_per_s, 6000);
  EXPECT_EQ(c.http.connection.request_burst, 8u);
  EXPECT_DOUBLE_EQ(c.http.connection.request_tick_ms, 1.0);
  EXPECT_EQ(c.ingest.worker_policy, "fifo");
  EXPECT_EQ(c.ingest.segment_min_px, 20);
  EXPECT_DOUBLE_EQ(c.ingest.segment_k, 0.0);
  EXPECT_EQ(c.http.profile, api::HttpProfile::kHttplibDefaults);
  EXPECT_EQ(c.http.connection.threads, 32u);
  EXPECT_EQ(c.http.connection.keep_alive_timeout_ms, 1500);
  EXPECT_EQ(c.http.connection.limits.max_body_bytes, 8u << 20);
  EXPECT_EQ(c.http.cors_origins, std::vector<std::string>{"https://ui.example"});
  EXPECT_FALSE(c.http.access.reads_open);
  EXPECT_EQ(c.http.query.max_k, 10);
  EXPECT_DOUBLE_EQ(c.http.query.box.max_extent_m, 500);
  EXPECT_TRUE(c.isValid());
}

TEST(ApplyConfigFile, ReadsTheShippedRobotConfiguration) {
  // data/configs/robot-2core.json: what docs/api.md recommends and bench/http/run.sh measures.
  DaemonConfig c;
  applyConfigFile(test::sourceDir() + "/data/configs/robot-2core.json", c);
  EXPECT_GT(c.http.connection.max_requests_per_s, 0);
  EXPECT_GT(c.http.connection.request_tick_ms, 0);
  EXPECT_EQ(c.ingest.labeller_threads, 1);
  EXPECT_EQ(c.ingest.worker_policy, "idle");
}

TEST(ApplyConfigFile, NamesUnknownKeysWrongTypesAndBadValues) {
  expectConfigError(R"({"http": {"keep_alive_timout_s": 5}})", "http.keep_alive_timout_s");
  expectConfigError(R"({"ingest": {"workers": "two"}})", "ingest.workers");
  expectConfigError(R"({"ingest": {"queue_capacity": 0}})", "ingest.queue_capacity");
  expectConfigError(R"({"ingest": {"workers": 1.5}})", "ingest.workers");
  expectConfigError(R"({"map_create": {"origin": [95, 0, 0]}})", "map_create.origin");
  expectConfigError(R"({"http": {"profile": "fast"}})", "http.profile");
  expectConfigError(R"({"http": {"min_requests_per_s": -1}})", "http.min_requests_per_s");
  expectConfigError(R"({"ingest": {"worker_policy": "realtime"}})", "ingest.worker_policy");
  expectConfigError(R"({"ingest": {"worker_policy": "IDLE"}})", "ingest.worker_policy");
  expectConfigError(R"({"ingest": {"worker_nice": -21}})", "ingest.worker_nice");
  expectConfigError(R"({"ingest": {"worker_slice_ms": 0.05}})", "ingest.worker_slice_ms");
  expectConfigError(R"({"ingest": {"worker_slice_ms": 200}})", "ingest.worker_slice_ms");
  expectConfigError(R"({"ingest": {"segment_min_px": -1}})", "ingest.segment_min_px");
  expectConfigError(R"({"ingest": {"segment_min_px": 2.5}})", "ingest.segment_min_px");
  expectConfigError(R"({"ingest": {"segment_k": -50}})", "ingest.segment_k");
  expectConfigError(R"({"http": {"max_requests_per_s": -1}})", "http.max_requests_per_s");
  expectConfigError(R"({"http": {"request_burst": 0}})", "http.request_burst");
  expectConfigError(R"({"http": {"request_tick_ms": -1}})", "http.request_tick_ms");
  expectConfigError(R"({"http": {"cors_origins": "https://ui.example"}})", "http.cors_origins");
  expectConfigError(R"({"listen": "localhost"})", "listen");
  expectConfigError(R"({"mapp": "x.db"})", "mapp");
  expectConfigError("{not json", "not valid JSON");
  DaemonConfig c;
  EXPECT_THROW(applyConfigFile("/nonexistent/semmap.json", c), Error);
}

TEST(IngestLabellerOptions, TheModelsSegmentationUnlessTheConfigSetsOne) {
  std::ifstream in(test::sourceDir() + "/models/default.smm", std::ios::binary);
  const Model model = Model::read(in, "default.smm");
  IngestConfig c;
  c.labeller_threads = 1;
  LabellerOptions o = ingestLabellerOptions(c, model);
  EXPECT_EQ(o.threads, 1);
  EXPECT_TRUE(o.segmentation_from_model);
  c.segment_min_px = 20;  // k stays the model's
  o = ingestLabellerOptions(c, model);
  EXPECT_FALSE(o.segmentation_from_model);
  EXPECT_EQ(o.segmentation.min_size_px, 20);
  EXPECT_DOUBLE_EQ(o.segmentation.k, model.segmentation().k);
  c = IngestConfig{};
  c.segment_k = 120;  // the minimum stays the model's
  o = ingestLabellerOptions(c, model);
  EXPECT_DOUBLE_EQ(o.segmentation.k, 120);
  EXPECT_EQ(o.segmentation.min_size_px, model.segmentation().min_size_px);
  EXPECT_TRUE(o.isValid());
}

TEST(ApplyListen, ParsesHostsAndPorts) {
  DaemonConfig c;
  applyListen("0.0.0.0:8081", c);
  EXPECT_EQ(c.http.host, "0.0.0.0");
  EXPECT_EQ(c.http.port, 8081);
  applyListen("[::1]:0", c);
  EXPECT_EQ(c.http.host, "::1");
  EXPECT_EQ(c.http.port, 0);
  for (const char* bad : {"127.0.0.1", ":80", "127.0.0.1:", "127.0.0.1:99999", "127.0.0.1:8o", "127.0.0.1:-1"})
    EXPECT_THROW(applyListen(bad, c), Error) << bad;
}

TEST(ApplyEnvironment, OverridesTokensAndListen) {
  setenv("SEMMAP_WRITE_TOKEN", "env-token", 1);
  setenv("SEMMAP_READS_OPEN", "0", 1);
  setenv("SEMMAP_READ_TOKEN", "env-read", 1);
  setenv("SEMMAP_LISTEN", "127.0.0.1:7070", 1);
  DaemonConfig c;
  applyEnvironment(c);
  EXPECT_EQ(c.http.access.write_token, "env-token");
  EXPECT_EQ(c.http.access.read_token, "env-read");
  EXPECT_FALSE(c.http.access.reads_open);
  EXPECT_EQ(c.http.port, 7070);
  setenv("SEMMAP_READS_OPEN", "maybe", 1);
  EXPECT_THROW(applyEnvironment(c), Error);
  for (const char* v : {"SEMMAP_WRITE_TOKEN", "SEMMAP_READS_OPEN", "SEMMAP_READ_TOKEN", "SEMMAP_LISTEN"}) unsetenv(v);
}

TEST(DaemonConfig, ASourceNeedsAModel) {
  DaemonConfig c;
  c.map_path = "m.db";
  c.source = "sim:street";
  std::string why;
  EXPECT_FALSE(c.isValid(&why));
  EXPECT_NE(why.find("model"), std::string::npos);
}

TEST(Daemon, ServesAMapReadOnlyAndStopsCleanly) {
  DaemonConfig c;
  c.map_path = test::tempDir("daemon-run") + "/m.db";
  c.map_create.origin = GeoPoint{51.75197, -1.25775, 110.0};
  c.http.port = 0;
  c.http.connection.threads = 4;
  c.http.connection.max_requests_per_s = 5000;
  c.http.connection.min_requests_per_s = 100;  // no pipeline here: the cap stays fixed
  std::vector<std::string> log;
  Daemon d(c, [&log](const std::string& line) { log.push_back(line); });
  ASSERT_GT(d.port(), 0);
  d.setDriftScore(0.25);
  int code = -1;
  std::thread runner([&] { code = d.run(); });
  httplib::Client http("127.0.0.1", d.port());
  auto health = http.Get("/v1/health");
  for (int i = 0; i < 100 && !health; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    health = http.Get("/v1/health");
  }
  ASSERT_TRUE(health);
  EXPECT_EQ(health->status, 200);
  EXPECT_NE(health->body.find("\"ingest\":\"disabled\""), std::string::npos);
  auto metrics = http.Get("/metrics");
  ASSERT_TRUE(metrics);
  EXPECT_NE(metrics->body.find("semmap_calibration_drift_score 0.25"), std::string::npos);
  EXPECT_NE(metrics->body.find("\nsemmap_http_request_rate_cap 5000\n"), std::string::npos) << metrics->body;
  auto upload = http.Post("/v1/frames", "{}", "application/json");
  ASSERT_TRUE(upload);
  EXPECT_EQ(upload->status, 403);  // no write token configured
  d.requestStop();
  runner.join();
  EXPECT_EQ(code, 0);
  ASSERT_FALSE(log.empty());
  EXPECT_NE(log.back().find("stopped"), std::string::npos);
}

TEST(Daemon, RefusesToCreateAMapWithoutAnOrigin) {
  DaemonConfig c;
  c.map_path = test::tempDir("daemon-noorigin") + "/m.db";
  c.http.port = 0;
  EXPECT_THROW(Daemon(c, nullptr), Error);
}

}  // namespace
}  // namespace semmap::daemon

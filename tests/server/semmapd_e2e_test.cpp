// semmapd end to end: start the daemon on a free loopback port with a live synthetic source,
// query it while it maps, push frames over HTTP, stop it with SIGTERM, reopen the map and
// find every frame the daemon acknowledged. Every wait is bounded.
#include <fcntl.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <chrono>
#include <csignal>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <regex>
#include <sstream>
#include <thread>

#include "api/base64.hpp"
#include "drivers/source.hpp"
#include "mapstore/semantic_map.hpp"
#include "tests/common/test_data.hpp"
// After Eigen: httplib.h pulls in <resolv.h>, whose `_res` macro breaks Eigen headers after it.
#include <httplib.h>

namespace semmap {
namespace {

using namespace std::chrono_literals;
using nlohmann::json;
using Clock = std::chrono::steady_clock;

// Small frames (16 beams, 400x120 px) keep labelling fast; the pipeline is the real one.
const std::string kSource = "sim:street?frames=16&seed=5&width=400&height=120&beams=16";
const std::string kToken = "e2e-write-token-5c1f";

std::string daemonBinary() {
  const char* dir = std::getenv("SEMMAP_BUILD_DIR");
  return dir ? std::string(dir) + "/server/semmapd" : std::string();
}

std::optional<std::string> modelPath() {
  if (const char* m = std::getenv("SEMMAP_TEST_MODEL"); m && *m) return std::string(m);
  const std::string shipped = test::sourceDir() + "/models/default.smm";
  if (std::filesystem::exists(shipped)) return shipped;
  return std::nullopt;
}

std::string readFile(const std::string& path) {
  std::ifstream in(path);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

/// semmapd as a child process; killed (SIGKILL) if a test fails before stopping it.
class Daemon {
 public:
  /// `in_child` runs in the child before exec (limits for the daemon, say).
  Daemon(const std::vector<std::string>& args, const std::string& log_path,
         const std::function<void()>& in_child = nullptr)
      : log_path_(log_path) {
    pid_ = fork();
    if (pid_ == 0) {
      prctl(PR_SET_PDEATHSIG, SIGKILL);  // never outlive a crashed test
      if (in_child) in_child();
      const int log = open(log_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
      dup2(log, STDERR_FILENO);
      dup2(log, STDOUT_FILENO);
      setenv("SEMMAP_WRITE_TOKEN", kToken.c_str(), 1);
      std::vector<char*> argv;
      for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
      argv.push_back(nullptr);
      execv(argv[0], argv.data());
      _exit(127);
    }
  }
  ~Daemon() {
    if (pid_ > 0) {
      kill(pid_, SIGKILL);
      waitpid(pid_, nullptr, 0);
    }
  }
  /// The port from the "listening on http://127.0.0.1:PORT" log line, or 0 after `timeout`.
  int waitForPort(std::chrono::seconds timeout) {
    const std::regex line(R"(listening on http://127\.0\.0\.1:(\d+))");
    for (const auto until = Clock::now() + timeout; Clock::now() < until; std::this_thread::sleep_for(50ms)) {
      std::smatch m;
      const std::string log = readFile(log_path_);
      if (std::regex_search(log, m, line)) return std::stoi(m[1]);
      if (poll()) return 0;
    }
    return 0;
  }
  /// The exit code once the child has exited (reaping it), std::nullopt while it runs.
  std::optional<int> poll() {
    if (exit_code_) return exit_code_;
    int status = 0;
    if (pid_ > 0 && waitpid(pid_, &status, WNOHANG) == pid_) {
      pid_ = -1;
      exit_code_ = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    }
    return exit_code_;
  }
  /// Waits up to `timeout` for the exit code (-1 when still running).
  int waitExit(std::chrono::seconds timeout) {
    for (const auto until = Clock::now() + timeout; Clock::now() < until; std::this_thread::sleep_for(20ms))
      if (auto code = poll()) return *code;
    return -1;
  }
  /// Sends SIGTERM and waits for the exit code (-1 on timeout).
  int terminate(std::chrono::seconds timeout) {
    if (pid_ > 0) kill(pid_, SIGTERM);
    return waitExit(timeout);
  }
  std::string log() const { return readFile(log_path_); }
  pid_t pid() const { return pid_; }

 private:
  pid_t pid_ = -1;
  std::optional<int> exit_code_;
  std::string log_path_;
};

/// semmapd mapping `source` with `model` under `config` (JSON text), in a fresh folder `name`.
std::unique_ptr<Daemon> startMapping(const std::string& binary, const std::string& model, const std::string& name,
                                     const std::string& source, const std::string& config,
                                     const std::function<void()>& in_child = nullptr) {
  const std::string dir = test::tempDir(name);
  std::ofstream(dir + "/config.json") << config;
  return std::make_unique<Daemon>(std::vector<std::string>{binary, "--map", dir + "/map.db", "--model", model,
                                                           "--source", source, "--config", dir + "/config.json",
                                                           "--listen", "127.0.0.1:0"},
                                  dir + "/semmapd.log", in_child);
}

/// A real frame of the same synthetic street, as a robot would POST it (PNG image + scan).
std::string frameUpload(const Frame& f, std::int64_t stamp_ns) {
  std::vector<std::uint8_t> png;
  cv::imencode(".png", f.image_bgr, png);
  const auto matrix = [](const Eigen::Isometry3d& T) {
    json m = json::array();
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c) m.push_back(T.matrix()(r, c));
    return m;
  };
  json K = json::array();
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) K.push_back(f.camera.K(r, c));
  PointMatrix points = f.points_lidar;
  points.col(3) = points.col(3).cwiseMax(0.0f).cwiseMin(1.0f);
  const std::string scan(reinterpret_cast<const char*>(points.data()), static_cast<std::size_t>(points.size()) * 4);
  return json{{"stamp_ns", stamp_ns},
              {"id", "e2e-robot"},
              {"camera", {{"K", K}, {"width", f.camera.width}, {"height", f.camera.height}}},
              {"T_camera_lidar", matrix(f.T_camera_lidar)},
              {"pose", {{"T_world_lidar", matrix(f.pose->T_world_lidar)}}},
              {"image", {{"encoding", "png"}, {"data", api::base64Encode(std::string(png.begin(), png.end()))}}},
              {"scan", {{"encoding", "xyzi_f32le"}, {"data", api::base64Encode(scan)}}}}
      .dump();
}

struct Acknowledged {
  std::string origin;
  std::int64_t stamp_ns;
};

TEST(SemmapdE2E, MapsLiveAnswersQueriesAndKeepsEveryAcknowledgedFrameAcrossSigterm) {
  const std::string binary = daemonBinary();
  if (binary.empty() || !std::filesystem::exists(binary)) GTEST_SKIP() << "semmapd not built ($SEMMAP_BUILD_DIR)";
  const auto model = modelPath();
  if (!model) GTEST_SKIP() << "no model: set $SEMMAP_TEST_MODEL or ship models/default.smm";
  // A server may answer before reading a body and close; the client's next write must fail
  // with EPIPE, not kill the test.
  signal(SIGPIPE, SIG_IGN);

  const std::string dir = test::tempDir("semmapd-e2e");
  const std::string map_path = dir + "/live.db";
  std::ofstream(dir + "/config.json") << R"({"ingest": {"replay_speed": 0, "queue_capacity": 4, "worker_slice_ms": 0.3},
                                             "http": {"threads": 16}})";
  Daemon daemon({binary, "--map", map_path, "--model", *model, "--source", kSource, "--config", dir + "/config.json",
                 "--listen", "127.0.0.1:0"},
                dir + "/semmapd.log");
  const int port = daemon.waitForPort(60s);
  ASSERT_GT(port, 0) << daemon.log();
  httplib::Client http("127.0.0.1", port);
  http.set_read_timeout(10, 0);

  // Queries are answered while frames are being labelled and fused.
  int frames_seen = 0;
  int queries_ok = 0;
  for (const auto until = Clock::now() + 90s; Clock::now() < until && frames_seen < 3; std::this_thread::sleep_for(100ms)) {
    auto map = http.Get("/v1/map");
    ASSERT_TRUE(map) << daemon.log();
    ASSERT_EQ(map->status, 200);
    frames_seen = json::parse(map->body)["frames"].get<int>();
    auto near = http.Get("/v1/nearest?class=ground&x=10&y=0&k=3");
    ASSERT_TRUE(near);
    EXPECT_EQ(near->status, 200) << near->body;
    ++queries_ok;
  }
  ASSERT_GE(frames_seen, 3) << "the live source did not map 3 frames in 90 s\n" << daemon.log();
  // Live ingest without a query cap: the log says what a query flood would do and what to set.
  EXPECT_NE(daemon.log().find("queries are not rate-capped"), std::string::npos) << daemon.log();
  // ingest.worker_slice_ms reached the pipeline threads (where the kernel shows slices).
  const std::string task_dir = "/proc/" + std::to_string(daemon.pid()) + "/task";
  for (const auto& task : std::filesystem::directory_iterator(task_dir)) {
    std::string comm = readFile(task.path().string() + "/comm");
    comm.erase(comm.find_last_not_of('\n') + 1);
    const std::string sched = readFile(task.path().string() + "/sched");
    const auto at = sched.find("se.slice");
    if (at == std::string::npos || (comm != "semmap-write" && comm != "semmap-label")) continue;
    const std::string line = sched.substr(at, sched.find('\n', at) - at);
    EXPECT_EQ(std::stoll(line.substr(line.find(':') + 1)), 300000) << comm << ": " << line;
  }
  EXPECT_GT(queries_ok, 0);
  auto near = http.Get("/v1/nearest?class=ground&x=10&y=0&k=3");
  ASSERT_TRUE(near);
  EXPECT_FALSE(json::parse(near->body)["results"].empty()) << near->body;

  // A robot pushes frames over HTTP: refused without the token, accepted (202) with it.
  const auto source = openSource(kSource);
  const Frame f = source->frame(source->size() - 1);
  const std::string upload = frameUpload(f, 900'000'000'001);
  auto refused = http.Post("/v1/frames", upload, "application/json");
  ASSERT_TRUE(refused);
  EXPECT_EQ(refused->status, 401);
  std::vector<Acknowledged> acknowledged;
  std::vector<std::string> http_ids;
  for (std::int64_t stamp : {900'000'000'001LL, 900'000'000'002LL}) {
    auto r = http.Post("/v1/frames", {{"Authorization", "Bearer " + kToken}}, frameUpload(f, stamp), "application/json");
    ASSERT_TRUE(r);
    if (r->status == 503) continue;  // back-pressure is a valid answer; such a frame is not acknowledged
    ASSERT_EQ(r->status, 202) << r->body;
    http_ids.push_back(json::parse(r->body)["id"]);
    acknowledged.push_back({"http", stamp});
  }
  ASSERT_FALSE(http_ids.empty()) << "every upload was refused";

  // Source frames the daemon reported as fused so far.
  for (int seq = 1; seq <= 64; ++seq) {
    auto r = http.Get("/v1/frames/s" + std::to_string(seq));
    ASSERT_TRUE(r);
    if (r->status != 200) continue;
    const json s = json::parse(r->body);
    if (s["status"] == "fused") acknowledged.push_back({s["origin"], s["stamp_ns"].get<std::int64_t>()});
  }
  auto metrics = http.Get("/metrics");
  ASSERT_TRUE(metrics);
  EXPECT_NE(metrics->body.find("semmap_frames_fused_total"), std::string::npos);
  EXPECT_NE(metrics->body.find("semmap_stage_duration_seconds_count{stage=\"label\"}"), std::string::npos);

  // SIGTERM while the source is still mapping: exit 0 after committing what was accepted.
  ASSERT_EQ(daemon.terminate(120s), 0) << daemon.log();
  const std::string log = daemon.log();
  std::smatch m;
  ASSERT_TRUE(std::regex_search(log, m, std::regex(R"(stopped: (\d+) frames committed this session)"))) << log;
  const int committed = std::stoi(m[1]);

  // Reopen: every acknowledged frame is there, and exactly what the daemon said it committed.
  MapOptions options;
  const auto map = SemanticMap::open(map_path, options);
  const MapInfo info = map->info();
  EXPECT_EQ(info.frames, committed);
  EXPECT_GE(static_cast<std::size_t>(info.frames), acknowledged.size());
  for (const Acknowledged& a : acknowledged) {
    bool found = false;
    for (const RunInfo& run : info.runs)
      if (run.source == a.origin) found = found || map->hasFrame(run.id, a.stamp_ns);
    EXPECT_TRUE(found) << "acknowledged frame " << a.origin << " @" << a.stamp_ns << " missing after SIGTERM";
  }
  EXPECT_EQ(map->integrityCheck(), "ok");
}

TEST(SemmapdE2E, IdlePolicyRunsThePipelineThreadsSchedIdleAndStillMaps) {
  const std::string binary = daemonBinary();
  if (binary.empty() || !std::filesystem::exists(binary)) GTEST_SKIP() << "semmapd not built ($SEMMAP_BUILD_DIR)";
  const auto model = modelPath();
  if (!model) GTEST_SKIP() << "no model: set $SEMMAP_TEST_MODEL or ship models/default.smm";
  const auto live = startMapping(binary, *model, "semmapd-idle", kSource,
                                 R"({"ingest": {"replay_speed": 0, "loop_source": true, "worker_policy": "idle"},
                                     "http": {"threads": 4, "max_requests_per_s": 2000, "request_tick_ms": 1}})");
  Daemon& daemon = *live;
  const int port = daemon.waitForPort(60s);
  ASSERT_GT(port, 0) << daemon.log();
  httplib::Client http("127.0.0.1", port);
  http.set_read_timeout(10, 0);
  int frames = 0;
  for (const auto until = Clock::now() + 90s; Clock::now() < until && frames < 2; std::this_thread::sleep_for(100ms)) {
    auto map = http.Get("/v1/map");
    ASSERT_TRUE(map) << daemon.log();
    frames = json::parse(map->body)["frames"].get<int>();
  }
  EXPECT_GE(frames, 2) << "SCHED_IDLE pipeline threads mapped nothing on an idle machine\n" << daemon.log();
  // /proc/PID/task/TID/stat field 41 is the policy; SCHED_IDLE is 5, SCHED_OTHER 0.
  std::map<std::string, int> policy;
  for (const auto& task : std::filesystem::directory_iterator("/proc/" + std::to_string(daemon.pid()) + "/task")) {
    std::string comm = readFile(task.path().string() + "/comm");
    comm.erase(comm.find_last_not_of('\n') + 1);
    const std::string stat = readFile(task.path().string() + "/stat");
    std::istringstream fields(stat.substr(stat.rfind(')') + 2));  // after "pid (comm) "
    std::string field;
    for (int i = 3; i <= 41 && fields >> field; ++i) {}
    policy[comm] = std::stoi(field);
  }
  for (const char* pipeline : {"semmap-label", "semmap-write", "semmap-feed"}) {
    ASSERT_TRUE(policy.count(pipeline)) << pipeline << " not running";
    EXPECT_EQ(policy[pipeline], 5) << pipeline;
  }
  for (const char* other : {"semmap-http", "semmap-accept"}) {
    ASSERT_TRUE(policy.count(other)) << other << " not running";
    EXPECT_EQ(policy[other], 0) << other;
  }
  EXPECT_EQ(daemon.log().find("queries are not rate-capped"), std::string::npos) << "capped, yet the note:\n"
                                                                                  << daemon.log();
  EXPECT_EQ(daemon.terminate(120s), 0) << daemon.log();
}

/// The gauge `name` of a Prometheus text page, NaN when absent.
double gauge(const std::string& page, const std::string& name) {
  const std::regex line("\\n" + name + " ([^\\n]+)");
  std::smatch m;
  return std::regex_search(page, m, line) ? std::stod(m[1]) : std::nan("");
}

TEST(SemmapdE2E, AnAdaptiveQueryCapFallsWhileThePipelineDropsFrames) {
  const std::string binary = daemonBinary();
  if (binary.empty() || !std::filesystem::exists(binary)) GTEST_SKIP() << "semmapd not built ($SEMMAP_BUILD_DIR)";
  const auto model = modelPath();
  if (!model) GTEST_SKIP() << "no model: set $SEMMAP_TEST_MODEL or ship models/default.smm";
  // The shipped KITTI sample (3 full frames, cheap to read, ~50-100 ms to label) replayed at
  // 50 times its 10 Hz rate and looped outruns the labeller, so the live source drops frames
  // for a full queue and the governor lowers the cap twice a second.
  const std::string sample = test::sourceDir() + "/data/sample/kitti-raw/2011_09_26/2011_09_26_drive_0052_sync";
  const auto live = startMapping(binary, *model, "semmapd-adaptive", sample,
                                 R"({"ingest": {"replay_speed": 50, "loop_source": true, "queue_capacity": 4},
                                     "http": {"threads": 4, "max_requests_per_s": 8000, "min_requests_per_s": 1000}})");
  Daemon& daemon = *live;
  const int port = daemon.waitForPort(60s);
  ASSERT_GT(port, 0) << daemon.log();
  httplib::Client http("127.0.0.1", port);
  http.set_read_timeout(10, 0);
  double cap = std::nan(""), dropped = 0;
  for (const auto until = Clock::now() + 60s; Clock::now() < until; std::this_thread::sleep_for(200ms)) {
    auto metrics = http.Get("/metrics");
    ASSERT_TRUE(metrics) << daemon.log();
    cap = gauge(metrics->body, "semmap_http_request_rate_cap");
    dropped = gauge(metrics->body, "semmap_frames_dropped_total\\{reason=\"queue_full\"\\}");
    if (cap <= 4000) break;
  }
  EXPECT_GT(dropped, 0) << daemon.log();
  EXPECT_LE(cap, 4000) << "the cap did not fall while frames were dropped\n" << daemon.log();
  EXPECT_GE(cap, 1000) << "the cap fell below http.min_requests_per_s";
  EXPECT_NE(daemon.log().find("query cap adapts between 1000 and 8000"), std::string::npos) << daemon.log();
  EXPECT_EQ(daemon.terminate(120s), 0) << daemon.log();
}

TEST(SemmapdE2E, AFullDiskShowsInHealthAndASigtermThenExitsWithTheErrorInsteadOfCrashing) {
  const std::string binary = daemonBinary();
  if (binary.empty() || !std::filesystem::exists(binary)) GTEST_SKIP() << "semmapd not built ($SEMMAP_BUILD_DIR)";
  const auto model = modelPath();
  if (!model) GTEST_SKIP() << "no model: set $SEMMAP_TEST_MODEL or ship models/default.smm";
  // A file-size limit fails the map's writes (EFBIG) as a full disk does (ENOSPC), without
  // needing a small file system; SIGXFSZ is ignored so that the write fails instead.
  const auto fill_up = [] {
    std::signal(SIGXFSZ, SIG_IGN);
    const rlimit limit{1 << 20, 1 << 20};
    setrlimit(RLIMIT_FSIZE, &limit);
  };
  const auto live = startMapping(binary, *model, "semmapd-disk-full", kSource,
                                 R"({"ingest": {"replay_speed": 0, "loop_source": true}})", fill_up);
  Daemon& daemon = *live;
  const int port = daemon.waitForPort(60s);
  ASSERT_GT(port, 0) << daemon.log();
  httplib::Client http("127.0.0.1", port);
  http.set_read_timeout(10, 0);
  json health;
  for (const auto until = Clock::now() + 120s; Clock::now() < until; std::this_thread::sleep_for(200ms)) {
    auto reply = http.Get("/v1/health");
    ASSERT_TRUE(reply) << daemon.log();
    EXPECT_EQ(reply->status, 200);  // still alive: reads are served
    health = json::parse(reply->body);
    if (health["status"] == "degraded") break;
  }
  ASSERT_EQ(health["status"], "degraded") << "the map's writes never failed, or health never said so\n"
                                          << health.dump() << "\n" << daemon.log();
  EXPECT_NE(health["problems"][0].get<std::string>().find("could not be fused into the map"), std::string::npos)
      << health.dump();
  const int code = daemon.terminate(120s);
  const std::string log = daemon.log();
  EXPECT_TRUE(code == 0 || code == 1) << "exit " << code << "\n" << log;
  EXPECT_EQ(log.find("terminate called"), std::string::npos) << log;
  EXPECT_NE(log.find("fusion failed: "), std::string::npos) << "the write error was never printed\n" << log;
  if (code == 1) {
    EXPECT_NE(log.find("semmapd: error: "), std::string::npos) << log;
  }
}

TEST(SemmapdE2E, RefusesABadConfigurationBeforeServing) {
  const std::string binary = daemonBinary();
  if (binary.empty() || !std::filesystem::exists(binary)) GTEST_SKIP() << "semmapd not built ($SEMMAP_BUILD_DIR)";
  const std::string dir = test::tempDir("semmapd-badconfig");
  std::ofstream(dir + "/config.json") << R"({"http": {"threads": 8, "keep_alive_timout_s": 5}})";
  Daemon daemon({binary, "--map", dir + "/m.db", "--config", dir + "/config.json", "--listen", "127.0.0.1:0"},
                dir + "/semmapd.log");
  const int status = daemon.waitExit(30s);
  EXPECT_EQ(status, 1) << "semmapd kept running with a misspelt config key";
  EXPECT_NE(daemon.log().find("keep_alive_timout_s"), std::string::npos) << daemon.log();
}

}  // namespace
}  // namespace semmap

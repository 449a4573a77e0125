#include "api/metrics.hpp"

#include <gtest/gtest.h>
#include <pthread.h>
#include <time.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <thread>

namespace semmap::api {
namespace {

bool has(const std::string& text, const std::string& line) { return text.find(line) != std::string::npos; }

TEST(Histogram, IsCumulativeWithSumAndCount) {
  Histogram h({0.001, 0.01, 0.1});
  h.observe(0.0005);
  h.observe(0.005);
  h.observe(0.005);
  h.observe(5.0);
  std::string out;
  h.render(out, "t", "route=\"/a\"");
  EXPECT_TRUE(has(out, "t_bucket{route=\"/a\",le=\"0.001\"} 1\n")) << out;
  EXPECT_TRUE(has(out, "t_bucket{route=\"/a\",le=\"0.01\"} 3\n"));
  EXPECT_TRUE(has(out, "t_bucket{route=\"/a\",le=\"0.1\"} 3\n"));
  EXPECT_TRUE(has(out, "t_bucket{route=\"/a\",le=\"+Inf\"} 4\n"));
  EXPECT_TRUE(has(out, "t_count{route=\"/a\"} 4\n"));
  EXPECT_TRUE(has(out, "t_sum{route=\"/a\"} 5.0105\n"));
}

TEST(Metrics, RendersFramesQueueRequestsAndDrift) {
  Metrics m;
  m.frameIn();
  m.frameIn();
  m.frameLabelled();
  m.frameFused();
  m.frameDropped("queue_full");
  m.setQueueDepth(3);
  m.setQueueCapacity(8);
  m.observeStage("planes", 0.02);
  m.observeRequest("/v1/nearest", 200, 0.0003);
  m.observeRequest("/v1/nearest", 400, 0.0001);
  m.requestRejected("header_too_long");
  const std::string out = m.renderPrometheus();
  EXPECT_TRUE(has(out, "semmap_frames_in_total 2\n"));
  EXPECT_TRUE(has(out, "semmap_frames_labelled_total 1\n"));
  EXPECT_TRUE(has(out, "semmap_frames_fused_total 1\n"));
  EXPECT_TRUE(has(out, "semmap_frames_dropped_total{reason=\"queue_full\"} 1\n"));
  EXPECT_TRUE(has(out, "semmap_queue_depth 3\n"));
  EXPECT_TRUE(has(out, "semmap_queue_capacity 8\n"));
  EXPECT_TRUE(has(out, "semmap_stage_duration_seconds_count{stage=\"planes\"} 1\n"));
  EXPECT_TRUE(has(out, "semmap_http_requests_total{route=\"/v1/nearest\",status=\"200\"} 1\n"));
  EXPECT_TRUE(has(out, "semmap_http_requests_total{route=\"/v1/nearest\",status=\"400\"} 1\n"));
  EXPECT_TRUE(has(out, "semmap_http_request_duration_seconds_count{route=\"/v1/nearest\",status=\"2xx\"} 1\n")) << out;
  EXPECT_TRUE(has(out, "semmap_http_request_duration_seconds_count{route=\"/v1/nearest\",status=\"4xx\"} 1\n"));
  EXPECT_TRUE(has(out, "semmap_http_rejected_total{reason=\"header_too_long\"} 1\n"));
  EXPECT_TRUE(has(out, "semmap_calibration_drift_score NaN\n"));
  EXPECT_TRUE(has(out, "# TYPE semmap_http_request_duration_seconds histogram\n"));
  EXPECT_EQ(m.framesDropped(), 1u);
}

TEST(Metrics, DriftScoreSetterIsPublished) {
  Metrics m;
  EXPECT_TRUE(std::isnan(m.driftScore()));
  m.setDriftScore(0.125);
  EXPECT_DOUBLE_EQ(m.driftScore(), 0.125);
  EXPECT_TRUE(has(m.renderPrometheus(), "semmap_calibration_drift_score 0.125\n"));
}

TEST(Metrics, EscapesLabelValues) {
  Metrics m;
  m.frameDropped("a\"b\\c\nd");
  EXPECT_TRUE(has(m.renderPrometheus(), "reason=\"a\\\"b\\\\c\\nd\""));
}

TEST(Metrics, CountsEveryRequestUnderConcurrency) {
  Metrics m;
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t)
    threads.emplace_back([&] {
      for (int i = 0; i < 5000; ++i) m.observeRequest("/v1/nearest", 200, 1e-4);
    });
  for (auto& t : threads) t.join();
  EXPECT_TRUE(has(m.renderPrometheus(), "semmap_http_requests_total{route=\"/v1/nearest\",status=\"200\"} 20000\n"));
}

}  // namespace
}  // namespace semmap::api

namespace semmap::api {
namespace {

TEST(Metrics, ReportsCpuTimeOfTheProcessAndOfNamedThreads) {
  // A named thread that burns ~50 ms of CPU shows up under its name while it lives.
  std::atomic<bool> done{false}, burnt{false};
  std::thread worker([&] {
    pthread_setname_np(pthread_self(), "semmap-testcpu");
    // 50 ms of this thread's own CPU time, however busy the machine is.
    const auto cpu_s = [] {
      timespec t{};
      clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
      return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
    };
    volatile double x = 0;
    for (const double start = cpu_s(); cpu_s() - start < 0.05;) x = x + 1.0;
    burnt = true;
    while (!done) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  });
  while (!burnt) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  const auto by_name = threadCpuSecondsByName();
  ASSERT_TRUE(by_name.count("semmap-testcpu"));
  EXPECT_GE(by_name.at("semmap-testcpu"), 0.02);  // 50 ms spun, counted in clock ticks
  EXPECT_GE(processCpuSeconds(), by_name.at("semmap-testcpu"));
  const std::string text = Metrics().renderPrometheus();
  EXPECT_NE(text.find("# TYPE process_cpu_seconds_total counter"), std::string::npos);
  EXPECT_NE(text.find("semmap_thread_cpu_seconds{thread=\"semmap-testcpu\"}"), std::string::npos);
  done = true;
  worker.join();
}

}  // namespace
}  // namespace semmap::api

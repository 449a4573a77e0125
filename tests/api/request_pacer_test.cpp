#include "api/request_pacer.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <thread>
#include <vector>

namespace semmap::api {
namespace {

using namespace std::chrono_literals;
using Clock = RequestPacer::Clock;

TEST(RequestPacer, LetsABurstThroughThenSpacesRequestsByTheInterval) {
  RequestPacer pacer(1000.0, 3);  // 1 ms apart after three back to back
  const Clock::time_point t0 = Clock::now();
  EXPECT_EQ(pacer.reserve(t0), t0);
  EXPECT_EQ(pacer.reserve(t0), t0);
  EXPECT_EQ(pacer.reserve(t0), t0);
  EXPECT_EQ(pacer.reserve(t0), t0 + 1ms);
  EXPECT_EQ(pacer.reserve(t0), t0 + 2ms);
  // Arriving later than its slot: starts at once, and the schedule moves on from there.
  EXPECT_EQ(pacer.reserve(t0 + 10ms), t0 + 10ms);
  // After a long idle spell the full burst is available again.
  const Clock::time_point t1 = t0 + 1s;
  for (int i = 0; i < 3; ++i) EXPECT_EQ(pacer.reserve(t1), t1);
  EXPECT_EQ(pacer.reserve(t1), t1 + 1ms);
}

TEST(RequestPacer, RequestsAtTheRateNeverWait) {
  RequestPacer pacer(100.0, 1);
  const Clock::time_point t0 = Clock::now();
  for (int i = 0; i < 50; ++i) {
    const Clock::time_point at = t0 + i * 10ms;
    EXPECT_EQ(pacer.reserve(at), at) << i;
  }
}

TEST(RequestPacer, ANewRateSpacesTheNextRequestsByItsInterval) {
  RequestPacer pacer(1000.0, 2);
  EXPECT_DOUBLE_EQ(pacer.rate(), 1000.0);
  const Clock::time_point t0 = Clock::now();
  EXPECT_EQ(pacer.reserve(t0), t0);
  EXPECT_EQ(pacer.reserve(t0), t0);
  EXPECT_EQ(pacer.reserve(t0), t0 + 1ms);
  // 4 ms apart from now on. The burst (2) is counted in intervals of the new rate, so the
  // tolerance grows with it and lets one request through at once.
  pacer.setRate(250.0);
  EXPECT_DOUBLE_EQ(pacer.rate(), 250.0);
  EXPECT_EQ(pacer.reserve(t0), t0);
  EXPECT_EQ(pacer.reserve(t0), t0 + 3ms);
  EXPECT_EQ(pacer.reserve(t0), t0 + 7ms);
  pacer.setRate(2000.0);  // the schedule already handed out stands; then 0.5 ms apart
  EXPECT_EQ(pacer.reserve(t0), t0 + 14500us);
  EXPECT_EQ(pacer.reserve(t0), t0 + 15ms);
  // After an idle spell, the burst at the new rate.
  const Clock::time_point t1 = t0 + 1s;
  EXPECT_EQ(pacer.reserve(t1), t1);
  EXPECT_EQ(pacer.reserve(t1), t1);
  EXPECT_EQ(pacer.reserve(t1), t1 + 500us);
}

TEST(RequestPacer, ThreadsTogetherKeepToTheRate) {
  // 4 threads × 40 requests at 2000/s with no burst: the last starts ≥ 159 intervals after
  // the first, whatever the interleaving (sleeping can only make it later). With a 1 ms grid
  // too: waking on the grid never lets a request start before its slot.
  for (const auto tick : {std::chrono::nanoseconds(0), std::chrono::nanoseconds(1ms)}) {
    RequestPacer pacer(2000.0, 1, tick);
    const auto start = Clock::now();
    std::vector<std::thread> threads;
    for (int t = 0; t < 4; ++t)
      threads.emplace_back([&] {
        for (int i = 0; i < 40; ++i) pacer.wait();
      });
    for (auto& t : threads) t.join();
    EXPECT_GE(Clock::now() - start, 159 * 500us) << tick.count();
  }
}

TEST(RequestPacer, WithATickWakeUpsAreRoundedUpToTheGrid) {
  RequestPacer untimed(1000.0, 1);
  const Clock::time_point at(Clock::duration(std::chrono::nanoseconds(5'300'000)));  // 5.3 ms
  EXPECT_EQ(untimed.wakeTime(at), at);
  RequestPacer ticked(1000.0, 1, 2ms);
  EXPECT_EQ(ticked.wakeTime(at), Clock::time_point(6ms));
  EXPECT_EQ(ticked.wakeTime(Clock::time_point(6ms)), Clock::time_point(6ms));  // on the grid already
  EXPECT_EQ(ticked.wakeTime(Clock::time_point(6ms + 1ns)), Clock::time_point(8ms));
  // The schedule itself is the rate's, not the grid's: slots stay 1 ms apart.
  const Clock::time_point t0(100ms);
  EXPECT_EQ(ticked.reserve(t0), t0);
  EXPECT_EQ(ticked.reserve(t0), t0 + 1ms);
  EXPECT_EQ(ticked.reserve(t0), t0 + 2ms);
}

TEST(RequestPacer, AWaitEndsWhenStopTurnsTrue) {
  RequestPacer pacer(1.0, 1);  // one a second
  EXPECT_EQ(pacer.wait(), Clock::duration::zero());
  std::atomic<bool> stop{false};
  std::thread stopper([&] {
    std::this_thread::sleep_for(50ms);
    stop = true;
  });
  const auto start = Clock::now();
  pacer.wait(&stop);  // its slot is a second away
  EXPECT_LT(Clock::now() - start, 700ms);
  stopper.join();
}

}  // namespace
}  // namespace semmap::api

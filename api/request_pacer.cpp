#include "api/request_pacer.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <thread>

namespace semmap::api {

RequestPacer::RequestPacer(double rate_per_s, std::size_t burst, std::chrono::nanoseconds tick)
    : burst_(std::max<std::size_t>(burst, 1)),
      interval_ns_(0),
      tick_ns_(std::max<std::int64_t>(0, tick.count())),
      tat_ns_(std::numeric_limits<std::int64_t>::min() / 2) {
  setRate(rate_per_s);
}

void RequestPacer::setRate(double rate_per_s) {
  const std::int64_t interval = std::max<std::int64_t>(1, std::llround(1e9 / rate_per_s));
  interval_ns_.store(interval, std::memory_order_relaxed);
}

double RequestPacer::rate() const { return 1e9 / static_cast<double>(interval_ns_.load(std::memory_order_relaxed)); }

RequestPacer::Clock::time_point RequestPacer::reserve(Clock::time_point now) {
  const std::int64_t t = std::chrono::duration_cast<std::chrono::nanoseconds>(now.time_since_epoch()).count();
  const std::int64_t interval = interval_ns_.load(std::memory_order_relaxed);
  const std::int64_t tolerance = static_cast<std::int64_t>(burst_ - 1) * interval;
  std::int64_t tat = tat_ns_.load(std::memory_order_relaxed);
  std::int64_t start = 0;
  do {
    // Conforming (t ≥ TAT − τ): start now, TAT' = max(TAT, t) + T. Otherwise start at TAT − τ
    // and TAT' = TAT + T. Both: start = max(t, TAT − τ), TAT' = max(TAT, start) + T.
    start = std::max(t, tat - tolerance);
  } while (!tat_ns_.compare_exchange_weak(tat, std::max(tat, start) + interval, std::memory_order_relaxed));
  return Clock::time_point(std::chrono::duration_cast<Clock::duration>(std::chrono::nanoseconds(start)));
}

RequestPacer::Clock::time_point RequestPacer::wakeTime(Clock::time_point slot) const {
  if (tick_ns_ <= 0) return slot;
  const std::int64_t t = std::chrono::duration_cast<std::chrono::nanoseconds>(slot.time_since_epoch()).count();
  const std::int64_t r = t % tick_ns_;
  const std::int64_t up = r == 0 ? t : t + (r > 0 ? tick_ns_ - r : -r);
  return Clock::time_point(std::chrono::duration_cast<Clock::duration>(std::chrono::nanoseconds(up)));
}

RequestPacer::Clock::duration RequestPacer::wait(const std::atomic<bool>* stop) {
  const auto now = Clock::now();
  const auto reserved = reserve(now);
  if (reserved <= now) return Clock::duration::zero();
  const auto slot = wakeTime(reserved);
  constexpr auto kStopCheck = std::chrono::milliseconds(20);
  for (auto t = now; t < slot && !(stop && stop->load()); t = Clock::now())
    std::this_thread::sleep_until(std::min(slot, t + kStopCheck));
  return slot - now;
}

}  // namespace semmap::api

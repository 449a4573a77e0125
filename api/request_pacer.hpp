#pragma once
// Query-rate cap of the HTTP server (ConnectionOptions::max_requests_per_s): a small robot
// computer that also maps must keep cores for its pipeline however hard planners and UIs ask.
// Requests beyond the rate are not refused: each waits for its slot (a few milliseconds at
// most while fewer requests than connection threads are in flight), so a client sees a steady
// rate instead of errors, and the waiting threads sleep rather than take CPU.
#include <atomic>
#include <chrono>
#include <cstddef>
#include <cstdint>

namespace semmap::api {

/// The generic cell rate algorithm in its virtual-scheduling form (ITU-T I.371), queueing
/// instead of dropping: at most `burst` requests back to back, then one per 1/rate seconds.
/// Thread-safe and lock-free.
class RequestPacer {
 public:
  using Clock = std::chrono::steady_clock;

  /// Preconditions: rate_per_s > 0 and finite; burst ≥ 1; tick ≥ 0. With a tick, a waiting
  /// request wakes at its slot rounded up to the next multiple of `tick` on the clock, so that
  /// the requests due within one tick wake together (one timer interrupt and one exit from
  /// idle for all of them instead of one each; README "Measured": on a VM each wake-up from
  /// idle costs tens of microseconds). The rate is unchanged; each request waits up to one
  /// tick longer.
  RequestPacer(double rate_per_s, std::size_t burst, std::chrono::nanoseconds tick = std::chrono::nanoseconds(0));

  /// Reserves the next slot for a request arriving at `now` and returns when it may start
  /// (`now` itself while the rate and burst allow it). Does not sleep.
  Clock::time_point reserve(Clock::time_point now);

  /// When a request given `slot` by reserve() wakes: the slot itself, or the next tick at or
  /// after it.
  Clock::time_point wakeTime(Clock::time_point slot) const;

  /// Changes the rate from now on (the burst stays); slots already handed out keep their time.
  /// Thread-safe, lock-free. Precondition: rate_per_s > 0 and finite.
  void setRate(double rate_per_s);
  /// The rate in effect [requests/s].
  double rate() const;

  /// reserve(Clock::now()), then sleeps until wakeTime() of that slot, or until `*stop` turns true (checked
  /// every 20 ms: a low cap with many clients may mean long waits). Returns the time waited.
  Clock::duration wait(const std::atomic<bool>* stop = nullptr);

 private:
  std::size_t burst_;
  /// T = 1 / rate (setRate); the tolerance τ = (burst − 1) · T follows from it.
  std::atomic<std::int64_t> interval_ns_;
  std::int64_t tick_ns_;       // wake-up grid; 0 = none
  /// Theoretical arrival time of the next request [ns since the clock's epoch].
  std::atomic<std::int64_t> tat_ns_;
};

}  // namespace semmap::api

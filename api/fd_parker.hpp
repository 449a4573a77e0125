#pragma once
// Idle sockets watched by one thread (epoll), so that no connection thread waits on one.
//
// A connection with nothing to read (a keep-alive client between requests, a new connection
// that has not sent its head, a slow client between two pieces of its head) is parked here;
// its callback runs once, on the parker's thread, when the socket becomes readable, when its
// deadline passes, or when the parker stops. The callback should only hand the connection back
// to a worker pool (or close it): it must not block.
#include <chrono>
#include <cstddef>
#include <functional>
#include <map>
#include <mutex>
#include <thread>

namespace semmap::api {

class FdParker {
 public:
  using Clock = std::chrono::steady_clock;
  enum class Wake { kReadable, kDeadline, kStopped };
  using Callback = std::function<void(Wake)>;

  /// At most `capacity` sockets at once. Throws Error(kIo) when epoll cannot be set up.
  explicit FdParker(std::size_t capacity);
  ~FdParker();  // stop()
  FdParker(const FdParker&) = delete;
  FdParker& operator=(const FdParker&) = delete;

  /// Watches `fd` until it is readable (data, end of stream or an error) or `deadline`.
  /// Returns false — and never calls `callback` — when full or stopped: the caller keeps the fd.
  bool park(int fd, Clock::time_point deadline, Callback callback);
  /// Ends the thread; every socket still parked gets kStopped (on the calling thread). Later
  /// park() calls return false. Idempotent.
  void stop();
  std::size_t size() const;

 private:
  struct Entry {
    Clock::time_point deadline;
    Callback callback;
  };
  void run();
  void wake();

  std::size_t capacity_;
  int epoll_fd_ = -1;
  int wake_fd_ = -1;  // eventfd: a new deadline or stop
  mutable std::mutex mutex_;
  std::map<int, Entry> parked_;
  std::multimap<Clock::time_point, int> deadlines_;
  bool stopping_ = false;
  std::thread thread_;
};

}  // namespace semmap::api

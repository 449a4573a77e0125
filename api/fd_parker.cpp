#include "api/fd_parker.hpp"

#include <pthread.h>
#include <sys/epoll.h>
#include <sys/eventfd.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdint>
#include <cstring>
#include <string>
#include <utility>
#include <vector>

#include "pipeline/error.hpp"

namespace semmap::api {

FdParker::FdParker(std::size_t capacity) : capacity_(capacity) {
  epoll_fd_ = ::epoll_create1(EPOLL_CLOEXEC);
  wake_fd_ = ::eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK);
  epoll_event ev{};
  ev.events = EPOLLIN;
  ev.data.fd = wake_fd_;
  if (epoll_fd_ < 0 || wake_fd_ < 0 || ::epoll_ctl(epoll_fd_, EPOLL_CTL_ADD, wake_fd_, &ev) != 0) {
    const std::string why = std::strerror(errno);
    if (epoll_fd_ >= 0) ::close(epoll_fd_);
    if (wake_fd_ >= 0) ::close(wake_fd_);
    throw Error(ErrorKind::kIo, "http", "cannot set up the idle-connection watcher: " + why);
  }
  thread_ = std::thread([this] {
    pthread_setname_np(pthread_self(), "semmap-idle");
    run();
  });
}

FdParker::~FdParker() {
  stop();
  ::close(epoll_fd_);
  ::close(wake_fd_);
}

bool FdParker::park(int fd, Clock::time_point deadline, Callback callback) {
  std::lock_guard lock(mutex_);
  if (stopping_ || parked_.size() >= capacity_ || parked_.count(fd)) return false;
  epoll_event ev{};
  ev.events = EPOLLIN | EPOLLRDHUP | EPOLLONESHOT;
  ev.data.fd = fd;
  if (::epoll_ctl(epoll_fd_, EPOLL_CTL_ADD, fd, &ev) != 0) return false;
  parked_.emplace(fd, Entry{deadline, std::move(callback)});
  deadlines_.emplace(deadline, fd);
  wake();  // the thread may be sleeping until a later deadline
  return true;
}

void FdParker::stop() {
  std::map<int, Entry> left;
  {
    std::lock_guard lock(mutex_);
    if (stopping_ && !thread_.joinable()) return;
    stopping_ = true;
    wake();
  }
  if (thread_.joinable()) thread_.join();
  {
    std::lock_guard lock(mutex_);
    left.swap(parked_);
    deadlines_.clear();
  }
  for (auto& [fd, entry] : left) {
    ::epoll_ctl(epoll_fd_, EPOLL_CTL_DEL, fd, nullptr);
    entry.callback(Wake::kStopped);
  }
}

std::size_t FdParker::size() const {
  std::lock_guard lock(mutex_);
  return parked_.size();
}

void FdParker::wake() {
  const std::uint64_t one = 1;
  [[maybe_unused]] const auto n = ::write(wake_fd_, &one, sizeof one);
}

void FdParker::run() {
  std::vector<epoll_event> events(256);
  std::vector<std::pair<Callback, Wake>> due;
  while (true) {
    int timeout_ms = -1;
    {
      std::lock_guard lock(mutex_);
      if (stopping_) return;
      if (!deadlines_.empty()) {
        const auto left = std::chrono::ceil<std::chrono::milliseconds>(deadlines_.begin()->first - Clock::now()).count();
        timeout_ms = static_cast<int>(std::clamp<long long>(left, 0, 60'000));
      }
    }
    const int n = ::epoll_wait(epoll_fd_, events.data(), static_cast<int>(events.size()), timeout_ms);
    if (n < 0 && errno != EINTR) return;
    {
      std::lock_guard lock(mutex_);
      if (stopping_) return;  // stop() hands what is left to its callbacks
      const auto take = [&](std::map<int, Entry>::iterator it, Wake wake) {
        ::epoll_ctl(epoll_fd_, EPOLL_CTL_DEL, it->first, nullptr);
        for (auto [d, end] = deadlines_.equal_range(it->second.deadline); d != end; ++d)
          if (d->second == it->first) {
            deadlines_.erase(d);
            break;
          }
        due.emplace_back(std::move(it->second.callback), wake);
        parked_.erase(it);
      };
      for (int i = 0; i < n; ++i) {
        if (events[i].data.fd == wake_fd_) {
          std::uint64_t count = 0;
          [[maybe_unused]] const auto r = ::read(wake_fd_, &count, sizeof count);
          continue;
        }
        if (auto it = parked_.find(events[i].data.fd); it != parked_.end()) take(it, Wake::kReadable);
      }
      const auto now = Clock::now();
      while (!deadlines_.empty() && deadlines_.begin()->first <= now) {
        auto it = parked_.find(deadlines_.begin()->second);
        if (it == parked_.end()) {
          deadlines_.erase(deadlines_.begin());
          continue;
        }
        take(it, Wake::kDeadline);
      }
    }
    // Outside the lock: a callback may park its socket again.
    for (auto& [callback, wake] : due) callback(wake);
    due.clear();
  }
}

}  // namespace semmap::api

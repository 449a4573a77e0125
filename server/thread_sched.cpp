#include "server/thread_sched.hpp"

#include <sched.h>
#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <cerrno>
#include <cstdint>

namespace semmap::daemon {
namespace {

/// Linux's sched_setattr(2) argument (glibc 2.36 has no wrapper).
struct SchedAttr {
  std::uint32_t size, sched_policy;
  std::uint64_t sched_flags;
  std::int32_t sched_nice;
  std::uint32_t sched_priority;
  std::uint64_t sched_runtime, sched_deadline, sched_period;
  std::uint32_t sched_util_min, sched_util_max;
};

}  // namespace

bool setThisThreadSlice(double slice_ms) {
  if (slice_ms <= 0) return true;
  SchedAttr attr{};
  attr.size = sizeof attr;
  attr.sched_policy = SCHED_OTHER;
  errno = 0;
  const int nice = getpriority(PRIO_PROCESS, static_cast<id_t>(::gettid()));
  attr.sched_nice = errno == 0 ? nice : 0;
  attr.sched_runtime = static_cast<std::uint64_t>(slice_ms * 1e6);
  return ::syscall(SYS_sched_setattr, ::gettid(), &attr, 0) == 0;
}

bool setThisThreadIdle() {
  sched_param param{};
  param.sched_priority = 0;
  return ::sched_setscheduler(0, SCHED_IDLE, &param) == 0;  // 0: the calling thread
}

bool thisThreadIsIdle() { return ::sched_getscheduler(0) == SCHED_IDLE; }

}  // namespace semmap::daemon

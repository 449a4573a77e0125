#include "server/thread_sched.hpp"

#include <gtest/gtest.h>

#include <sched.h>

#include <thread>

namespace semmap::daemon {
namespace {

TEST(ThreadSched, IdleAppliesToTheCallingThreadAndWhatItStarts) {
  bool set = false, idle = false, child_idle = false, other_idle = true;
  std::thread worker([&] {
    set = setThisThreadIdle();
    idle = thisThreadIsIdle();
    std::thread child([&] { child_idle = thisThreadIsIdle(); });  // threads inherit the policy
    child.join();
  });
  worker.join();
  std::thread other([&] { other_idle = thisThreadIsIdle(); });
  other.join();
  EXPECT_TRUE(set);
  EXPECT_TRUE(idle);
  EXPECT_TRUE(child_idle);
  EXPECT_FALSE(other_idle) << "the policy leaked to a thread the idle one did not start";
  EXPECT_FALSE(thisThreadIsIdle());
}

TEST(ThreadSched, NoSliceLeavesTheDefault) {
  bool ok = false;
  std::thread t([&] { ok = setThisThreadSlice(0); });
  t.join();
  EXPECT_TRUE(ok);
}

}  // namespace
}  // namespace semmap::daemon

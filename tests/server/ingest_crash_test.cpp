// SIGKILL crash test of `semmap ingest`: kill the ingest at random moments, and after every
// kill check that the map file opens, passes PRAGMA integrity_check and holds every frame whose
// commit the ingest had reported; then let the same ingest resume to the end, with no
// duplicate frame and the map readable by `semmap map-info --check`.
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <random>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "mapstore/sqlite.hpp"
#include "tests/common/test_data.hpp"

namespace semmap {
namespace {

std::string semmapBinary() {
  const char* dir = std::getenv("SEMMAP_BUILD_DIR");
  return dir ? std::string(dir) + "/server/semmap" : std::string();
}

/// A child process whose stdout we read (stderr goes to /dev/null).
struct Child {
  pid_t pid = -1;
  int out_fd = -1;
};

Child spawn(const std::vector<std::string>& args) {
  int fds[2];
  if (pipe(fds) != 0) return {};
  const pid_t pid = fork();
  if (pid == 0) {
    dup2(fds[1], STDOUT_FILENO);
    const int devnull = open("/dev/null", O_WRONLY);
    dup2(devnull, STDERR_FILENO);
    close(fds[0]);
    close(fds[1]);
    std::vector<char*> argv;
    for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    execv(argv[0], argv.data());
    _exit(127);
  }
  close(fds[1]);
  return {pid, fds[0]};
}

/// Reads the child's stdout into `out` until it holds `lines` more newlines than before, the
/// child closes it, or `timeout` passes.
void readLines(const Child& c, std::string* out, std::size_t lines, std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  std::size_t seen = 0;
  char buf[4096];
  while (seen < lines) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
    if (left.count() <= 0) return;
    pollfd pfd{c.out_fd, POLLIN, 0};
    if (poll(&pfd, 1, static_cast<int>(left.count())) <= 0) return;
    const ssize_t n = read(c.out_fd, buf, sizeof(buf));
    if (n <= 0) return;
    out->append(buf, static_cast<std::size_t>(n));
    seen += static_cast<std::size_t>(std::count(buf, buf + n, '\n'));
  }
}

/// Reads everything the child wrote (it has exited or been killed) and reaps it.
std::string drainAndWait(const Child& c, int* status, std::string out = {}) {
  char buf[4096];
  for (ssize_t n; (n = read(c.out_fd, buf, sizeof(buf))) > 0;) out.append(buf, static_cast<std::size_t>(n));
  close(c.out_fd);
  waitpid(c.pid, status, 0);
  return out;
}

std::set<long long> committedStamps(const std::string& out) {
  std::set<long long> stamps;
  std::istringstream in(out);
  std::string word;
  long long stamp;
  while (in >> word >> stamp)
    if (word == "committed") stamps.insert(stamp);
  return stamps;
}

struct StoredFrames {
  std::set<long long> stamps;
  long long rows = 0, runs = 0;
};

StoredFrames inspect(const std::string& db_path, std::string* integrity) {
  sql::Database db(db_path, sql::Database::Mode::kReadWrite);  // write access recovers the WAL
  *integrity = db.scalarText("PRAGMA integrity_check");
  StoredFrames f;
  // Killed after SQLite created the file but before the schema's transaction committed: an
  // empty database, which the map store initialises when it next opens it.
  if (db.scalarInt("SELECT count(*) FROM sqlite_master") == 0) return f;
  sql::Query q(db, "SELECT stamp_ns FROM frames");
  while (q.step()) {
    f.stamps.insert(q.getInt(0));
    ++f.rows;
  }
  f.runs = db.scalarInt("SELECT count(*) FROM runs");
  return f;
}

TEST(IngestCrash, SurvivesSigkillAtRandomMomentsAndResumes) {
  const std::string semmap = semmapBinary();
  if (semmap.empty() || !std::filesystem::exists(semmap)) GTEST_SKIP() << "semmap binary not found via $SEMMAP_BUILD_DIR";
  const std::string db = test::tempDir("ingest-crash") + "/crash.db";
  const std::size_t frames = 40;
  const std::string uri = "sim:street?frames=" + std::to_string(frames) +
                          "&seed=11&beams=16&azimuth_step_deg=0.72&width=96&height=32";
  const std::vector<std::string> args = {semmap, "ingest", uri, "--truth", "--map", db,
                                         "--resolution-m", "0.2", "--print-commits"};
  // Kill points: most after a random number of reported commits plus a random delay (inside a
  // frame's labelling, its transaction or the tile flush), some before the first commit.
  std::mt19937 rng(20261213);
  std::uniform_int_distribution<int> delay_ms(0, 150), commits_before(0, 4);
  std::bernoulli_distribution early(0.2);
  std::set<long long> committed;
  const auto t0 = std::chrono::steady_clock::now();
  int kills = 0;
  for (; kills < 15 && std::chrono::steady_clock::now() - t0 < std::chrono::seconds(45); ++kills) {
    const Child c = spawn(args);
    ASSERT_GT(c.pid, 0);
    std::string out;
    if (early(rng)) {
      std::this_thread::sleep_for(std::chrono::milliseconds(delay_ms(rng) * 3));
    } else {
      readLines(c, &out, static_cast<std::size_t>(1 + commits_before(rng)), std::chrono::seconds(10));
      std::this_thread::sleep_for(std::chrono::milliseconds(delay_ms(rng)));
    }
    kill(c.pid, SIGKILL);
    int status = 0;
    const auto stamps = committedStamps(drainAndWait(c, &status, out));
    committed.insert(stamps.begin(), stamps.end());
    if (!std::filesystem::exists(db)) continue;  // killed before the map was created
    std::string integrity;
    const StoredFrames stored = inspect(db, &integrity);
    ASSERT_EQ(integrity, "ok") << "after kill " << kills;
    for (long long s : committed) ASSERT_TRUE(stored.stamps.count(s)) << "committed frame " << s << " lost after kill " << kills;
    ASSERT_EQ(stored.rows, static_cast<long long>(stored.stamps.size())) << "duplicate frames";
    ASSERT_LE(stored.runs, 1);
    if (WIFEXITED(status)) break;  // it finished before the kill
  }
  // Resume to the end.
  const Child c = spawn(args);
  int status = 0;
  drainAndWait(c, &status);
  ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << "resume failed, status " << status;
  std::string integrity;
  const StoredFrames stored = inspect(db, &integrity);
  EXPECT_EQ(integrity, "ok");
  EXPECT_EQ(stored.rows, static_cast<long long>(frames));
  EXPECT_EQ(stored.stamps.size(), frames);
  EXPECT_EQ(stored.runs, 1);
  for (long long s : committed) EXPECT_TRUE(stored.stamps.count(s));
  const Child info = spawn({semmap, "map-info", db, "--check"});
  drainAndWait(info, &status);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0);
  std::cout << "[crash] " << kills << " SIGKILLs, " << committed.size() << " commits reported before kills, "
            << std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() << " s\n";
}

}  // namespace
}  // namespace semmap

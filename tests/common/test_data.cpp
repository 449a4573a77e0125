#include "tests/common/test_data.hpp"

#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace semmap::test {

std::string sourceDir() { return SEMMAP_SOURCE_DIR; }

std::string fixture(const std::string& relative) { return sourceDir() + "/tests/data/" + relative; }

std::optional<std::string> sharedData(const std::string& relative) {
  std::string root = SEMMAP_DEFAULT_SHARED_DATA;
  if (const char* env = std::getenv("SEMMAP_SHARED_DATA"); env && *env) root = env;
  std::string path = relative.empty() ? root : root + "/" + relative;
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) return std::nullopt;
  return path;
}

std::string tempDir(const std::string& tag) {
  static std::atomic<int> counter{0};
  const auto base = std::filesystem::temp_directory_path() /
                    ("semmap-test-" + tag + "-" + std::to_string(::getpid()) + "-" + std::to_string(counter++));
  std::filesystem::remove_all(base);
  std::filesystem::create_directories(base);
  return base.string();
}

std::string semmapBinary() {
  if (const char* dir = std::getenv("SEMMAP_BUILD_DIR")) return std::string(dir) + "/server/semmap";
  return (std::filesystem::canonical("/proc/self/exe").parent_path().parent_path().parent_path() / "server" / "semmap").string();
}

std::string shellQuote(const std::string& s) { return "'" + s + "'"; }

int runSemmap(const std::string& args, std::string* output) {
  const std::string log = tempDir("semmap-run") + "/out.txt";
  const int status = std::system((shellQuote(semmapBinary()) + " " + args + " > " + shellQuote(log) + " 2>&1").c_str());
  std::ifstream in(log);
  std::stringstream ss;
  ss << in.rdbuf();
  *output = ss.str();
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

}  // namespace semmap::test

// `semmap query --json` and `semmap map-info --json` print the HTTP API's documents: the same
// bytes the server sends for the same question about the same map.
#include <sys/wait.h>

#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <thread>

#include "api/metrics.hpp"
#include "api/server.hpp"
#include "mapstore/semantic_map.hpp"
#include "tests/common/test_data.hpp"
// After Eigen: httplib.h pulls in <resolv.h>, whose `_res` macro breaks Eigen headers after it.
#include <httplib.h>

namespace semmap {
namespace {

std::string semmapBinary() {
  const char* dir = std::getenv("SEMMAP_BUILD_DIR");
  return dir ? std::string(dir) + "/server/semmap" : std::string();
}

/// stdout of `command` (stderr discarded), without the final newline; "" on failure.
std::string output(const std::string& command) {
  FILE* pipe = ::popen((command + " 2>/dev/null").c_str(), "r");
  if (!pipe) return {};
  std::string out;
  char buf[4096];
  while (std::size_t n = std::fread(buf, 1, sizeof buf, pipe)) out.append(buf, n);
  if (::pclose(pipe) != 0) return {};
  if (!out.empty() && out.back() == '\n') out.pop_back();
  return out;
}

TEST(QueryCli, JsonIsTheApisDocumentForTheSameQuestion) {
  const std::string semmap = semmapBinary();
  if (semmap.empty() || !std::filesystem::exists(semmap)) GTEST_SKIP() << "semmap not built ($SEMMAP_BUILD_DIR)";
  const std::string db = test::tempDir("query-cli-json") + "/map.db";
  ASSERT_EQ(std::system((semmap + " ingest 'sim:street?frames=4&seed=3&beams=16&width=200&height=60' --truth --map " +
                         db + " 2>/dev/null")
                            .c_str()),
            0);

  MapOptions o;
  o.create_if_missing = false;
  auto map = SemanticMap::open(db, o);
  api::Metrics metrics;
  api::ApiOptions options;
  options.port = 0;
  api::ApiServer server(*map, metrics, nullptr, options);
  const int port = server.bind();
  std::thread serving([&] { server.run(); });
  httplib::Client http("127.0.0.1", port);
  const auto body = [&](const std::string& path) {
    auto r = http.Get(path);
    return r && r->status == 200 ? r->body : std::string("(HTTP failed: " + path + ")");
  };
  const std::string cli = semmap + " query " + db + " ";
  EXPECT_EQ(output(cli + "nearest --class pavement --at 3.5,-2.25,0.5 --k 3 --max-distance-m 40 --json"),
            body("/v1/nearest?class=pavement&x=3.5&y=-2.25&z=0.5&k=3&max_distance_m=40"));
  EXPECT_EQ(output(cli + "nearest --class wall --at 10,4 --min-patch 1 --min-confidence 0.2 --json"),
            body("/v1/nearest?class=wall&x=10&y=4&min_patch_m2=1&min_confidence=0.2"));
  EXPECT_EQ(output(cli + "describe --at 6,-3 --radius-m 4 --min-fraction 0.05 --json"),
            body("/v1/describe?x=6&y=-3&radius_m=4&min_fraction=0.05"));
  EXPECT_EQ(output(cli + "box --min 0,-10,-2 --max 12,10,3 --class tarmac --limit 25 --offset 5 --json"),
            body("/v1/voxels?bbox=0,-10,12,10,-2,3&class=tarmac&limit=25&offset=5"));
  EXPECT_EQ(output(semmap + " map-info " + db + " --json"), body("/v1/map"));
  server.stop();
  serving.join();
}

}  // namespace
}  // namespace semmap

// Fuzz target: GET query strings. The input is a request target ("/v1/nearest?class=tarmac&x=1"),
// split and decoded exactly as httplib does for GET requests (path: decode_url; parameters:
// detail::parse_query_text), then handed to the real endpoint (api/endpoints.hpp, reading its
// parameters through api/query.hpp's QueryReader) over a small real map built once per process.
//
// A refused query is a semmap::Error. A ServerError (the map store failing on a query the API
// accepted) would be a 500 for a client mistake, so it counts as a finding too.
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <unistd.h>

#include "api/endpoints.hpp"
#include "api/errors.hpp"
#include "mapstore/semantic_map.hpp"
#include "pipeline/error.hpp"
#include "tests/fuzz/fuzz_input.hpp"
// After Eigen (through the headers above), as in api/server.cpp: with httplib.h first, clang
// rejects Eigen's product kernels.
#include <httplib.h>

namespace {

using semmap::api::Endpoints;
using semmap::api::Params;
using semmap::api::Reply;

/// Points of one rectangle, all labelled `cls` with probability 0.9.
semmap::LabelledScan rectangle(const Eigen::Vector3d& corner, const Eigen::Vector3d& u, const Eigen::Vector3d& v,
                               semmap::ClassId cls, std::int64_t stamp_ns) {
  constexpr int kSteps = 20;
  const auto leaves = static_cast<Eigen::Index>(semmap::ClassSet::defaultSet().numLeaves());
  semmap::LabelledScan scan;
  scan.stamp_ns = stamp_ns;
  scan.frame_id = "fuzz-" + std::to_string(stamp_ns);
  scan.points_lidar.resize(kSteps * kSteps, 4);
  scan.posterior.setConstant(kSteps * kSteps, leaves, 0.1f / static_cast<float>(leaves - 1));
  for (int i = 0, row = 0; i < kSteps; ++i) {
    for (int j = 0; j < kSteps; ++j, ++row) {
      const Eigen::Vector3d p = corner + u * (i / double(kSteps - 1)) + v * (j / double(kSteps - 1));
      scan.points_lidar.row(row) << float(p.x()), float(p.y()), float(p.z()), 0.5f;
      scan.posterior(row, cls.value) = 0.9f;
      scan.class_id.push_back(cls);
      scan.source_index.push_back(static_cast<std::uint32_t>(row));
      scan.segment_id.push_back(-1);
    }
  }
  return scan;
}

/// A map in a per-process temp folder: a pavement and a tarmac patch on the ground and a
/// brick wall, seen from the ENU origin. Removed when the process ends normally.
struct FuzzMap {
  std::filesystem::path dir;
  std::unique_ptr<semmap::SemanticMap> map;
  std::unique_ptr<Endpoints> endpoints;

  FuzzMap() : dir(std::filesystem::temp_directory_path() / ("fuzz_query_" + std::to_string(::getpid()))) {
    std::filesystem::remove_all(dir);
    std::filesystem::create_directories(dir);
    semmap::MapOptions options;
    options.origin = semmap::GeoPoint{51.75197, -1.25775, 110.0};
    map = semmap::SemanticMap::open((dir / "map.db").string(), options);
    const semmap::ClassSet& cs = map->classes();
    semmap::Pose pose;
    pose.source = "fuzz";
    pose.enu_origin = options.origin;
    const std::int64_t run = map->beginRun("fuzz", "hand-made");
    map->integrate(run, rectangle({2, 1, 0}, {8, 0, 0}, {0, 2, 0}, *cs.find("pavement"), 1), pose);
    map->integrate(run, rectangle({2, -4, 0}, {8, 0, 0}, {0, 3, 0}, *cs.find("tarmac"), 2), pose);
    map->integrate(run, rectangle({12, -4, 0}, {0, 7, 0}, {0, 0, 3}, *cs.find("brick_wall"), 3), pose);
    map->flush();
    endpoints = std::make_unique<Endpoints>(*map, nullptr);
  }
  ~FuzzMap() {
    endpoints.reset();
    map.reset();
    std::error_code ec;
    std::filesystem::remove_all(dir, ec);
  }
};

/// The GET routes of api/server.cpp that read query parameters; nullopt for any other path
/// (httplib answers those with a 404 without calling an endpoint).
std::optional<Reply> route(const Endpoints& e, const std::string& path, const Params& p) {
  if (path == "/v1/nearest") return e.nearest(p);
  if (path == "/v1/describe") return e.describe(p);
  if (path == "/v1/voxels") return e.voxels(p);
  if (path == "/v1/costmap") return e.costmap(p);
  if (path == "/v1/export") return e.exportMap(p);
  if (path == "/v1/map") return e.mapInfo(p);
  if (path == "/v1/classes") return e.classes(p);
  if (path == "/v1/health") return e.health(p, 0);
  return std::nullopt;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static FuzzMap fixture;
  const std::string target(semmap::fuzz::asText(data, size));
  const auto question = target.find('?');
  const std::string path = httplib::detail::decode_url(target.substr(0, question), false);
  Params params;
  if (question != std::string::npos) httplib::detail::parse_query_text(target.substr(question + 1), params);
  try {
    if (const auto reply = route(*fixture.endpoints, path, params)) FUZZ_CHECK(reply->status >= 200 && reply->status < 600);
  } catch (const semmap::api::ServerError& error) {
    std::fprintf(stderr, "fuzz_query: the map store failed on an accepted query: %s\n", error.what());
    std::abort();
  } catch (const semmap::Error&) {
  }
  return 0;
}

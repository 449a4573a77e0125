#pragma once
// What each endpoint does, independent of HTTP plumbing: decoded inputs in, a Reply out.
// ApiServer (server.hpp) routes requests here, checks tokens, maps thrown errors through
// errors.hpp and records metrics; tests call these directly as well as over HTTP.
//
// Throws semmap::Error for invalid requests (mapped as ErrorOrigin::kRequest) and ServerError
// for failures inside the map store (ErrorOrigin::kServer).
#include <cstddef>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "api/frame_codec.hpp"
#include "api/frame_sink.hpp"
#include "api/metrics.hpp"
#include "api/query.hpp"
#include "mapstore/semantic_map.hpp"

namespace semmap::api {

struct Reply {
  int status = 200;
  std::string content_type = "application/json";
  std::string body;
  std::vector<std::pair<std::string, std::string>> headers;
};

/// Bounds on what one request may ask for, so that no query can occupy the server for long.
struct QueryLimits {
  int max_k = 1000;                  // nearest: results per query
  double max_distance_m = 1000.0;    // nearest: search radius
  double max_radius_m = 100.0;       // describe: radius
  std::size_t max_page = 10000;      // voxels: hits per page
  std::size_t default_page = 1000;
  std::size_t max_costmap_cells = 16u << 20;  // costmap: width × height
  /// costmap: rasters above this many cells are built one at a time (503 + Retry-After while
  /// another is): one holds ~100 MB while it is built and encoded, so concurrent ones add up.
  std::size_t large_costmap_cells = 1u << 20;
  double min_costmap_resolution_m = 0.05;
  double max_costmap_resolution_m = 100.0;
  std::size_t max_export_bytes = 256u << 20;  // export / costmap files read into one response
  BoxLimits box;
};

using Params = std::multimap<std::string, std::string>;

class Endpoints {
 public:
  /// `sink` may be null: the server then refuses frame uploads (ingest disabled).
  Endpoints(const SemanticMap& map, FrameSink* sink, QueryLimits limits = {}, FrameLimits frame_limits = {});

  /// Liveness, and whether the live pipeline works: "degraded" with `problems` when recent
  /// frames failed to fuse or the pipeline falls behind its input.
  Reply health(const Params& params, std::size_t queue_depth, const PipelineHealth& pipeline = {}) const;
  Reply mapInfo(const Params& params) const;
  Reply classes(const Params& params) const;
  Reply nearest(const Params& params) const;
  Reply voxels(const Params& params) const;
  Reply describe(const Params& params) const;
  Reply costmap(const Params& params) const;
  /// GET /v1/export: one export at a time (503 while another runs; they hold the map's read
  /// lock for their whole duration).
  Reply exportMap(const Params& params) const;
  /// POST /v1/frames: `content_type` selects JSON (`body`) or multipart (`parts`).
  Reply postFrame(const std::string& content_type, const std::string& body,
                  const std::optional<FrameParts>& parts) const;
  Reply frameStatus(const std::string& id) const;

  const SemanticMap& map() const { return map_; }

 private:
  const SemanticMap& map_;
  FrameSink* sink_;
  QueryLimits limits_;
  FrameLimits frame_limits_;
  GeoToEnu to_enu_;
  mutable std::mutex export_mutex_;
  mutable std::mutex large_costmap_mutex_;
};

/// Parses `costs=tarmac:254,pavement:0,wall:254`: class (any node) → cost 0..254. An inner
/// node sets all its leaves; a leaf named as well keeps its own cost.
std::vector<std::pair<ClassId, std::uint8_t>> parseClassCosts(const std::string& text, const ClassSet& classes);

}  // namespace semmap::api

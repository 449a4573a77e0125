#include "api/endpoints.hpp"

#include <malloc.h>

#include <cmath>
#include <cstdio>
#include <set>

#include "api/export_files.hpp"
#include "api/errors.hpp"
#include "api/json_codec.hpp"
#include "pipeline/error.hpp"

#ifndef SEMMAP_VERSION
#define SEMMAP_VERSION "unknown"
#endif

namespace semmap::api {
namespace {

/// Runs a map-store call; its errors are the server's, not the client's.
template <class F>
auto fromStore(F&& f) -> decltype(f()) {
  try {
    return f();
  } catch (const ServerError&) {
    throw;
  } catch (const Error& e) {
    throw ServerError(e);
  }
}

Reply json(const nlohmann::json& value, int status = 200) {
  Reply r;
  r.status = status;
  r.body = dump(value);
  return r;
}

Reply errorReply(const ApiError& e, std::vector<std::pair<std::string, std::string>> headers = {}) {
  Reply r;
  r.status = e.status;
  r.body = errorBody(e);
  r.headers = std::move(headers);
  return r;
}

[[noreturn]] void invalid(const std::string& field, const std::string& message) {
  throw Error(ErrorKind::kInvalidArgument, field, message);
}

nlohmann::json enuJson(const Eigen::Vector3d& v) { return nlohmann::json::array({v.x(), v.y(), v.z()}); }

std::string fixed(double v, int decimals) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
  return buf;
}

bool startsWith(const std::string& s, const char* prefix) { return s.rfind(prefix, 0) == 0; }

}  // namespace

Endpoints::Endpoints(const SemanticMap& map, FrameSink* sink, QueryLimits limits, FrameLimits frame_limits)
    : map_(map), sink_(sink), limits_(limits), frame_limits_(frame_limits) {
  to_enu_ = [this](const GeoPoint& p) { return fromStore([&] { return map_.toEnu(p); }); };
}

Reply Endpoints::health(const Params& params, std::size_t queue_depth, const PipelineHealth& pipeline) const {
  QueryReader q(params);
  q.rejectUnread();
  nlohmann::json problems = nlohmann::json::array();
  nlohmann::json out = {{"version", SEMMAP_VERSION}, {"ingest", sink_ ? "enabled" : "disabled"}, {"queue_depth", queue_depth}};
  if (sink_) {
    if (pipeline.recent_failures > 0)
      problems.push_back(std::to_string(pipeline.recent_failures) + " of the last " + std::to_string(pipeline.recent_frames) +
                         " frames could not be fused into the map; latest: " + pipeline.last_failure);
    if (pipeline.behind)
      problems.push_back("the pipeline falls behind its input: " + fixed(pipeline.done_per_s, 1) + " of " +
                         fixed(pipeline.arriving_per_s, 1) + " frames/s arriving are done");
    out["pipeline"] = {{"recent_frames", pipeline.recent_frames},
                       {"recent_failures", pipeline.recent_failures},
                       {"arriving_per_s", pipeline.arriving_per_s},
                       {"done_per_s", pipeline.done_per_s},
                       {"behind", pipeline.behind}};
  }
  out["status"] = problems.empty() ? "ok" : "degraded";
  out["problems"] = std::move(problems);
  return json(out);
}

Reply Endpoints::mapInfo(const Params& params) const {
  QueryReader q(params);
  q.rejectUnread();
  const MapInfo info = fromStore([&] { return map_.info(); });
  nlohmann::json out = mapInfoJson(info, map_.classes());
  if (!info.bounds_enu.isEmpty()) {
    const GeoPoint sw = fromStore([&] { return map_.toWgs84(info.bounds_enu.min()); });
    const GeoPoint ne = fromStore([&] { return map_.toWgs84(info.bounds_enu.max()); });
    out["bounds_wgs84"] = {{"min", {sw.lat_deg, sw.lon_deg, sw.alt_m}}, {"max", {ne.lat_deg, ne.lon_deg, ne.alt_m}}};
  }
  return json(out);
}

Reply Endpoints::classes(const Params& params) const {
  QueryReader q(params);
  q.rejectUnread();
  return json(classesJson(map_.classes()));
}

Reply Endpoints::nearest(const Params& params) const {
  QueryReader q(params);
  NearestQuery nq;
  const auto cls = q.classId("class", map_.classes());
  if (!cls) invalid("class", "is required; valid classes: " + map_.classes().namesList());
  nq.cls = *cls;
  nq.at_enu = *readPosition(q, to_enu_);
  nq.k = static_cast<int>(q.integer("k", 1, limits_.max_k).value_or(1));
  nq.max_distance_m = q.number("max_distance_m", {1e-3, limits_.max_distance_m}).value_or(50.0);
  nq.min_confidence = q.number("min_confidence", {0.0, 1.0}).value_or(0.0);
  nq.min_patch_m2 = q.number("min_patch_m2", {0.0, kMaxMinPatchM2}).value_or(kDefaultMinPatchM2);
  q.rejectUnread();

  const auto hits = fromStore([&] { return map_.nearest(nq); });
  // Written directly (JsonWriter), not through nlohmann: this is the most frequent request.
  JsonWriter w;
  w.beginObject().key("query").beginObject();
  w.key("class").value(className(map_.classes(), nq.cls));
  w.key("enu").beginArray().value(nq.at_enu.x()).value(nq.at_enu.y()).value(nq.at_enu.z()).endArray();
  w.key("k").value(nq.k).key("max_distance_m").value(nq.max_distance_m).key("min_confidence").value(nq.min_confidence);
  w.key("min_patch_m2").value(nq.min_patch_m2);
  w.endObject().key("results").beginArray();
  for (const VoxelHit& h : hits) writeHit(w, h, map_.classes());
  w.endArray().endObject();
  Reply r;
  r.body = w.take();
  return r;
}

Reply Endpoints::voxels(const Params& params) const {
  QueryReader q(params);
  BoxQuery bq;
  bq.box_enu = readBox(q, to_enu_, limits_.box);
  bq.cls = q.classId("class", map_.classes());
  bq.min_confidence = q.number("min_confidence", {0.0, 1.0}).value_or(0.0);
  const auto limit = static_cast<std::size_t>(
      q.integer("limit", 1, static_cast<long long>(limits_.max_page)).value_or(static_cast<long long>(limits_.default_page)));
  bq.offset = static_cast<std::size_t>(q.integer("offset", 0, 1'000'000'000).value_or(0));
  q.rejectUnread();

  bq.limit = limit + 1;  // one extra tells whether another page follows
  auto hits = fromStore([&] { return map_.box(bq); });
  const bool more = hits.size() > limit;
  if (more) hits.resize(limit);
  nlohmann::json list = nlohmann::json::array();
  for (const VoxelHit& h : hits) list.push_back(hitJson(h, map_.classes()));
  return json({{"voxels", list},
               {"count", hits.size()},
               {"offset", bq.offset},
               {"next_offset", more ? nlohmann::json(bq.offset + limit) : nlohmann::json()},
               {"bbox_enu", {enuJson(bq.box_enu.min()), enuJson(bq.box_enu.max())}}});
}

Reply Endpoints::describe(const Params& params) const {
  QueryReader q(params);
  const Eigen::Vector3d at = *readPosition(q, to_enu_);
  const double radius = q.number("radius_m", {1e-3, limits_.max_radius_m}).value_or(5.0);
  DescribeOptions options;
  options.min_fraction = q.number("min_fraction", {0.0, 1.0}).value_or(options.min_fraction);
  q.rejectUnread();
  const PlaceDescription place = fromStore([&] { return map_.describe(at, radius, options); });
  nlohmann::json out = describeJson(place, map_.classes());
  out["query"] = {{"enu", enuJson(at)}, {"radius_m", radius}};
  return json(out);
}

std::vector<std::pair<ClassId, std::uint8_t>> parseClassCosts(const std::string& text, const ClassSet& classes) {
  std::map<ClassId, std::uint8_t> explicit_leaf, from_parent;
  std::set<std::string> seen;
  std::size_t start = 0;
  while (start <= text.size()) {
    const auto comma = text.find(',', start);
    const std::string item = text.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
    const auto colon = item.find(':');
    if (colon == std::string::npos) invalid("costs", "expected class:cost pairs such as tarmac:254,pavement:0");
    const std::string name = item.substr(0, colon);
    const auto cost = parseFiniteNumber(item.substr(colon + 1));
    if (!cost || *cost < 0 || *cost > 254 || std::floor(*cost) != *cost)
      invalid("costs", "cost of '" + name.substr(0, 64) + "' must be an integer 0 (free) .. 254 (lethal)");
    const auto id = classes.find(name);
    if (!id) invalid("costs", "unknown class '" + name.substr(0, 64) + "'; valid classes: " + classes.namesList());
    if (!seen.insert(name).second) invalid("costs", "class '" + name + "' given twice");
    const auto c = static_cast<std::uint8_t>(*cost);
    if (classes.info(*id).is_leaf) {
      explicit_leaf[*id] = c;
    } else {
      for (ClassId leaf : classes.leaves())
        if (classes.covers(*id, leaf)) from_parent[leaf] = c;
    }
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  for (const auto& [leaf, c] : explicit_leaf) from_parent[leaf] = c;
  return {from_parent.begin(), from_parent.end()};
}

Reply Endpoints::costmap(const Params& params) const {
  QueryReader q(params);
  const Eigen::AlignedBox3d box = readBox(q, to_enu_, limits_.box);
  CostmapRequest request;
  request.box_enu = Eigen::AlignedBox2d(box.min().head<2>(), box.max().head<2>());
  request.resolution_m =
      q.number("resolution_m", {limits_.min_costmap_resolution_m, limits_.max_costmap_resolution_m}).value_or(0.5);
  const auto costs = q.text("costs");
  if (!costs) invalid("costs", "is required, e.g. costs=pavement:0,tarmac:254,wall:254");
  request.class_costs = parseClassCosts(*costs, map_.classes());
  request.unknown_cost = static_cast<std::uint8_t>(q.integer("unknown_cost", 0, 255).value_or(255));
  request.unlisted_cost = static_cast<std::uint8_t>(q.integer("unlisted_cost", 0, 254).value_or(request.unlisted_cost));
  const std::string format = q.choice("format", {"json", "png", "pgm", "yaml"}).value_or("json");
  q.rejectUnread();

  const Eigen::Vector2d size = request.box_enu.sizes();
  const double cells = std::ceil(size.x() / request.resolution_m) * std::ceil(size.y() / request.resolution_m);
  if (cells > static_cast<double>(limits_.max_costmap_cells))
    invalid("resolution_m", "the box would need " + std::to_string(static_cast<long long>(cells)) + " cells; the limit is " +
                                std::to_string(limits_.max_costmap_cells) + " (use a coarser resolution or a smaller box)");

  std::unique_lock large(large_costmap_mutex_, std::defer_lock);
  if (cells > static_cast<double>(limits_.large_costmap_cells) && !large.try_lock()) {
    Reply busy = errorReply(clientError(503, "busy", "another large costmap is being built; retry shortly"));
    busy.headers.emplace_back("Retry-After", "1");
    return busy;
  }
  // A large raster's memory goes back to the system when it is sent (glibc keeps freed blocks
  // of the serving threads' arenas otherwise).
  struct TrimAfterLarge {
    bool large;
    ~TrimAfterLarge() {
      if (large) ::malloc_trim(0);
    }
  } trim{large.owns_lock()};
  Reply r;
  if (format == "json") {
    const Costmap map = fromStore([&] { return map_.costmap(request); });
    r.body = costmapJsonText(map);
    return r;
  }
  // The image formats are the map store's costmap export (the ROS map_server files that
  // `semmap export --format costmap` writes), so both paths give identical bytes.
  ExportOptions options;
  options.costmap = request;
  const ExportedFiles files = fromStore([&] {
    return exportToMemory(map_, ExportFormat::kCostmap, "costmap.pgm", options, limits_.max_export_bytes);
  });
  if (format == "pgm") {
    r.content_type = "image/x-portable-graymap";
    r.body = files.bySuffix(".pgm").bytes;
    r.headers.emplace_back("Content-Disposition", "attachment; filename=\"costmap.pgm\"");
  } else if (format == "png") {
    r.content_type = "image/png";
    r.body = pgmToPng(files.bySuffix(".pgm").bytes);
    r.headers.emplace_back("Content-Disposition", "inline; filename=\"costmap.png\"");
  } else {
    r.content_type = "application/yaml";
    r.body = files.bySuffix(".yaml").bytes;
    r.headers.emplace_back("Content-Disposition", "attachment; filename=\"costmap.yaml\"");
  }
  return r;
}

Reply Endpoints::exportMap(const Params& params) const {
  struct FormatInfo {
    ExportFormat format;
    const char* file;
    const char* content_type;
  };
  static const std::map<std::string, FormatInfo> kFormats = {
      {"ply", {ExportFormat::kPly, "map.ply", "application/octet-stream"}},
      {"pcd", {ExportFormat::kPcd, "map.pcd", "application/octet-stream"}},
      {"geojson", {ExportFormat::kGeoJson, "map.geojson", "application/geo+json"}},
      {"ot", {ExportFormat::kSemanticOt, "map.ot", "application/octet-stream"}},
      {"color-ot", {ExportFormat::kColorOt, "map_color.ot", "application/octet-stream"}}};
  QueryReader q(params);
  const auto format = q.choice("format", {"ply", "pcd", "geojson", "ot", "color-ot"});
  if (!format) invalid("format", "is required: ply, pcd, geojson, ot or color-ot");
  ExportOptions options;
  if (q.has("bbox") || q.has("bbox_wgs84")) {
    options.bbox_enu = readBox(q, to_enu_, limits_.box);
  } else {
    q.text("bbox");
    q.text("bbox_wgs84");
  }
  options.min_confidence = q.number("min_confidence", {0.0, 1.0}).value_or(0.0);
  options.binary = q.integer("ascii", 0, 1).value_or(0) == 0;
  options.geojson_cell_m = q.number("geojson_cell_m", {0.05, 100.0}).value_or(options.geojson_cell_m);
  q.rejectUnread();

  std::unique_lock busy(export_mutex_, std::try_to_lock);
  if (!busy.owns_lock()) {
    Reply r = errorReply(clientError(503, "busy", "another export is running; retry shortly"));
    r.headers.emplace_back("Retry-After", "5");
    return r;
  }
  const FormatInfo& info = kFormats.at(*format);
  const ExportedFiles files =
      fromStore([&] { return exportToMemory(map_, info.format, info.file, options, limits_.max_export_bytes); });
  Reply r;
  r.content_type = info.content_type;
  r.body = files.files.front().bytes;
  r.headers = {{"Content-Disposition", std::string("attachment; filename=\"") + info.file + "\""},
               {"X-Export-Voxels", std::to_string(files.result.voxels)}};
  const Eigen::Vector3d& off = files.result.offset_enu;
  if (!off.isZero())
    r.headers.emplace_back("X-Export-Offset-Enu",
                           std::to_string(off.x()) + "," + std::to_string(off.y()) + "," + std::to_string(off.z()));
  return r;
}

Reply Endpoints::postFrame(const std::string& content_type, const std::string& body,
                           const std::optional<FrameParts>& parts) const {
  if (!sink_)
    return errorReply(clientError(503, "ingest_disabled", "this server was started without a model: it serves the map read-only"));
  FrameDecodeContext context;
  context.limits = frame_limits_;
  context.to_enu = to_enu_;
  context.map_origin = fromStore([&] { return map_.info().origin; });
  Frame frame;
  if (startsWith(content_type, "application/json")) {
    frame = decodeFrameJson(body, context);
  } else if (startsWith(content_type, "multipart/form-data")) {
    if (!parts) invalid("meta", "multipart body needs a 'meta' part");
    frame = decodeFrameParts(*parts, context);
  } else {
    return errorReply(clientError(415, "unsupported_media_type",
                                  "send application/json or multipart/form-data (see docs/api.md)", "Content-Type"));
  }
  const SubmitResult result = sink_->submit(std::move(frame), "http");
  if (!result.accepted) {
    if (result.retryable)
      return errorReply(clientError(503, "queue_full", "frame queue full (" + result.reason + "); retry later"),
                        {{"Retry-After", "1"}});
    return errorReply(clientError(503, "unavailable", result.reason));
  }
  Reply r = json({{"id", result.id}, {"status", "queued"}, {"status_url", "/v1/frames/" + result.id}}, 202);
  r.headers.emplace_back("Location", "/v1/frames/" + result.id);
  return r;
}

Reply Endpoints::frameStatus(const std::string& id) const {
  if (!sink_) return errorReply(clientError(404, "not_found", "ingest is disabled on this server", "id"));
  const auto status = sink_->status(id);
  if (!status) return errorReply(clientError(404, "not_found", "no frame with this id (or it is too old to be remembered)", "id"));
  return json(frameStatusJson(*status));
}

}  // namespace semmap::api

#include "api/json_codec.hpp"

#include <cstdio>

namespace semmap::api {
namespace {

nlohmann::json vec3(const Eigen::Vector3d& v) { return nlohmann::json::array({v.x(), v.y(), v.z()}); }

nlohmann::json geo(const GeoPoint& p) { return nlohmann::json::array({p.lat_deg, p.lon_deg, p.alt_m}); }

}  // namespace

std::string hexColor(const Rgb& color) {
  char buf[8];
  std::snprintf(buf, sizeof buf, "#%02x%02x%02x", color.r, color.g, color.b);
  return buf;
}

std::string className(const ClassSet& classes, ClassId id) {
  return classes.contains(id) ? classes.info(id).name : std::string("unknown");
}

nlohmann::json classesJson(const ClassSet& classes) {
  nlohmann::json nodes = nlohmann::json::array();
  for (const ClassInfo& c : classes.nodes()) {
    nodes.push_back({{"id", c.id.value},
                     {"name", c.name},
                     {"display_name", c.display_name},
                     {"color", hexColor(c.color)},
                     {"parent", c.parent ? nlohmann::json(className(classes, *c.parent)) : nlohmann::json()},
                     {"leaf", c.is_leaf},
                     {"ground", c.is_ground}});
  }
  nlohmann::json metas = nlohmann::json::array();
  for (const MetaClass& m : classes.metaClasses()) {
    nlohmann::json members = nlohmann::json::array();
    for (ClassId id : m.members) members.push_back(className(classes, id));
    metas.push_back({{"name", m.name}, {"display_name", m.display_name}, {"members", members}});
  }
  return {{"classes", nodes}, {"meta_classes", metas}};
}

nlohmann::json hitJson(const VoxelHit& hit, const ClassSet& classes) {
  return {{"class", className(classes, hit.cls)},
          {"enu", vec3(hit.enu)},
          {"wgs84", geo(hit.wgs84)},
          {"distance_m", hit.distance_m},
          {"confidence", hit.confidence},
          {"observations", hit.observations}};
}

void writeHit(JsonWriter& w, const VoxelHit& hit, const ClassSet& classes) {
  const auto triple = [&](double a, double b, double c) { w.beginArray().value(a).value(b).value(c).endArray(); };
  w.beginObject().key("class").value(className(classes, hit.cls));
  w.key("enu");
  triple(hit.enu.x(), hit.enu.y(), hit.enu.z());
  w.key("wgs84");
  triple(hit.wgs84.lat_deg, hit.wgs84.lon_deg, hit.wgs84.alt_m);
  w.key("distance_m").value(hit.distance_m);
  w.key("confidence").value(static_cast<double>(hit.confidence));
  w.key("observations").value(hit.observations);
  w.endObject();
}

nlohmann::json mapInfoJson(const MapInfo& info, const ClassSet& classes) {
  nlohmann::json bounds;  // null for an empty map
  if (!info.bounds_enu.isEmpty())
    bounds = {{"min_enu", vec3(info.bounds_enu.min())}, {"max_enu", vec3(info.bounds_enu.max())}};
  nlohmann::json counts = nlohmann::json::object();
  for (const auto& [name, n] : info.class_voxel_counts) counts[name] = n;
  nlohmann::json runs = nlohmann::json::array();
  for (const RunInfo& r : info.runs)
    runs.push_back({{"id", r.id}, {"source", r.source}, {"model", r.model}, {"started_utc", r.started_utc},
                    {"frames", r.frames}});
  nlohmann::json class_names = nlohmann::json::array();
  for (const ClassInfo& c : classes.nodes()) class_names.push_back(c.name);
  return {{"origin", {{"lat_deg", info.origin.lat_deg}, {"lon_deg", info.origin.lon_deg}, {"alt_m", info.origin.alt_m}}},
          {"frame", "ENU (east, north, up) metres at origin"},
          {"resolution_m", info.resolution_m},
          {"tile_size_m", info.tile_size_m},
          {"bounds", bounds},
          {"classes", class_names},
          {"counts", counts},
          {"voxels", info.voxels},
          {"tiles", info.tiles},
          {"frames", info.frames},
          {"runs", runs},
          {"model_id", info.model_id},
          {"schema_version", info.schema_version},
          {"repaired", info.warnings}};
}

nlohmann::json describeJson(const PlaceDescription& place, const ClassSet& classes) {
  nlohmann::json list = nlohmann::json::array();
  for (const auto& [id, fraction] : place.fractions) {
    list.push_back({{"class", className(classes, id)},
                    {"display_name", classes.contains(id) ? classes.info(id).display_name : "Unknown"},
                    {"fraction", fraction}});
  }
  return {{"description", place.text}, {"classes", list}, {"voxels", place.voxels}};
}

nlohmann::json costmapJson(const Costmap& costmap) {
  return {{"width", costmap.width},
          {"height", costmap.height},
          {"resolution_m", costmap.resolution_m},
          {"origin_enu", nlohmann::json::array({costmap.origin_enu.x(), costmap.origin_enu.y()})},
          {"row_order", "south_to_north"},
          {"unknown", 255},
          {"cells", costmap.cells}};
}

std::string costmapJsonText(const Costmap& costmap) {
  Costmap head = costmap;
  head.cells.clear();
  std::string text = dump(costmapJson(head));
  // Keys are sorted, so the document starts {"cells":[] ... : the cells go between the brackets.
  const std::string key = "\"cells\":[";
  const std::size_t at = text.find(key);
  if (at == std::string::npos) throw std::logic_error("costmap JSON without cells");
  std::string cells;
  cells.reserve(costmap.cells.size() * 4);
  char digits[4];
  for (std::size_t i = 0; i < costmap.cells.size(); ++i) {
    if (i) cells += ',';
    const unsigned v = costmap.cells[i];
    int n = 0;
    if (v >= 100) digits[n++] = static_cast<char>('0' + v / 100);
    if (v >= 10) digits[n++] = static_cast<char>('0' + v / 10 % 10);
    digits[n++] = static_cast<char>('0' + v % 10);
    cells.append(digits, static_cast<std::size_t>(n));
  }
  text.insert(at + key.size(), cells);
  return text;
}

nlohmann::json frameStatusJson(const FrameStatus& status) {
  nlohmann::json out{{"id", status.id},
                     {"origin", status.origin},
                     {"stamp_ns", status.stamp_ns},
                     {"status", toString(status.state)}};
  if (!status.error.empty()) out["error"] = status.error;
  if (status.labels) {
    const LabelSummary& l = *status.labels;
    nlohmann::json counts = nlohmann::json::object();
    for (const auto& [name, n] : l.class_counts) counts[name] = n;
    nlohmann::json stages = nlohmann::json::object();
    for (const auto& [name, ms] : l.stage_ms) stages[name] = ms;
    out["labels"] = {{"points_in", l.points_in},
                     {"points_labelled", l.points_labelled},
                     {"class_counts", counts},
                     {"stage_ms", stages}};
  }
  return out;
}

std::string dump(const nlohmann::json& value) {
  return value.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

}  // namespace semmap::api

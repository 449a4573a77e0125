#include "mapstore/json.hpp"

#include <charconv>
#include <cmath>
#include <cstdio>

namespace semmap {

std::string jsonQuote(const std::string& text) {
  std::string out = "\"";
  for (unsigned char c : text) {
    switch (c) {
      case '"': out += "\\\""; break;
      case '\\': out += "\\\\"; break;
      case '\n': out += "\\n"; break;
      case '\t': out += "\\t"; break;
      case '\r': out += "\\r"; break;
      default:
        if (c < 0x20) {
          char buf[8];
          std::snprintf(buf, sizeof(buf), "\\u%04x", c);
          out += buf;
        } else {
          out += static_cast<char>(c);
        }
    }
  }
  return out + "\"";
}

std::string jsonNumber(double v) {
  if (!std::isfinite(v)) return "null";
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof(buf), v);
  return std::string(buf, r.ptr);
}

namespace {

std::string vec3(double a, double b, double c) {
  std::string out(1, '[');
  out += jsonNumber(a);
  out += ',';
  out += jsonNumber(b);
  out += ',';
  out += jsonNumber(c);
  out += ']';
  return out;
}

std::string className(const ClassSet& classes, ClassId c) {
  return classes.contains(c) ? classes.info(c).name : std::string("unknown");
}

}  // namespace

std::string hitsToJson(const std::vector<VoxelHit>& hits, const ClassSet& classes) {
  std::string out = "{\"results\":[";
  for (std::size_t i = 0; i < hits.size(); ++i) {
    const VoxelHit& h = hits[i];
    if (i) out += ',';
    out += "{\"class\":" + jsonQuote(className(classes, h.cls)) + ",\"enu\":" + vec3(h.enu.x(), h.enu.y(), h.enu.z()) +
           ",\"wgs84\":" + vec3(h.wgs84.lat_deg, h.wgs84.lon_deg, h.wgs84.alt_m) +
           ",\"distance_m\":" + jsonNumber(h.distance_m) + ",\"confidence\":" + jsonNumber(h.confidence) +
           ",\"observations\":" + std::to_string(h.observations) + "}";
  }
  return out + "]}";
}

std::string describeToJson(const PlaceDescription& d, const ClassSet& classes) {
  std::string out = "{\"text\":" + jsonQuote(d.text) + ",\"voxels\":" + std::to_string(d.voxels) + ",\"fractions\":[";
  for (std::size_t i = 0; i < d.fractions.size(); ++i) {
    const auto& [c, f] = d.fractions[i];
    if (i) out += ',';
    out += "{\"class\":" + jsonQuote(className(classes, c)) + ",\"display_name\":" +
           jsonQuote(classes.contains(c) ? classes.info(c).display_name : "Unknown") + ",\"fraction\":" + jsonNumber(f) + "}";
  }
  return out + "]}";
}

std::string infoToJson(const MapInfo& mi) {
  std::string out = "{\"origin\":{\"lat_deg\":" + jsonNumber(mi.origin.lat_deg) + ",\"lon_deg\":" +
                    jsonNumber(mi.origin.lon_deg) + ",\"alt_m\":" + jsonNumber(mi.origin.alt_m) + "}";
  out += ",\"resolution_m\":" + jsonNumber(mi.resolution_m) + ",\"tile_size_m\":" + jsonNumber(mi.tile_size_m);
  out += ",\"model_id\":" + jsonQuote(mi.model_id) + ",\"schema_version\":" + std::to_string(mi.schema_version);
  out += ",\"voxels\":" + std::to_string(mi.voxels) + ",\"tiles\":" + std::to_string(mi.tiles) +
         ",\"frames\":" + std::to_string(mi.frames);
  if (mi.bounds_enu.isEmpty()) {
    out += ",\"bounds_enu\":null";
  } else {
    const auto &a = mi.bounds_enu.min(), &b = mi.bounds_enu.max();
    out += ",\"bounds_enu\":{\"min\":" + vec3(a.x(), a.y(), a.z()) + ",\"max\":" + vec3(b.x(), b.y(), b.z()) + "}";
  }
  out += ",\"class_voxel_counts\":{";
  for (std::size_t i = 0; i < mi.class_voxel_counts.size(); ++i)
  {
    if (i) out += ',';
    out += jsonQuote(mi.class_voxel_counts[i].first);
    out += ':';
    out += std::to_string(mi.class_voxel_counts[i].second);
  }
  out += "},\"runs\":[";
  for (std::size_t i = 0; i < mi.runs.size(); ++i) {
    const RunInfo& r = mi.runs[i];
    if (i) out += ',';
    out += "{\"id\":" + std::to_string(r.id) + ",\"source\":" + jsonQuote(r.source) + ",\"model\":" + jsonQuote(r.model) +
           ",\"started_utc\":" + jsonQuote(r.started_utc) + ",\"frames\":" + std::to_string(r.frames) + "}";
  }
  return out + "]}";
}

}  // namespace semmap

#include "api/query.hpp"

#include <charconv>
#include <cmath>
#include <sstream>

#include "pipeline/error.hpp"

namespace semmap::api {
namespace {

[[noreturn]] void invalid(const std::string& name, const std::string& message) {
  throw Error(ErrorKind::kInvalidArgument, name, message);
}

std::string formatNumber(double v) {
  std::ostringstream out;
  out << v;
  return out.str();
}

void checkRange(const std::string& name, double value, NumberRange range) {
  if (value < range.min || value > range.max)
    invalid(name, "must be between " + formatNumber(range.min) + " and " + formatNumber(range.max) +
                      ", got " + formatNumber(value));
}

/// Echoes client text into messages safely: bounded length, printable ASCII only.
std::string quoted(const std::string& text) {
  std::string out = "'";
  for (std::size_t i = 0; i < text.size() && i < 64; ++i) {
    const unsigned char c = static_cast<unsigned char>(text[i]);
    out += (c >= 0x20 && c < 0x7f) ? static_cast<char>(c) : '?';
  }
  if (text.size() > 64) out += "...";
  return out + "'";
}

}  // namespace

std::optional<double> parseFiniteNumber(const std::string& text) {
  if (text.empty() || text.size() > 64) return std::nullopt;
  double value = 0;
  const char* first = text.data();
  const char* last = text.data() + text.size();
  const auto [ptr, ec] = std::from_chars(first, last, value, std::chars_format::general);
  if (ec != std::errc() || ptr != last || !std::isfinite(value)) return std::nullopt;
  return value;
}

QueryReader::QueryReader(const std::multimap<std::string, std::string>& params) : params_(params) {}

bool QueryReader::has(const std::string& name) const { return params_.count(name) > 0; }

const std::string* QueryReader::single(const std::string& name) {
  read_.insert(name);
  const auto n = params_.count(name);
  if (n == 0) return nullptr;
  if (n > 1) invalid(name, "given " + std::to_string(n) + " times; give it once");
  return &params_.find(name)->second;
}

std::optional<std::string> QueryReader::text(const std::string& name) {
  const std::string* v = single(name);
  if (!v) return std::nullopt;
  return *v;
}

std::string QueryReader::requiredText(const std::string& name) {
  auto v = text(name);
  if (!v) invalid(name, "is required");
  return *v;
}

std::optional<double> QueryReader::number(const std::string& name, NumberRange range) {
  const std::string* v = single(name);
  if (!v) return std::nullopt;
  const auto value = parseFiniteNumber(*v);
  if (!value) invalid(name, "must be a finite decimal number, got " + quoted(*v));
  checkRange(name, *value, range);
  return value;
}

double QueryReader::requiredNumber(const std::string& name, NumberRange range) {
  auto v = number(name, range);
  if (!v) invalid(name, "is required");
  return *v;
}

std::optional<long long> QueryReader::integer(const std::string& name, long long min, long long max) {
  const std::string* v = single(name);
  if (!v) return std::nullopt;
  long long value = 0;
  const char* last = v->data() + v->size();
  const auto [ptr, ec] = std::from_chars(v->data(), last, value);
  if (v->empty() || ec != std::errc() || ptr != last)
    invalid(name, "must be an integer, got " + quoted(*v));
  if (value < min || value > max)
    invalid(name, "must be between " + std::to_string(min) + " and " + std::to_string(max) + ", got " +
                      std::to_string(value));
  return value;
}

std::optional<std::vector<double>> QueryReader::numberList(const std::string& name, std::size_t min_count,
                                                           std::size_t max_count) {
  const std::string* v = single(name);
  if (!v) return std::nullopt;
  std::vector<double> values;
  std::size_t start = 0;
  while (start <= v->size()) {
    const auto comma = v->find(',', start);
    const std::string item = v->substr(start, comma == std::string::npos ? std::string::npos : comma - start);
    const auto value = parseFiniteNumber(item);
    if (!value) invalid(name, "item " + std::to_string(values.size() + 1) + " is not a finite number: " + quoted(item));
    values.push_back(*value);
    if (values.size() > max_count) break;
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  if (values.size() < min_count || values.size() > max_count) {
    const std::string expected = min_count == max_count ? std::to_string(min_count)
                                                        : std::to_string(min_count) + " to " + std::to_string(max_count);
    invalid(name, "expected " + expected + " comma-separated numbers");
  }
  return values;
}

std::optional<ClassId> QueryReader::classId(const std::string& name, const ClassSet& classes) {
  const std::string* v = single(name);
  if (!v) return std::nullopt;
  const auto id = classes.find(*v);
  if (!id) invalid(name, "unknown class " + quoted(*v) + "; valid classes: " + classes.namesList());
  return id;
}

std::optional<std::string> QueryReader::choice(const std::string& name, const std::vector<std::string>& allowed) {
  const std::string* v = single(name);
  if (!v) return std::nullopt;
  std::string list;
  for (const auto& a : allowed) {
    if (a == *v) return a;
    list += (list.empty() ? "" : ", ") + a;
  }
  invalid(name, "must be one of " + list + ", got " + quoted(*v));
}

void QueryReader::rejectUnread() const {
  for (const auto& [name, value] : params_) {
    if (read_.count(name)) continue;
    std::string known;
    for (const auto& k : read_) known += (known.empty() ? "" : ", ") + k;
    invalid(name, "unknown parameter " + quoted(name) + "; this endpoint takes: " + known);
  }
}

std::optional<Eigen::Vector3d> readPosition(QueryReader& query, const GeoToEnu& to_enu, bool required) {
  const bool has_enu = query.has("x") || query.has("y") || query.has("z");
  const bool has_geo = query.has("lat") || query.has("lon") || query.has("alt");
  if (has_enu && has_geo)
    invalid(query.has("lat") ? "lat" : (query.has("lon") ? "lon" : "alt"),
            "conflicts with x/y/z: give the position either in ENU (x, y[, z]) or in WGS84 (lat, lon[, alt])");
  if (!has_enu && !has_geo) {
    // Mark the vocabulary as read so rejectUnread() lists it.
    for (const char* n : {"x", "y", "z", "lat", "lon", "alt"}) query.text(n);
    if (required) invalid("x", "a position is required: x, y[, z] (ENU metres) or lat, lon[, alt] (degrees)");
    return std::nullopt;
  }
  constexpr NumberRange kEnuRange{-1e7, 1e7};
  if (has_enu) {
    const double x = query.requiredNumber("x", kEnuRange);
    const double y = query.requiredNumber("y", kEnuRange);
    const double z = query.number("z", kEnuRange).value_or(0.0);
    return Eigen::Vector3d(x, y, z);
  }
  GeoPoint p;
  p.lat_deg = query.requiredNumber("lat", {-90.0, 90.0});
  p.lon_deg = query.requiredNumber("lon", {-180.0, 180.0});
  const auto alt = query.number("alt", {-1e4, 1e5});
  if (alt) return to_enu(GeoPoint{p.lat_deg, p.lon_deg, *alt});
  // No altitude: query at the map origin's height (ENU z = 0), like x/y without z, rather
  // than on the ellipsoid, which can be tens of metres below the street.
  Eigen::Vector3d enu = to_enu(GeoPoint{p.lat_deg, p.lon_deg, 0.0});
  enu.z() = 0.0;
  return enu;
}

Eigen::AlignedBox3d readBox(QueryReader& query, const GeoToEnu& to_enu, const BoxLimits& limits) {
  const bool has_enu = query.has("bbox");
  const bool has_geo = query.has("bbox_wgs84");
  if (has_enu && has_geo) invalid("bbox_wgs84", "conflicts with bbox: give one of them");
  Eigen::AlignedBox3d box;
  if (has_geo) {
    const auto v = *query.numberList("bbox_wgs84", 4, 4);
    if (v[0] < -180 || v[2] > 180 || v[1] < -90 || v[3] > 90)
      invalid("bbox_wgs84", "longitudes must be in [-180, 180] and latitudes in [-90, 90]");
    if (!(v[0] < v[2]) || !(v[1] < v[3]))
      invalid("bbox_wgs84", "expected lon_min,lat_min,lon_max,lat_max with min < max");
    for (double lon : {v[0], v[2]})
      for (double lat : {v[1], v[3]}) box.extend(to_enu(GeoPoint{lat, lon, 0.0}));
    box.min().z() = limits.default_z_min_m;
    box.max().z() = limits.default_z_max_m;
  } else {
    query.text("bbox_wgs84");  // vocabulary
    const auto v = query.numberList("bbox", 4, 6);
    if (!v) invalid("bbox", "is required: xmin,ymin,xmax,ymax[,zmin,zmax] (ENU metres) or bbox_wgs84=...");
    if (v->size() == 5) invalid("bbox", "expected 4 or 6 numbers, got 5");
    const auto& b = *v;
    const double z_min = b.size() == 6 ? b[4] : limits.default_z_min_m;
    const double z_max = b.size() == 6 ? b[5] : limits.default_z_max_m;
    if (!(b[0] < b[2]) || !(b[1] < b[3]) || !(z_min < z_max))
      invalid("bbox", "each minimum must be smaller than its maximum (xmin,ymin,xmax,ymax[,zmin,zmax])");
    box = Eigen::AlignedBox3d(Eigen::Vector3d(b[0], b[1], z_min), Eigen::Vector3d(b[2], b[3], z_max));
  }
  const Eigen::Vector3d size = box.sizes();
  if (size.x() > limits.max_extent_m || size.y() > limits.max_extent_m)
    invalid(has_geo ? "bbox_wgs84" : "bbox",
            "box is " + formatNumber(size.x()) + " x " + formatNumber(size.y()) + " m; the limit is " +
                formatNumber(limits.max_extent_m) + " m per side (page through smaller boxes)");
  return box;
}

}  // namespace semmap::api

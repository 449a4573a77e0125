#include "drivers/sim/uri.hpp"

#include <charconv>
#include <cmath>
#include <sstream>
#include <vector>

#include "pipeline/error.hpp"

namespace semmap::sim {
namespace {

[[noreturn]] void invalid(const std::string& key, const std::string& message) {
  throw Error(ErrorKind::kInvalidArgument, key, message);
}

std::vector<std::string> split(const std::string& text, char separator) {
  std::vector<std::string> parts;
  std::size_t start = 0;
  while (true) {
    const std::size_t end = text.find(separator, start);
    parts.push_back(text.substr(start, end == std::string::npos ? std::string::npos : end - start));
    if (end == std::string::npos) return parts;
    start = end + 1;
  }
}

/// Whole-string double parse (std::from_chars: locale-independent, no leading '+' or spaces).
std::optional<double> parseDouble(const std::string& text) {
  double value = 0.0;
  const char* first = text.data();
  const char* last = text.data() + text.size();
  if (first != last && *first == '+') ++first;
  const auto [ptr, ec] = std::from_chars(first, last, value);
  if (ec != std::errc() || ptr != last || !std::isfinite(value)) return std::nullopt;
  return value;
}

std::string describeRange(double lo, double hi) {
  std::ostringstream out;
  out << "[" << lo << ", " << hi << "]";
  return out.str();
}

}  // namespace

UriQuery::UriQuery(const std::string& uri, const std::string& scene) {
  const std::string prefix = "sim:" + scene;
  if (uri.rfind(prefix, 0) != 0 || (uri.size() > prefix.size() && uri[prefix.size()] != '?')) {
    throw Error(ErrorKind::kUnsupported, uri, "not a '" + prefix + "' URI (expected " + prefix + "?key=value&...)");
  }
  if (uri.size() <= prefix.size() + 1) return;  // "sim:street" or "sim:street?"
  for (const std::string& pair : split(uri.substr(prefix.size() + 1), '&')) {
    if (pair.empty()) continue;  // tolerate "a=1&&b=2" and a trailing '&'
    const std::size_t eq = pair.find('=');
    if (eq == std::string::npos) invalid(pair, "expected key=value");
    const std::string key = pair.substr(0, eq);
    const std::string value = pair.substr(eq + 1);
    if (key.empty()) invalid(uri, "empty parameter name in '" + pair + "'");
    if (value.empty()) invalid(key, "empty value");
    if (!values_.emplace(key, value).second) invalid(key, "given more than once");
  }
}

std::optional<std::string> UriQuery::take(const std::string& key) {
  consumed_.insert(key);
  const auto it = values_.find(key);
  if (it == values_.end()) return std::nullopt;
  return it->second;
}

std::optional<double> UriQuery::number(const std::string& key, double lo, double hi) {
  const auto text = take(key);
  if (!text) return std::nullopt;
  const auto value = parseDouble(*text);
  if (!value) invalid(key, "expected a number, got '" + *text + "'");
  if (*value < lo || *value > hi) invalid(key, "must be in " + describeRange(lo, hi) + ", got " + *text);
  return value;
}

std::optional<std::int64_t> UriQuery::integer(const std::string& key, std::int64_t lo, std::int64_t hi) {
  const auto text = take(key);
  if (!text) return std::nullopt;
  std::int64_t value = 0;
  const auto [ptr, ec] = std::from_chars(text->data(), text->data() + text->size(), value);
  if (ec != std::errc() || ptr != text->data() + text->size()) {
    invalid(key, "expected an integer, got '" + *text + "'");
  }
  if (value < lo || value > hi) {
    invalid(key, "must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "], got " + *text);
  }
  return value;
}

std::optional<std::uint64_t> UriQuery::unsignedInteger(const std::string& key) {
  const auto text = take(key);
  if (!text) return std::nullopt;
  std::uint64_t value = 0;
  const auto [ptr, ec] = std::from_chars(text->data(), text->data() + text->size(), value);
  if (ec != std::errc() || ptr != text->data() + text->size()) {
    invalid(key, "expected a non-negative integer, got '" + *text + "'");
  }
  return value;
}

std::optional<bool> UriQuery::boolean(const std::string& key) {
  const auto text = take(key);
  if (!text) return std::nullopt;
  if (*text == "1" || *text == "true" || *text == "yes" || *text == "on") return true;
  if (*text == "0" || *text == "false" || *text == "no" || *text == "off") return false;
  invalid(key, "expected 1|0|true|false, got '" + *text + "'");
}

std::optional<std::string> UriQuery::choice(const std::string& key, const std::set<std::string>& choices) {
  const auto text = take(key);
  if (!text) return std::nullopt;
  if (choices.count(*text)) return text;
  std::string list;
  for (const auto& c : choices) list += (list.empty() ? "" : "|") + c;
  invalid(key, "expected one of " + list + ", got '" + *text + "'");
}

std::optional<GeoPoint> UriQuery::geoPoint(const std::string& key) {
  const auto text = take(key);
  if (!text) return std::nullopt;
  const auto parts = split(*text, ',');
  if (parts.size() != 3) invalid(key, "expected lat,lon,alt (degrees, degrees, metres), got '" + *text + "'");
  const auto lat = parseDouble(parts[0]), lon = parseDouble(parts[1]), alt = parseDouble(parts[2]);
  if (!lat || !lon || !alt) invalid(key, "expected three numbers lat,lon,alt, got '" + *text + "'");
  const GeoPoint point{*lat, *lon, *alt};
  if (!point.isValid()) invalid(key, "latitude must be in [-90, 90] and longitude in [-180, 180], got '" + *text + "'");
  return point;
}

void UriQuery::rejectUnknown(const std::string& valid_keys) const {
  for (const auto& [key, value] : values_) {
    if (!consumed_.count(key)) invalid(key, "unknown parameter (valid: " + valid_keys + ")");
  }
}

}  // namespace semmap::sim

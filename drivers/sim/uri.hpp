#pragma once
// Query parameters of synthetic-scene URIs: `sim:<scene>[?key=value&key=value...]`.
//
// Typed getters validate and range-check one key each and throw Error(kInvalidArgument) whose
// `where` is the key, so a user sees "speed_mps: expected a number, got '1O'". Every key must
// be consumed: rejectUnknown() names the first key nobody asked for (typos do not pass silently).
#include <cstdint>
#include <map>
#include <optional>
#include <set>
#include <string>

#include "pipeline/geo.hpp"

namespace semmap::sim {

class UriQuery {
 public:
  /// Parses `uri`, which must start with `sim:<scene>` followed by nothing or `?query`.
  /// Throws Error(kUnsupported) if it names another scene, Error(kInvalidArgument) on an empty
  /// key, a pair without '=', an empty value or a repeated key.
  UriQuery(const std::string& uri, const std::string& scene);

  /// A finite number in [lo, hi]; std::nullopt when the key is absent.
  std::optional<double> number(const std::string& key, double lo, double hi);
  /// A decimal integer in [lo, hi].
  std::optional<std::int64_t> integer(const std::string& key, std::int64_t lo, std::int64_t hi);
  /// A decimal unsigned 64-bit integer (seeds).
  std::optional<std::uint64_t> unsignedInteger(const std::string& key);
  /// `1|0|true|false|yes|no|on|off`.
  std::optional<bool> boolean(const std::string& key);
  /// One of `choices`.
  std::optional<std::string> choice(const std::string& key, const std::set<std::string>& choices);
  /// `lat,lon,alt` in degrees and metres.
  std::optional<GeoPoint> geoPoint(const std::string& key);

  /// Throws Error(kInvalidArgument) naming the first key that no getter consumed, listing `valid`.
  void rejectUnknown(const std::string& valid_keys) const;

 private:
  std::optional<std::string> take(const std::string& key);
  std::map<std::string, std::string> values_;
  std::set<std::string> consumed_;
};

}  // namespace semmap::sim

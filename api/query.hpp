#pragma once
// Strict reading of URL query parameters: every number finite and in range, every parameter
// given at most once, no unknown parameters (a typo such as `max_dist=` must not silently
// fall back to a default), and positions given either in ENU (x, y[, z]) or in WGS84
// (lat, lon[, alt]) but never both. Violations throw semmap::Error(kInvalidArgument) whose
// `where` is the parameter name, so the client learns exactly what to fix.
#include <Eigen/Geometry>
#include <functional>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "pipeline/class_set.hpp"
#include "pipeline/geo.hpp"

namespace semmap::api {

/// Inclusive numeric bounds for a parameter.
struct NumberRange {
  double min = -1e300;
  double max = 1e300;
};

/// Parses a whole string as a finite decimal number (no "nan", "inf", hex, spaces or trailing
/// characters). Returns std::nullopt when it is not one.
std::optional<double> parseFiniteNumber(const std::string& text);

class QueryReader {
 public:
  /// `params` as cpp-httplib decodes them (name → value, names may repeat).
  explicit QueryReader(const std::multimap<std::string, std::string>& params);

  bool has(const std::string& name) const;

  std::optional<std::string> text(const std::string& name);
  std::string requiredText(const std::string& name);
  std::optional<double> number(const std::string& name, NumberRange range = {});
  double requiredNumber(const std::string& name, NumberRange range = {});
  std::optional<long long> integer(const std::string& name, long long min, long long max);
  /// Comma-separated finite numbers, between min_count and max_count of them.
  std::optional<std::vector<double>> numberList(const std::string& name, std::size_t min_count,
                                                std::size_t max_count);
  /// A class name known to `classes` (any node); an unknown one lists the valid names.
  std::optional<ClassId> classId(const std::string& name, const ClassSet& classes);
  /// One of `allowed` (e.g. format=png|pgm|json); anything else lists the allowed values.
  std::optional<std::string> choice(const std::string& name, const std::vector<std::string>& allowed);

  /// Throws for the first parameter that no read above asked for, listing the ones that were
  /// asked for (the endpoint's vocabulary). Call after reading every parameter.
  void rejectUnread() const;

 private:
  const std::multimap<std::string, std::string>& params_;
  std::set<std::string> read_;
  const std::string* single(const std::string& name);
};

/// Converts a WGS84 point into the map's ENU frame.
using GeoToEnu = std::function<Eigen::Vector3d(const GeoPoint&)>;

/// Reads a position from x, y[, z] (ENU metres) or lat, lon[, alt] (degrees, metres).
/// Omitted z / alt default to 0 / the map origin's height. Exactly one form must be given;
/// `required` false returns std::nullopt when neither is present.
std::optional<Eigen::Vector3d> readPosition(QueryReader& query, const GeoToEnu& to_enu,
                                            bool required = true);

struct BoxLimits {
  double max_extent_m = 2000.0;        // longest allowed edge of a query box in x or y
  double default_z_min_m = -1000.0;    // used when the box gives no heights: "everything"
  double default_z_max_m = 1000.0;
};

/// Reads `bbox=xmin,ymin,xmax,ymax[,zmin,zmax]` (ENU metres) or
/// `bbox_wgs84=lon_min,lat_min,lon_max,lat_max` (degrees, GeoJSON order; converted to the
/// ENU box that holds its four corners). Exactly one must be given.
Eigen::AlignedBox3d readBox(QueryReader& query, const GeoToEnu& to_enu, const BoxLimits& limits = {});

}  // namespace semmap::api

#pragma once
// Geodetic types shared by drivers (GPS/INS), the map (georeferencing) and the API (WGS84 I/O).
// The conversion to and from local ENU is pipeline/enu_frame.hpp.
#include <cmath>

namespace semmap {

/// A WGS84 position. Degrees and metres (ellipsoidal height).
struct GeoPoint {
  double lat_deg = 0.0;
  double lon_deg = 0.0;
  double alt_m = 0.0;

  bool isValid() const {
    return std::isfinite(lat_deg) && std::isfinite(lon_deg) && std::isfinite(alt_m) &&
           lat_deg >= -90.0 && lat_deg <= 90.0 && lon_deg >= -180.0 && lon_deg <= 180.0;
  }
};

}  // namespace semmap

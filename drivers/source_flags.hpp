#pragma once
// The command-line flags that map onto OpenOptions, declared once for every command that opens a
// source (inspect, render, record, train, ingest, calibrate, ...).
//
// Templated on the flag parser (server/cli.hpp's ArgParser in practice) so that drivers/ does not
// depend on server/: the parser needs `option(name, value_name, help)`, `maybe(name)` and
// `getDoubles(name, min, max)`.
#include <algorithm>
#include <string>

#include "drivers/source.hpp"
#include "pipeline/error.hpp"

namespace semmap {

template <class Parser>
Parser& addSourceFlags(Parser& parser) {
  parser.option("--calib", "DIR", "directory holding the calibration files (default: where the format keeps them)")
      .option("--extrinsic", "FILE", "semmap calibration file overriding the source's T_camera_lidar (and camera)")
      .option("--origin", "LAT,LON,ALT", "ENU origin of GPS/INS poses [deg, deg, m] (default: the first fix)")
      .option("--oxts", "DIR", "OXTS folder georeferencing an odometry / SemanticKITTI sequence")
      .option("--sequences", "NN[,NN...]", "of a SemanticKITTI / odometry root: open only these sequences (default: all)");
  return parser;
}

template <class Parser>
OpenOptions sourceOptionsFromFlags(const Parser& parser) {
  OpenOptions options;
  options.calib_dir = parser.maybe("--calib");
  options.extrinsic_file = parser.maybe("--extrinsic");
  options.oxts_dir = parser.maybe("--oxts");
  if (const auto list = parser.maybe("--sequences")) {
    std::size_t start = 0;
    while (start <= list->size()) {
      const std::size_t comma = std::min(list->find(',', start), list->size());
      const std::string name = list->substr(start, comma - start);
      if (name.empty() || name.find_first_of("/\\") != std::string::npos)
        throw Error(ErrorKind::kInvalidArgument, "--sequences", "expected sequence names separated by commas, e.g. 00,05");
      options.sequences.push_back(name);
      start = comma + 1;
    }
  }
  if (parser.maybe("--origin")) {
    const auto v = parser.getDoubles("--origin", 3, 3);
    const GeoPoint origin{v[0], v[1], v[2]};
    if (!origin.isValid())
      throw Error(ErrorKind::kInvalidArgument, "--origin", "latitude must be in [-90, 90] and longitude in [-180, 180]");
    options.origin = origin;
  }
  return options;
}

}  // namespace semmap

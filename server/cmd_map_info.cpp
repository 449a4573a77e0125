// `semmap map-info DB [--json] [--check]`: what a semantic map holds.
#include <iomanip>
#include <iostream>
#include <string>

#include "api/endpoints.hpp"
#include "mapstore/semantic_map.hpp"
#include "server/cli.hpp"

namespace semmap {
namespace {

int runMapInfo(const std::vector<std::string>& argv) {
  cli::ArgParser args("map-info", "Show a semantic map's origin, size, classes and runs.");
  args.positional("DB", "map file")
      .flag("--json", "print the HTTP API's JSON document")
      .flag("--check", "also run SQLite's integrity check (exit 1 when it fails)");
  if (!args.parse(argv)) return 0;
  const auto map = cli::openExistingMap(args.get("DB"));
  const MapInfo info = map->info();
  const std::string integrity = args.has("--check") ? map->integrityCheck() : "";
  if (args.has("--json")) {
    // The API's GET /v1/map document, by the API's own code.
    std::cout << api::Endpoints(*map, nullptr).mapInfo({}).body << "\n";
  } else {
    std::cout << std::setprecision(10) << "origin       " << info.origin.lat_deg << ", " << info.origin.lon_deg << ", "
              << info.origin.alt_m << " (lat, lon, alt; ENU world frame)\n"
              << std::setprecision(6) << "resolution   " << info.resolution_m << " m, tiles " << info.tile_size_m
              << " m\nschema       " << info.schema_version << "\nmodel        "
              << (info.model_id.empty() ? "-" : info.model_id) << "\nvoxels       " << info.voxels << " in " << info.tiles
              << " tiles\nframes       " << info.frames << "\n";
    if (!info.bounds_enu.isEmpty())
      std::cout << std::fixed << std::setprecision(2) << "bounds ENU   [" << info.bounds_enu.min().transpose() << "] .. ["
                << info.bounds_enu.max().transpose() << "] m\n";
    std::cout << "classes:\n";
    for (const auto& [name, n] : info.class_voxel_counts)
      if (n > 0) std::cout << "  " << std::setw(14) << std::left << name << std::right << " " << n << "\n";
    if (!info.warnings.empty()) {
      std::cout << "repaired:\n";
      for (const auto& w : info.warnings) std::cout << "  " << w << "\n";
    }
    std::cout << "runs:\n";
    for (const auto& r : info.runs)
      std::cout << "  #" << r.id << "  " << r.frames << " frames  " << r.started_utc << "  model " << r.model << "  source "
                << r.source << "\n";
  }
  if (!integrity.empty()) {
    std::cerr << "integrity_check: " << integrity << "\n";
    if (integrity != "ok") return 1;
  }
  return 0;
}

const cli::Registrar kRegister{{"map-info", "Show what a semantic map holds", runMapInfo}};

}  // namespace
}  // namespace semmap

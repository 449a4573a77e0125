// `semmap query DB nearest|describe|box|radius ...`: ask a semantic map. --json prints the HTTP
// API's document: nearest, describe and box are answered by the API's own endpoint code
// (api::Endpoints on the opened map), so the CLI and the server print the same bytes; radius
// (no endpoint) prints {"voxels":[...],"count"} with the API's voxel encoding.
#include <cmath>
#include <cstdio>
#include <iomanip>
#include <iostream>
#include <string>

#include "api/endpoints.hpp"
#include "api/json_codec.hpp"
#include "mapstore/semantic_map.hpp"
#include "pipeline/error.hpp"
#include "server/cli.hpp"

namespace semmap {
namespace {

/// A number as a query parameter value that reads back as exactly the same double.
std::string exact(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

/// The API endpoint's answer to `params` on this map, as the server would send it.
std::string apiDocument(const SemanticMap& map, api::Reply (api::Endpoints::*endpoint)(const api::Params&) const,
                        const api::Params& params) {
  const api::Endpoints endpoints(map, nullptr);
  return (endpoints.*endpoint)(params).body;
}

std::string defaultMinPatch() {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", kDefaultMinPatchM2);
  return buf;
}


ClassId classByName(const SemanticMap& map, const std::string& name) {
  const auto c = map.classes().find(name);
  if (!c) throw cli::UsageError("--class: unknown class '" + name + "' (valid: " + map.classes().namesList() + ")");
  return *c;
}

/// The query position in map ENU from --at x,y[,z] or --wgs84 lat,lon[,alt]; z / alt default
/// to the map origin's height (ENU z = 0).
Eigen::Vector3d queryPoint(const cli::ArgParser& args, const SemanticMap& map) {
  const bool at = args.maybe("--at").has_value(), wgs = args.maybe("--wgs84").has_value();
  if (at == wgs) throw cli::UsageError("give exactly one of --at x,y[,z] or --wgs84 lat,lon[,alt]");
  if (at) {
    const auto v = args.getDoubles("--at", 2, 3);
    return {v[0], v[1], v.size() > 2 ? v[2] : 0.0};
  }
  const auto v = args.getDoubles("--wgs84", 2, 3);
  const GeoPoint g{v[0], v[1], v.size() > 2 ? v[2] : map.info().origin.alt_m};
  if (!g.isValid()) throw cli::UsageError("--wgs84: latitude must be in [-90, 90], longitude in [-180, 180]");
  return map.toEnu(g);
}

void printHits(const std::vector<VoxelHit>& hits, const SemanticMap& map) {
  if (hits.empty()) std::cout << "no voxel found\n";
  std::cout << std::fixed;
  for (const auto& h : hits)
    std::cout << std::setw(14) << map.classes().info(h.cls).name << "  enu " << std::setprecision(2) << h.enu.x() << ", "
              << h.enu.y() << ", " << h.enu.z() << "  wgs84 " << std::setprecision(7) << h.wgs84.lat_deg << ", "
              << h.wgs84.lon_deg << ", " << std::setprecision(2) << h.wgs84.alt_m << "  dist " << h.distance_m
              << " m  conf " << std::setprecision(3) << h.confidence << "  obs " << h.observations << "\n";
}

int runQuery(const std::vector<std::string>& argv) {
  cli::ArgParser args("query", "Ask a semantic map: nearest voxels of a class, a place's description, a box, a radius.");
  args.positional("DB", "map file")
      .positional("KIND", "nearest | describe | box | radius")
      .option("--class", "C", "class name (a leaf or an inner node such as wall)")
      .option("--at", "X,Y[,Z]", "query point in map ENU [m] (z default 0)")
      .option("--wgs84", "LAT,LON[,ALT]", "query point in WGS84 [deg, deg, m] (alt default: the map origin's)")
      .option("--k", "K", "nearest: how many voxels", "1")
      .option("--max-distance-m", "D", "nearest: search radius [m]", "50")
      .option("--min-confidence", "P", "nearest / box: minimum fused confidence", "0")
      .option("--min-patch", "M2", "nearest: only voxels whose connected patch of the class covers at least this area [m², ≤ 100] (0 = any voxel; planners: 1)",
              defaultMinPatch())
      .option("--radius-m", "R", "describe / radius: radius of the place [m]", "5")
      .option("--min-fraction", "F", "describe: name classes covering at least this fraction", "0.1")
      .option("--min", "X,Y,Z", "box: south-west-bottom corner in ENU [m]")
      .option("--max", "X,Y,Z", "box: north-east-top corner in ENU [m]")
      .option("--limit", "N", "box / radius: at most N voxels", "1000")
      .option("--offset", "N", "box / radius: skip the first N voxels (paging)", "0")
      .flag("--json", "print the HTTP API's JSON document");
  args.epilog(
      "examples:\n  semmap query map.db nearest --class pavement --at 12.5,-3 --k 3\n"
      "  semmap query map.db describe --wgs84 51.7521,-1.2578 --radius-m 5 --json\n"
      "  semmap query map.db radius --at 12.5,-3,0 --radius-m 2 --class vehicle");
  if (!args.parse(argv)) return 0;
  const auto map = cli::openExistingMap(args.get("DB"));
  const std::string kind = args.get("KIND");
  const bool json = args.has("--json");
  if (kind == "nearest") {
    if (!args.maybe("--class")) throw cli::UsageError("nearest needs --class");
    NearestQuery q;
    q.at_enu = queryPoint(args, *map);
    q.cls = classByName(*map, args.get("--class"));
    q.k = static_cast<int>(args.getInt("--k"));
    q.max_distance_m = args.getDouble("--max-distance-m");
    q.min_confidence = args.getDouble("--min-confidence");
    q.min_patch_m2 = args.getDouble("--min-patch");
    if (json) {
      std::cout << apiDocument(*map, &api::Endpoints::nearest,
                               {{"class", args.get("--class")},
                                {"x", exact(q.at_enu.x())},
                                {"y", exact(q.at_enu.y())},
                                {"z", exact(q.at_enu.z())},
                                {"k", std::to_string(q.k)},
                                {"max_distance_m", exact(q.max_distance_m)},
                                {"min_confidence", exact(q.min_confidence)},
                                {"min_patch_m2", exact(q.min_patch_m2)}})
                << "\n";
      return 0;
    }
    printHits(map->nearest(q), *map);
    return 0;
  }
  if (kind == "describe") {
    DescribeOptions o;
    o.min_fraction = args.getDouble("--min-fraction");
    const Eigen::Vector3d at = queryPoint(args, *map);
    if (json) {
      std::cout << apiDocument(*map, &api::Endpoints::describe,
                               {{"x", exact(at.x())},
                                {"y", exact(at.y())},
                                {"z", exact(at.z())},
                                {"radius_m", exact(args.getDouble("--radius-m"))},
                                {"min_fraction", exact(o.min_fraction)}})
                << "\n";
    } else {
      const auto d = map->describe(at, args.getDouble("--radius-m"), o);
      std::cout << (d.text.empty() ? "(nothing mapped here)" : d.text) << "\n";
      for (const auto& [c, f] : d.fractions)
        std::cout << "  " << std::setw(14) << map->classes().info(c).name << " " << std::fixed << std::setprecision(3) << f << "\n";
      std::cout << "  (" << d.voxels << " voxels)\n";
    }
    return 0;
  }
  if (kind == "box" || kind == "radius") {
    BoxQuery q;
    if (kind == "box") {
      if (!args.maybe("--min") || !args.maybe("--max")) throw cli::UsageError("box needs --min and --max");
      const auto a = args.getDoubles("--min", 3, 3), b = args.getDoubles("--max", 3, 3);
      q.box_enu = Eigen::AlignedBox3d(Eigen::Vector3d(a[0], a[1], a[2]), Eigen::Vector3d(b[0], b[1], b[2]));
    } else {
      q.centre_enu = queryPoint(args, *map);
      q.radius_m = args.getDouble("--radius-m");
    }
    if (args.maybe("--class")) q.cls = classByName(*map, args.get("--class"));
    q.min_confidence = args.getDouble("--min-confidence");
    q.limit = static_cast<std::size_t>(std::max(1LL, args.getInt("--limit")));
    q.offset = static_cast<std::size_t>(std::max(0LL, args.getInt("--offset")));
    if (json && kind == "box") {
      const Eigen::Vector3d a = q.box_enu.min(), b = q.box_enu.max();
      api::Params params{{"bbox", exact(a.x()) + "," + exact(a.y()) + "," + exact(b.x()) + "," + exact(b.y()) + "," +
                                      exact(a.z()) + "," + exact(b.z())},
                         {"min_confidence", exact(q.min_confidence)},
                         {"limit", std::to_string(q.limit)},
                         {"offset", std::to_string(q.offset)}};
      if (q.cls) params.emplace("class", args.get("--class"));
      std::cout << apiDocument(*map, &api::Endpoints::voxels, params) << "\n";
      return 0;
    }
    const auto hits = map->box(q);
    if (json) {
      nlohmann::json voxels = nlohmann::json::array();
      for (const VoxelHit& h : hits) voxels.push_back(api::hitJson(h, map->classes()));
      std::cout << api::dump({{"voxels", voxels}, {"count", hits.size()}}) << "\n";
    } else {
      printHits(hits, *map);
    }
    return 0;
  }
  throw cli::UsageError("KIND must be nearest, describe, box or radius, not '" + kind + "'");
}

const cli::Registrar kRegister{{"query", "Ask a semantic map (nearest class, describe a place, box, radius)", runQuery}};

}  // namespace
}  // namespace semmap

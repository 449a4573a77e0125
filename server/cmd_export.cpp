// `semmap export DB --format ply|pcd|ot|color-ot|geojson|costmap --out FILE [--bbox ...]`.
#include <iostream>
#include <sstream>
#include <string>

#include "mapstore/export.hpp"
#include "mapstore/semantic_map.hpp"
#include "pipeline/error.hpp"
#include "server/cli.hpp"

namespace semmap {
namespace {

/// --bbox x0,y0,x1,y1 (all heights) or x0,y0,z0,x1,y1,z1, ENU metres.
Eigen::AlignedBox3d bboxFrom(const cli::ArgParser& args) {
  if (!args.maybe("--bbox")) return {};
  const auto v = args.getDoubles("--bbox", 4, 6);
  if (v.size() == 5) throw cli::UsageError("--bbox: give x0,y0,x1,y1 or x0,y0,z0,x1,y1,z1");
  const Eigen::AlignedBox3d b = v.size() == 4 ? Eigen::AlignedBox3d(Eigen::Vector3d(v[0], v[1], -1e6), Eigen::Vector3d(v[2], v[3], 1e6))
                                              : Eigen::AlignedBox3d(Eigen::Vector3d(v[0], v[1], v[2]), Eigen::Vector3d(v[3], v[4], v[5]));
  if (b.isEmpty()) throw cli::UsageError("--bbox: each minimum must be below its maximum");
  return b;
}

/// --cost tarmac=0,pavement=20,wall=254 → class costs.
std::vector<std::pair<ClassId, std::uint8_t>> costsFrom(const std::string& text, const ClassSet& classes) {
  std::vector<std::pair<ClassId, std::uint8_t>> out;
  std::stringstream in(text);
  std::string item;
  while (std::getline(in, item, ',')) {
    const auto eq = item.find('=');
    const auto cls = eq == std::string::npos ? std::nullopt : classes.find(item.substr(0, eq));
    if (!cls) throw cli::UsageError("--cost: expected class=cost pairs with classes from " + classes.namesList() + ", got '" + item + "'");
    int cost = -1;
    try {
      cost = std::stoi(item.substr(eq + 1));
    } catch (const std::exception&) {
    }
    if (cost < 0 || cost > 254) throw cli::UsageError("--cost: cost of '" + item.substr(0, eq) + "' must be 0..254");
    out.emplace_back(*cls, static_cast<std::uint8_t>(cost));
  }
  return out;
}

int runExport(const std::vector<std::string>& argv) {
  cli::ArgParser args("export", "Write a semantic map as PLY / PCD clouds, OctoMap .ot, GeoJSON or a ROS costmap.");
  args.positional("DB", "map file")
      .option("--format", "F", "ply | pcd | ot | color-ot | geojson | costmap")
      .option("--out", "FILE", "output file (costmap: FILE.pgm + FILE.yaml)")
      .option("--bbox", "X0,Y0[,Z0],X1,Y1[,Z1]", "only this ENU box [m]")
      .flag("--ascii", "ply / pcd: ASCII instead of binary")
      .option("--min-confidence", "P", "leave out voxels less confident than this", "0")
      .option("--cell-m", "C", "geojson: grid cell for merging voxels into regions [m]", "0.5")
      .option("--resolution-m", "R", "costmap: cell size [m]", "0.5")
      .option("--cost", "CLASS=C,...", "costmap: per-class cost 0..254 (most specific class wins)",
              "tarmac=0,pavement=20,grass=60,dirt_path=40,wall=254,misc=254")
      .option("--unlisted-cost", "C", "costmap: cost of labelled voxels of classes --cost does not cover", "254")
      .option("--z-range", "ZMIN,ZMAX", "costmap: only voxels with centre height in this range [m, ENU]");
  args.epilog("example: semmap export map.db --format costmap --out street --bbox 0,-20,100,20");
  if (!args.parse(argv)) return 0;
  const auto map = cli::openExistingMap(args.get("DB"));
  const ExportFormat format = parseExportFormat(args.get("--format"), "--format");
  ExportOptions e;
  e.bbox_enu = bboxFrom(args);
  e.binary = !args.has("--ascii");
  e.min_confidence = args.getDouble("--min-confidence");
  e.geojson_cell_m = args.getDouble("--cell-m");
  e.costmap.resolution_m = args.getDouble("--resolution-m");
  e.costmap.class_costs = costsFrom(args.get("--cost"), map->classes());
  const long long unlisted = args.getInt("--unlisted-cost");
  if (unlisted < 0 || unlisted > 254) throw cli::UsageError("--unlisted-cost must be 0..254");
  e.costmap.unlisted_cost = static_cast<std::uint8_t>(unlisted);
  if (args.maybe("--z-range")) {
    const auto z = args.getDoubles("--z-range", 2, 2);
    e.costmap.z_range_m = std::make_pair(z[0], z[1]);
  }
  if (!e.bbox_enu.isEmpty() && format == ExportFormat::kCostmap)
    e.costmap.box_enu = Eigen::AlignedBox2d(e.bbox_enu.min().head<2>(), e.bbox_enu.max().head<2>());
  const ExportResult r = exportMap(*map, format, args.get("--out"), e);
  std::cerr << "export: " << r.voxels << (format == ExportFormat::kCostmap ? " cells" : format == ExportFormat::kGeoJson ? " class features" : " voxels");
  if (!r.offset_enu.isZero()) std::cerr << ", coordinates relative to ENU " << r.offset_enu.transpose();
  std::cerr << " ->";
  for (const auto& f : r.files) std::cerr << " " << f;
  std::cerr << "\n";
  return 0;
}

const cli::Registrar kRegister{{"export", "Export a semantic map (PLY, PCD, .ot, GeoJSON, ROS costmap)", runExport}};

}  // namespace
}  // namespace semmap

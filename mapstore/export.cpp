#include "mapstore/export.hpp"

#include <octomap/ColorOcTree.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <map>
#include <sstream>

#include "mapstore/regions.hpp"
#include "mapstore/semantic_octree.hpp"
#include "pipeline/error.hpp"

namespace semmap {
namespace {

struct Record {
  Eigen::Vector3f xyz;  // ENU minus offset
  Rgb rgb;
  std::uint8_t cls;
  float confidence;
  std::uint16_t observations;
  ClassBelief belief;
  float occupancy;
};

struct Collected {
  std::vector<Record> records;
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();
};

Collected collect(const SemanticMap& map, const ExportOptions& o) {
  std::vector<MapVoxel> voxels;
  map.forEachVoxel(o.bbox_enu, [&](const MapVoxel& v) {
    if (fusedConfidence(v.belief, map.classes(), specificClass(v.belief, map.classes())) >= o.min_confidence)
      voxels.push_back(v);
  });
  Collected c;
  Eigen::AlignedBox3d extent;
  for (const auto& v : voxels) extent.extend(v.enu);
  if (!extent.isEmpty() &&
      (extent.min().cwiseAbs().maxCoeff() > 4096.0 || extent.max().cwiseAbs().maxCoeff() > 4096.0))
    c.offset = extent.min().array().floor().matrix();
  const ClassSet& cs = map.classes();
  c.records.reserve(voxels.size());
  for (const auto& v : voxels) {
    const ClassId cls = specificClass(v.belief, cs);
    c.records.push_back({(v.enu - c.offset).cast<float>(), cs.info(cls).color, cls.value,
                         static_cast<float>(fusedConfidence(v.belief, cs, cls)), v.belief.observations, v.belief,
                         v.occupancy});
  }
  return c;
}

std::ofstream openOut(const std::string& path) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) throw Error(ErrorKind::kIo, path, "cannot open for writing");
  return out;
}

void finish(std::ofstream& out, const std::string& path) {
  out.flush();
  if (!out) throw Error(ErrorKind::kIo, path, "write failed (disk full?)");
}

template <typename T>
void put(std::ostream& out, T v) {
  out.write(reinterpret_cast<const char*>(&v), sizeof(T));
}

std::string originComment(const SemanticMap& map, const Eigen::Vector3d& offset) {
  const GeoPoint o = map.info().origin;
  std::ostringstream s;
  s << std::setprecision(12) << "semmap labelled voxels; ENU metres at origin lat " << o.lat_deg << " lon " << o.lon_deg
    << " alt " << o.alt_m << "; offset " << offset.x() << " " << offset.y() << " " << offset.z();
  return s.str();
}

std::size_t writePly(const SemanticMap& map, const Collected& c, const std::string& path, bool binary) {
  auto out = openOut(path);
  out << "ply\nformat " << (binary ? "binary_little_endian" : "ascii") << " 1.0\n"
      << "comment " << originComment(map, c.offset) << "\n"
      << "element vertex " << c.records.size() << "\n"
      << "property float x\nproperty float y\nproperty float z\n"
      << "property uchar red\nproperty uchar green\nproperty uchar blue\n"
      << "property uchar class_id\nproperty float confidence\nproperty ushort observations\n"
      << "end_header\n";
  for (const auto& r : c.records) {
    if (binary) {
      put(out, r.xyz.x());
      put(out, r.xyz.y());
      put(out, r.xyz.z());
      put(out, r.rgb.r);
      put(out, r.rgb.g);
      put(out, r.rgb.b);
      put(out, r.cls);
      put(out, r.confidence);
      put(out, r.observations);
    } else {
      out << std::setprecision(9) << r.xyz.x() << ' ' << r.xyz.y() << ' ' << r.xyz.z() << ' ' << int(r.rgb.r) << ' '
          << int(r.rgb.g) << ' ' << int(r.rgb.b) << ' ' << int(r.cls) << ' ' << std::setprecision(6) << r.confidence
          << ' ' << r.observations << '\n';
    }
  }
  finish(out, path);
  return c.records.size();
}

std::size_t writePcd(const SemanticMap& map, const Collected& c, const std::string& path, bool binary) {
  auto out = openOut(path);
  out << "# .PCD v0.7 - Point Cloud Data file format\n# " << originComment(map, c.offset) << "\n"
      << "VERSION 0.7\nFIELDS x y z rgb label confidence observations\nSIZE 4 4 4 4 4 4 4\n"
      << "TYPE F F F F U F U\nCOUNT 1 1 1 1 1 1 1\nWIDTH " << c.records.size() << "\nHEIGHT 1\n"
      << "VIEWPOINT 0 0 0 1 0 0 0\nPOINTS " << c.records.size() << "\nDATA " << (binary ? "binary" : "ascii") << "\n";
  for (const auto& r : c.records) {
    // PCL packs rgb as the bits of 0x00RRGGBB stored in a float field.
    const std::uint32_t packed = (std::uint32_t(r.rgb.r) << 16) | (std::uint32_t(r.rgb.g) << 8) | r.rgb.b;
    float rgb;
    std::memcpy(&rgb, &packed, 4);
    if (binary) {
      put(out, r.xyz.x());
      put(out, r.xyz.y());
      put(out, r.xyz.z());
      put(out, rgb);
      put(out, std::uint32_t(r.cls));
      put(out, r.confidence);
      put(out, std::uint32_t(r.observations));
    } else {
      out << std::setprecision(9) << r.xyz.x() << ' ' << r.xyz.y() << ' ' << r.xyz.z() << ' ' << std::setprecision(9)
          << rgb << ' ' << int(r.cls) << ' ' << std::setprecision(6) << r.confidence << ' ' << r.observations << '\n';
    }
  }
  finish(out, path);
  return c.records.size();
}

void checkOctreeExtent(const Collected& c, double resolution, const std::string& path) {
  const double half = 32767.0 * resolution;
  for (const auto& r : c.records)
    if (r.xyz.cwiseAbs().maxCoeff() >= half)
      throw Error(ErrorKind::kInvalidArgument, path,
                  "the map exceeds one octree's extent at this resolution; export a --bbox");
}

std::size_t writeSemanticOt(const SemanticMap& map, const Collected& c, const std::string& path) {
  const double res = map.info().resolution_m;
  checkOctreeExtent(c, res, path);
  SemanticOcTree tree(res);
  for (const auto& r : c.records) {
    SemanticOcTreeNode* n = tree.leafAt(tree.coordToKey(octomap::point3d(r.xyz.x(), r.xyz.y(), r.xyz.z())));
    n->setLogOdds(octomap::logodds(std::clamp(r.occupancy, 0.5001f, 0.9999f)));
    n->belief() = r.belief;
  }
  tree.updateInnerOccupancy();
  if (!tree.write(path)) throw Error(ErrorKind::kIo, path, "cannot write the octree");
  return c.records.size();
}

std::size_t writeColorOt(const SemanticMap& map, const Collected& c, const std::string& path) {
  const double res = map.info().resolution_m;
  checkOctreeExtent(c, res, path);
  octomap::ColorOcTree tree(res);
  for (const auto& r : c.records) {
    const octomap::OcTreeKey k = tree.coordToKey(octomap::point3d(r.xyz.x(), r.xyz.y(), r.xyz.z()));
    tree.updateNode(k, octomap::logodds(std::clamp(r.occupancy, 0.5001f, 0.9999f)), /*lazy_eval=*/true);
    tree.setNodeColor(k, r.rgb.r, r.rgb.g, r.rgb.b);
  }
  tree.updateInnerOccupancy();
  if (!tree.write(path)) throw Error(ErrorKind::kIo, path, "cannot write the octree");
  return c.records.size();
}

std::string hexColour(const Rgb& c) {
  std::ostringstream s;
  s << '#' << std::hex << std::setfill('0') << std::setw(2) << int(c.r) << std::setw(2) << int(c.g) << std::setw(2)
    << int(c.b);
  return s.str();
}

std::string jsonString(const std::string& s) {
  std::string out = "\"";
  for (char ch : s) {
    if (ch == '"' || ch == '\\') out += '\\';
    if (static_cast<unsigned char>(ch) < 0x20) continue;
    out += ch;
  }
  return out + "\"";
}

std::size_t writeGeoJson(const SemanticMap& map, const Collected& c, const std::string& path, double cell_m) {
  if (!(cell_m >= 0.01 && cell_m <= 1000)) throw Error(ErrorKind::kInvalidArgument, "geojson_cell_m", "must be in [0.01, 1000]");
  std::map<std::uint8_t, std::vector<Eigen::Vector2i>> cells;
  for (const auto& r : c.records) {
    const Eigen::Vector2d p = (r.xyz.head<2>().cast<double>() + c.offset.head<2>()) / cell_m;
    cells[r.cls].emplace_back(int(std::floor(p.x())), int(std::floor(p.y())));
  }
  auto out = openOut(path);
  out << "{\"type\":\"FeatureCollection\",\"features\":[";
  const ClassSet& cs = map.classes();
  std::size_t features = 0;
  out << std::setprecision(10);
  for (auto& [cls, list] : cells) {
    std::sort(list.begin(), list.end(), [](const auto& a, const auto& b) { return a.x() < b.x() || (a.x() == b.x() && a.y() < b.y()); });
    list.erase(std::unique(list.begin(), list.end()), list.end());
    const auto polygons = traceRegions(list);
    const ClassInfo& info = cs.info(ClassId(cls));
    out << (features++ ? "," : "") << "{\"type\":\"Feature\",\"properties\":{\"class\":" << jsonString(info.name)
        << ",\"display_name\":" << jsonString(info.display_name) << ",\"color\":\"" << hexColour(info.color)
        << "\",\"cells\":" << list.size() << ",\"cell_m\":" << cell_m
        << ",\"area_m2\":" << double(list.size()) * cell_m * cell_m << "},\"geometry\":{\"type\":\"MultiPolygon\",\"coordinates\":[";
    for (std::size_t p = 0; p < polygons.size(); ++p) {
      out << (p ? "," : "") << "[";
      for (std::size_t r = 0; r < polygons[p].rings.size(); ++r) {
        out << (r ? "," : "") << "[";
        const auto& ring = polygons[p].rings[r];
        for (std::size_t v = 0; v < ring.size(); ++v) {
          const GeoPoint g = map.toWgs84(Eigen::Vector3d(ring[v].x() * cell_m, ring[v].y() * cell_m, 0.0));
          out << (v ? "," : "") << "[" << g.lon_deg << "," << g.lat_deg << "]";
        }
        out << "]";
      }
      out << "]";
    }
    out << "]}}";
  }
  out << "]}\n";
  finish(out, path);
  return features;
}

std::size_t writeCostmap(const SemanticMap& map, const ExportOptions& o, const std::string& path,
                         std::vector<std::string>* files) {
  CostmapRequest req = o.costmap;
  if (req.box_enu.isEmpty()) {
    const MapInfo info = map.info();
    Eigen::AlignedBox3d b = info.bounds_enu;
    if (!o.bbox_enu.isEmpty()) b = b.intersection(o.bbox_enu);
    if (b.isEmpty()) throw Error(ErrorKind::kInvalidArgument, "bbox", "the map has no voxels in the export box");
    req.box_enu = Eigen::AlignedBox2d(b.min().head<2>(), b.max().head<2>());
  }
  const Costmap cm = map.costmap(req);
  const std::filesystem::path base(path);
  const std::string pgm = std::filesystem::path(base).replace_extension(".pgm").string();
  const std::string yaml = std::filesystem::path(base).replace_extension(".yaml").string();
  {
    auto out = openOut(pgm);
    out << "P5\n# semmap costmap, ENU; row 0 of the image is the north edge\n" << cm.width << " " << cm.height << "\n255\n";
    // map_server reads p = (255 - v) / 255 as occupancy: v = 255 - cost, unknown = 205 (as
    // map_saver writes it); a cost that would land on 205 is written as 204.
    for (int j = cm.height - 1; j >= 0; --j)
      for (int i = 0; i < cm.width; ++i) {
        const std::uint8_t cost = cm.cells[std::size_t(j) * std::size_t(cm.width) + std::size_t(i)];
        std::uint8_t v = cost == 255 ? 205 : static_cast<std::uint8_t>(255 - cost);
        if (cost != 255 && v == 205) v = 204;
        out.put(static_cast<char>(v));
      }
    finish(out, pgm);
  }
  {
    auto out = openOut(yaml);
    out << std::setprecision(12) << "image: " << std::filesystem::path(pgm).filename().string() << "\n"
        << "mode: trinary\nresolution: " << cm.resolution_m << "\norigin: [" << cm.origin_enu.x() << ", "
        << cm.origin_enu.y() << ", 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n";
    finish(out, yaml);
  }
  files->push_back(pgm);
  files->push_back(yaml);
  return cm.cells.size();
}

}  // namespace

ExportFormat parseExportFormat(const std::string& text, const std::string& where) {
  static const std::map<std::string, ExportFormat> kNames = {
      {"ply", ExportFormat::kPly},         {"pcd", ExportFormat::kPcd},         {"ot", ExportFormat::kSemanticOt},
      {"color-ot", ExportFormat::kColorOt}, {"geojson", ExportFormat::kGeoJson}, {"costmap", ExportFormat::kCostmap}};
  auto it = kNames.find(text);
  if (it == kNames.end())
    throw Error(ErrorKind::kInvalidArgument, where,
                "unknown export format '" + text + "' (expected ply, pcd, ot, color-ot, geojson or costmap)");
  return it->second;
}

ExportResult exportMap(const SemanticMap& map, ExportFormat format, const std::string& path,
                       const ExportOptions& options) {
  ExportResult result;
  if (format == ExportFormat::kCostmap) {
    result.voxels = writeCostmap(map, options, path, &result.files);
    return result;
  }
  const Collected c = collect(map, options);
  result.offset_enu = c.offset;
  switch (format) {
    case ExportFormat::kPly: result.voxels = writePly(map, c, path, options.binary); break;
    case ExportFormat::kPcd: result.voxels = writePcd(map, c, path, options.binary); break;
    case ExportFormat::kSemanticOt: result.voxels = writeSemanticOt(map, c, path); break;
    case ExportFormat::kColorOt: result.voxels = writeColorOt(map, c, path); break;
    case ExportFormat::kGeoJson: result.voxels = writeGeoJson(map, c, path, options.geojson_cell_m); break;
    case ExportFormat::kCostmap: break;
  }
  result.files.push_back(path);
  return result;
}

}  // namespace semmap

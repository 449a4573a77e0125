#pragma once
// Exports of a SemanticMap into files other tools open (written here, no PCL):
//   PLY  — labelled voxel centres (x y z, rgb class colour, class_id, confidence, observations);
//          binary little-endian or ASCII; CloudCompare, MeshLab, pcl_viewer.
//   PCD  — the same fields in PCL's v0.7 format (rgb packed as PCL expects), binary or ASCII.
//   .ot  — the map as one SemanticOcTree (readable by octomap::AbstractOcTree::read when
//          semmap's tree type is linked in), or as a stock octomap::ColorOcTree coloured by class
//          so that octovis shows it.
//   GeoJSON — RFC 7946 FeatureCollection, one MultiPolygon feature per class: the map's
//          labelled voxels projected onto a 2-D grid of `geojson_cell_m` cells, merged into
//          polygons, in WGS84 [lon, lat].
//   costmap — a ROS map_server map: <out>.pgm + <out>.yaml (see exportCostmap).
// Coordinates of PLY / PCD / .ot are ENU metres minus ExportResult::offset_enu, which is zero
// unless the exported box reaches beyond ±4 km (where float would lose millimetres), then the
// box's south-west-bottom corner rounded down to whole metres; files carry it in a comment.
#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "mapstore/semantic_map.hpp"

namespace semmap {

enum class ExportFormat { kPly, kPcd, kSemanticOt, kColorOt, kGeoJson, kCostmap };

/// Parses "ply", "pcd", "ot", "color-ot", "geojson", "costmap"; throws Error naming `where`.
ExportFormat parseExportFormat(const std::string& text, const std::string& where);

struct ExportOptions {
  Eigen::AlignedBox3d bbox_enu;  // empty: the whole map
  bool binary = true;            // PLY / PCD: binary (default) or ASCII
  double geojson_cell_m = 0.5;   // GeoJSON: grid cell edge for merging voxels into regions
  double min_confidence = 0.0;   // voxels below this confidence of their class are left out
  /// Costmap: the raster request (box_enu empty: the map's x/y bounds clipped by bbox_enu).
  CostmapRequest costmap;
};

struct ExportResult {
  std::size_t voxels = 0;      // voxels written (cells for a costmap, features for GeoJSON)
  Eigen::Vector3d offset_enu = Eigen::Vector3d::Zero();
  std::vector<std::string> files;  // every file written
};

/// Writes `path` (for kCostmap: path with .pgm and .yaml, the extension of `path` replaced).
/// An export box without voxels is not an error: a valid empty file is written.
/// Throws Error(kIo) when a file cannot be written, kInvalidArgument for a bad option or when
/// an .ot export would exceed the octree's extent (then export a bbox).
ExportResult exportMap(const SemanticMap& map, ExportFormat format, const std::string& path,
                       const ExportOptions& options = {});

}  // namespace semmap

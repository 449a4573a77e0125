#pragma once
// Encodings of a Costmap for GET /v1/costmap.
//
// ROS map_server reads a YAML file naming an image. We use its `raw` mode: each pixel is the
// OccupancyGrid value itself (0 free .. 100 lethal, 255 → -1 unknown), which costmap_2d's
// static layer scales back to 0..254. So image pixels are `round(cost * 100 / 254)` with 255
// for unknown, and rows are written north first (image convention) while Costmap keeps row 0
// at the south edge (ROS OccupancyGrid convention). The YAML's origin is the pose of the
// lower-left (south-west) pixel, as map_server expects.
#include <cstdint>
#include <string>

#include "mapstore/semantic_map.hpp"

namespace semmap::api {

/// The OccupancyGrid value (0..100, or 255 for unknown) that a cost (0..254, 255 unknown)
/// becomes in the image encodings.
std::uint8_t occupancyPixel(std::uint8_t cost);

/// Binary PGM (P5, maxval 255), north row first.
std::string encodeCostmapPgm(const Costmap& costmap);
/// 8-bit greyscale PNG with the same pixels as the PGM.
std::string encodeCostmapPng(const Costmap& costmap);
/// map_server YAML referring to `image_name`.
std::string encodeCostmapYaml(const Costmap& costmap, const std::string& image_name);

}  // namespace semmap::api

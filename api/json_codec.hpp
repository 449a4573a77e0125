#pragma once
// JSON forms of the map's answers. One function per type so that every endpoint spells a voxel,
// a class or a map summary the same way (the shapes are documented in api/openapi.yaml).
#include <nlohmann/json.hpp>

#include "api/frame_sink.hpp"
#include "api/json_writer.hpp"
#include "mapstore/semantic_map.hpp"
#include "pipeline/class_set.hpp"

namespace semmap::api {

/// "#rrggbb".
std::string hexColor(const Rgb& color);

/// {"classes":[{"id","name","display_name","color","parent","leaf","ground"}...],
///  "meta_classes":[{"name","display_name","members"}...]}
nlohmann::json classesJson(const ClassSet& classes);

/// The class name of `id`, or "unknown" when the set does not hold it.
std::string className(const ClassSet& classes, ClassId id);

/// {"class","enu":[x,y,z],"wgs84":[lat,lon,alt],"distance_m","confidence","observations"}
nlohmann::json hitJson(const VoxelHit& hit, const ClassSet& classes);
/// The same object written straight into `w` (GET /v1/nearest's hot path).
void writeHit(JsonWriter& w, const VoxelHit& hit, const ClassSet& classes);

/// GET /v1/map: origin, resolution, bounds, classes, counts, runs.
nlohmann::json mapInfoJson(const MapInfo& info, const ClassSet& classes);

/// {"description":"Pavement and Brick wall","classes":[{"class","display_name","fraction"}],"voxels"}
nlohmann::json describeJson(const PlaceDescription& place, const ClassSet& classes);

/// {"width","height","resolution_m","origin_enu":[x,y],"row_order":"south_to_north","cells":[...]}
nlohmann::json costmapJson(const Costmap& costmap);
/// The same document as dump(costmapJson(costmap)), written straight from the cells: ~4 bytes
/// a cell instead of a 16-byte JSON value each (a 16 M-cell raster: ~60 MB, not ~800 MB).
std::string costmapJsonText(const Costmap& costmap);

/// GET /v1/frames/{id}.
nlohmann::json frameStatusJson(const FrameStatus& status);

/// Serialises without ever throwing on invalid UTF-8 (replaced by U+FFFD).
std::string dump(const nlohmann::json& value);

}  // namespace semmap::api

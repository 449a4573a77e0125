#pragma once
// JSON encodings of map query results, shared by the CLI (`semmap query --json`,
// `semmap map-info --json`) and the HTTP API so that both speak exactly the same documents.
// Hand-written (no JSON library in mapstore/); numbers use the shortest exact decimal form.
//
//   nearest / box:  {"results":[{"class":"pavement","enu":[x,y,z],"wgs84":[lat,lon,alt],
//                    "distance_m":d,"confidence":c,"observations":n}, ...]}
//   describe:       {"text":"Pavement and Brick wall","voxels":n,
//                    "fractions":[{"class":"pavement","display_name":"Pavement","fraction":f},...]}
//   info:           {"origin":{"lat_deg","lon_deg","alt_m"},"resolution_m","tile_size_m","model_id",
//                    "schema_version","voxels","tiles","frames","bounds_enu":{"min":[..],"max":[..]}|null,
//                    "class_voxel_counts":{"tarmac":n,...},"runs":[{"id","source","model","started_utc","frames"}]}
#include <string>
#include <vector>

#include "mapstore/semantic_map.hpp"

namespace semmap {

std::string hitsToJson(const std::vector<VoxelHit>& hits, const ClassSet& classes);
std::string describeToJson(const PlaceDescription& d, const ClassSet& classes);
std::string infoToJson(const MapInfo& info);
/// A JSON string literal (quotes, escapes) of UTF-8 text.
std::string jsonQuote(const std::string& text);
/// The shortest decimal that reads back as exactly `v`; non-finite values become null.
std::string jsonNumber(double v);

}  // namespace semmap

#pragma once
// The dataset → taxonomy tables, in one place (docs/DESIGN.md "Classes", docs/datasets.md): every
// label a driver reads becomes a node of ClassSet::defaultSet() — a leaf, an inner node such as
// `wall` when the dataset labels coarsely, or kIgnored.
#include <cstdint>
#include <optional>
#include <string_view>

#include "pipeline/class_set.hpp"

namespace semmap {

/// SemanticKITTI semantic id (label & 0xFFFF) → our node:
/// 40 road, 44 parking, 60 lane-marking → tarmac; 48 sidewalk → pavement; 72 terrain → grass
/// (SemanticKITTI does not separate dirt; its terrain is mostly grass verges); 50 building,
/// 52 other-structure → wall (inner node: the material is unknown); 70 vegetation, 71 trunk →
/// foliage; 10 car, 13 bus, 15 motorcycle, 16 on-rails, 18 truck, 20 other-vehicle, 252 and
/// 256–259 (moving vehicles) → vehicle. Everything else (0 unlabeled, 1 outlier, 99 other-object,
/// people, bicycles, poles, signs, fences, other-ground, unknown ids) → kIgnored.
ClassId semanticKittiClass(std::uint32_t semantic_id);

/// True for the ids of SemanticKITTI's label list (0, 1, 10–20, 30–32, 40–52, 60, 70–72, 80, 81,
/// 99, 252–259). A label file holding any other semantic id is corrupt (or not SemanticKITTI).
bool isSemanticKittiId(std::uint32_t semantic_id);

/// CamVid (SegNet 11-class) id → our node: 1 Building → wall, 3 Road → tarmac, 4 Pavement →
/// pavement, 5 Tree → foliage, 8 Car → vehicle; 0 Sky, 2 Pole, 6 SignSymbol, 7 Fence,
/// 9 Pedestrian, 10 Bicyclist, 11 Unlabelled → kIgnored; std::nullopt outside 0..11.
std::optional<ClassId> camvidClass(int camvid_id);

/// CamVid palette colour (as in KITTI seq 15's label images) → our node: (128,64,128) road →
/// tarmac, (0,0,192) sidewalk → pavement, (128,0,0) building → wall, (128,128,0) vegetation →
/// foliage, (64,0,128) car → vehicle; (0,0,0) void, (64,64,128) fence, (192,192,128) pole,
/// (192,128,128) sign, (128,128,128) sky, (64,64,0) pedestrian, (0,128,192) bicyclist → kIgnored;
/// std::nullopt for any other colour.
std::optional<ClassId> camvidPaletteClass(const Rgb& color);

/// KITTI object type → our node: Car, Van, Truck → vehicle; every other type (Pedestrian,
/// Cyclist, Tram, Misc, Person_sitting, DontCare) → kIgnored.
ClassId kittiObjectClass(std::string_view type);

}  // namespace semmap

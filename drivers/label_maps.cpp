#include "drivers/label_maps.hpp"

#include <array>

namespace semmap {

namespace {

/// A node of the default taxonomy by name. The names below are the taxonomy's own, so a miss is
/// impossible unless the taxonomy changes — and then the tests of this file fail.
ClassId node(const char* name) { return ClassSet::defaultSet().find(name).value_or(kIgnored); }

}  // namespace

ClassId semanticKittiClass(std::uint32_t semantic_id) {
  static const ClassId tarmac = node("tarmac"), pavement = node("pavement"), grass = node("grass"), wall = node("wall"),
                       foliage = node("foliage"), vehicle = node("vehicle");
  switch (semantic_id) {
    case 40: case 44: case 60: return tarmac;
    case 48: return pavement;
    case 72: return grass;
    case 50: case 52: return wall;
    case 70: case 71: return foliage;
    case 10: case 13: case 15: case 16: case 18: case 20:
    case 252: case 256: case 257: case 258: case 259: return vehicle;
    default: return kIgnored;
  }
}

bool isSemanticKittiId(std::uint32_t semantic_id) {
  switch (semantic_id) {
    case 0: case 1: case 10: case 11: case 13: case 15: case 16: case 18: case 20: case 30: case 31: case 32:
    case 40: case 44: case 48: case 49: case 50: case 51: case 52: case 60: case 70: case 71: case 72: case 80:
    case 81: case 99: case 252: case 253: case 254: case 255: case 256: case 257: case 258: case 259: return true;
    default: return false;
  }
}

std::optional<ClassId> camvidClass(int camvid_id) {
  static const std::array<ClassId, 12> table = {
      kIgnored, node("wall"), kIgnored, node("tarmac"), node("pavement"), node("foliage"),
      kIgnored, kIgnored,     node("vehicle"), kIgnored, kIgnored, kIgnored};
  if (camvid_id < 0 || camvid_id >= static_cast<int>(table.size())) return std::nullopt;
  return table[static_cast<std::size_t>(camvid_id)];
}

std::optional<ClassId> camvidPaletteClass(const Rgb& c) {
  struct Entry {
    Rgb color;
    ClassId id;
  };
  static const std::array<Entry, 12> palette = {{
      {{128, 64, 128}, node("tarmac")},  {{0, 0, 192}, node("pavement")}, {{128, 0, 0}, node("wall")},
      {{128, 128, 0}, node("foliage")},  {{64, 0, 128}, node("vehicle")},  {{0, 0, 0}, kIgnored},
      {{64, 64, 128}, kIgnored},         {{192, 192, 128}, kIgnored},      {{192, 128, 128}, kIgnored},
      {{128, 128, 128}, kIgnored},       {{64, 64, 0}, kIgnored},          {{0, 128, 192}, kIgnored},
  }};
  for (const Entry& e : palette)
    if (e.color == c) return e.id;
  return std::nullopt;
}

ClassId kittiObjectClass(std::string_view type) {
  static const ClassId vehicle = node("vehicle");
  return type == "Car" || type == "Van" || type == "Truck" ? vehicle : kIgnored;
}

}  // namespace semmap

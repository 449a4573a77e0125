#pragma once
// The workspace taxonomy: the paper's Table 1 as a tree, with the meta classes of Sec. 7.5.
//
//   ground: tarmac, pavement, dirt_path, grass        meta tarmac_paved  = tarmac + pavement
//   wall:   brick_wall, stone_wall, concrete_wall,     meta textured_wall = brick + stone
//           rendered_wall                              meta smooth_wall   = concrete + rendered
//   misc:   foliage, vehicle
//
// Leaves are what classifiers predict (their ids are 0..numLeaves()-1, so a posterior is a
// vector of numLeaves() floats indexed by ClassId::value). Inner nodes (ground, wall, misc)
// exist because real datasets label coarsely: SemanticKITTI's `building` is `wall`. A label
// may name any node; `covers(node, leaf)` answers whether a prediction agrees with it.
#include <array>
#include <cstdint>
#include <istream>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace semmap {

/// A class id: a node of the ClassSet. Not an int, so it cannot be mixed up with indices.
struct ClassId {
  std::uint8_t value = 255;
  constexpr ClassId() = default;
  constexpr explicit ClassId(std::uint8_t v) : value(v) {}
  constexpr bool operator==(const ClassId&) const = default;
  constexpr auto operator<=>(const ClassId&) const = default;
  constexpr bool isIgnored() const { return value == 255; }
};

/// "No label" / "do not score": void pixels, SemanticKITTI unlabeled / outlier.
inline constexpr ClassId kIgnored{255};

struct Rgb {
  std::uint8_t r = 0, g = 0, b = 0;
  bool operator==(const Rgb&) const = default;
};

struct ClassInfo {
  ClassId id;
  std::string name;          // machine name: "brick_wall"
  std::string display_name;  // human name used in descriptions: "Brick wall"
  Rgb color;
  std::optional<ClassId> parent;  // empty for the roots (ground, wall, misc)
  bool is_leaf = true;
  bool is_ground = false;  // under `ground` (the Bayes split's C1)
};

/// A named group of leaves that is scored as one (Sec. 7.5), e.g. tarmac_paved.
struct MetaClass {
  std::string name;
  std::string display_name;
  std::vector<ClassId> members;
};

class ClassSet {
 public:
  /// The default taxonomy above. Leaf ids: 0 tarmac, 1 pavement, 2 dirt_path, 3 grass,
  /// 4 brick_wall, 5 stone_wall, 6 concrete_wall, 7 rendered_wall, 8 foliage, 9 vehicle;
  /// inner nodes: 10 ground, 11 wall, 12 misc.
  static const ClassSet& defaultSet();

  /// Parses the text form written by write(): one node a line,
  /// `class <name> <parent|-> <r> <g> <b> <Display name...>` and
  /// `meta <name> <member,member,...> <Display name...>`; `#` starts a comment.
  /// Leaves must come first. Throws semmap::Error naming the line on malformed input.
  static ClassSet parse(std::istream& in, const std::string& source_name);
  void write(std::ostream& out) const;

  std::size_t size() const { return nodes_.size(); }
  std::size_t numLeaves() const { return num_leaves_; }
  const ClassInfo& info(ClassId id) const;  // precondition: contains(id)
  bool contains(ClassId id) const { return id.value < nodes_.size(); }
  const std::vector<ClassInfo>& nodes() const { return nodes_; }
  std::vector<ClassId> leaves() const;
  std::vector<ClassId> groundLeaves() const;
  std::vector<ClassId> nonGroundLeaves() const;

  /// Finds a node or meta class member by machine name; std::nullopt if unknown.
  std::optional<ClassId> find(std::string_view name) const;
  /// All machine names of nodes, comma separated (for error messages listing valid classes).
  std::string namesList() const;

  /// True when `leaf` is `node` or lies below it.
  bool covers(ClassId node, ClassId leaf) const;

  const std::vector<MetaClass>& metaClasses() const { return meta_; }
  /// Maps a leaf to its index in metaView() (leaves not in any meta class map to themselves).
  /// The meta view is Table 7's class list: tarmac_paved, dirt_path, grass, textured_wall,
  /// smooth_wall, foliage, vehicle for the default set.
  std::vector<std::string> metaViewNames() const;
  int metaViewIndex(ClassId leaf) const;

  bool operator==(const ClassSet& other) const;

 private:
  std::vector<ClassInfo> nodes_;
  std::vector<MetaClass> meta_;
  std::size_t num_leaves_ = 0;
  void finalize(const std::string& source_name);
};

}  // namespace semmap

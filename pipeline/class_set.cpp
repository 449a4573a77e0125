#include "pipeline/class_set.hpp"

#include <algorithm>
#include <sstream>

#include "pipeline/error.hpp"

namespace semmap {
namespace {

const char* kDefaultTaxonomy = R"(# semmap default taxonomy: Posner, Schroeter & Newman (RAS 2008), Table 1
# class <name> <parent|-> <r> <g> <b> <Display name>   (leaves first; ids in order of appearance)
class tarmac        ground 128  64 128 Tarmac
class pavement      ground 244  35 232 Pavement
class dirt_path     ground 150 110  60 Dirt path
class grass         ground 120 200  50 Grass
class brick_wall    wall   180  60  40 Brick wall
class stone_wall    wall   140 130 110 Stone wall
class concrete_wall wall   170 170 170 Concrete wall
class rendered_wall wall   230 210 170 Rendered wall
class foliage       misc    20 120  20 Bush/foliage
class vehicle       misc     0  60 230 Vehicle
class ground        -      100 100 100 Ground
class wall          -      200 100   0 Wall
class misc          -      255 255   0 Other
meta tarmac_paved  tarmac,pavement           Tarmac/paved
meta textured_wall brick_wall,stone_wall     Textured wall
meta smooth_wall   concrete_wall,rendered_wall Smooth wall
)";

std::string restOfLine(std::istringstream& ls) {
  std::string rest;
  std::getline(ls, rest);
  const auto b = rest.find_first_not_of(" \t");
  if (b == std::string::npos) return {};
  const auto e = rest.find_last_not_of(" \t\r");
  return rest.substr(b, e - b + 1);
}

}  // namespace

const ClassSet& ClassSet::defaultSet() {
  static const ClassSet set = [] {
    std::istringstream in(kDefaultTaxonomy);
    return ClassSet::parse(in, "<default taxonomy>");
  }();
  return set;
}

ClassSet ClassSet::parse(std::istream& in, const std::string& source_name) {
  struct PendingClass {
    std::string name, parent, display;
    Rgb color;
    int line;
  };
  struct PendingMeta {
    std::string name, members, display;
    int line;
  };
  std::vector<PendingClass> classes;
  std::vector<PendingMeta> metas;
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    const auto hash = line.find('#');
    if (hash != std::string::npos) line.resize(hash);
    std::istringstream ls(line);
    std::string kind;
    if (!(ls >> kind)) continue;
    const std::string where = source_name + ":" + std::to_string(line_no);
    if (kind == "class") {
      PendingClass c;
      int r = -1, g = -1, b = -1;
      if (!(ls >> c.name >> c.parent >> r >> g >> b))
        throw Error(ErrorKind::kCorrupt, where, "expected 'class <name> <parent|-> <r> <g> <b> <display>'");
      if (r < 0 || r > 255 || g < 0 || g > 255 || b < 0 || b > 255)
        throw Error(ErrorKind::kCorrupt, where, "colour components must be 0..255");
      c.color = Rgb{static_cast<std::uint8_t>(r), static_cast<std::uint8_t>(g), static_cast<std::uint8_t>(b)};
      c.display = restOfLine(ls);
      if (c.display.empty()) c.display = c.name;
      c.line = line_no;
      classes.push_back(c);
    } else if (kind == "meta") {
      PendingMeta m;
      if (!(ls >> m.name >> m.members))
        throw Error(ErrorKind::kCorrupt, where, "expected 'meta <name> <member,...> <display>'");
      m.display = restOfLine(ls);
      if (m.display.empty()) m.display = m.name;
      m.line = line_no;
      metas.push_back(m);
    } else {
      throw Error(ErrorKind::kCorrupt, where, "unknown line kind '" + kind + "' (expected class or meta)");
    }
  }
  if (classes.empty()) throw Error(ErrorKind::kCorrupt, source_name, "no classes defined");
  if (classes.size() > 250) throw Error(ErrorKind::kCorrupt, source_name, "more than 250 classes");

  ClassSet set;
  for (std::size_t i = 0; i < classes.size(); ++i) {
    for (std::size_t j = 0; j < i; ++j)
      if (classes[j].name == classes[i].name)
        throw Error(ErrorKind::kCorrupt, source_name + ":" + std::to_string(classes[i].line),
                    "duplicate class '" + classes[i].name + "'");
    ClassInfo info;
    info.id = ClassId(static_cast<std::uint8_t>(i));
    info.name = classes[i].name;
    info.display_name = classes[i].display;
    info.color = classes[i].color;
    set.nodes_.push_back(info);
  }
  for (std::size_t i = 0; i < classes.size(); ++i) {
    if (classes[i].parent == "-") continue;
    auto parent = set.find(classes[i].parent);
    if (!parent || *parent == set.nodes_[i].id)
      throw Error(ErrorKind::kCorrupt, source_name + ":" + std::to_string(classes[i].line),
                  "unknown parent '" + classes[i].parent + "'");
    set.nodes_[i].parent = parent;
  }
  for (const auto& m : metas) {
    MetaClass meta;
    meta.name = m.name;
    meta.display_name = m.display;
    std::stringstream ms(m.members);
    std::string member;
    while (std::getline(ms, member, ',')) {
      auto id = set.find(member);
      if (!id)
        throw Error(ErrorKind::kCorrupt, source_name + ":" + std::to_string(m.line),
                    "unknown meta member '" + member + "'");
      meta.members.push_back(*id);
    }
    set.meta_.push_back(meta);
  }
  set.finalize(source_name);
  return set;
}

void ClassSet::finalize(const std::string& source_name) {
  // A node is a leaf when no other node names it as parent. Leaves must come first so that
  // posterior vectors are indexed directly by ClassId::value.
  for (auto& n : nodes_) n.is_leaf = true;
  for (const auto& n : nodes_)
    if (n.parent) nodes_[n.parent->value].is_leaf = false;
  num_leaves_ = 0;
  while (num_leaves_ < nodes_.size() && nodes_[num_leaves_].is_leaf) ++num_leaves_;
  for (std::size_t i = num_leaves_; i < nodes_.size(); ++i)
    if (nodes_[i].is_leaf)
      throw Error(ErrorKind::kCorrupt, source_name, "leaf class '" + nodes_[i].name + "' after an inner node; list leaves first");
  // Cycle check and ground flag: walk up at most size() steps.
  for (auto& n : nodes_) {
    std::optional<ClassId> cur = n.id;
    std::size_t steps = 0;
    while (cur && nodes_[cur->value].parent) {
      cur = nodes_[cur->value].parent;
      if (++steps > nodes_.size()) throw Error(ErrorKind::kCorrupt, source_name, "cycle in class parents at '" + n.name + "'");
    }
    n.is_ground = cur && nodes_[cur->value].name == "ground";
  }
  for (const auto& m : meta_)
    for (ClassId id : m.members)
      if (!nodes_[id.value].is_leaf)
        throw Error(ErrorKind::kCorrupt, source_name, "meta class '" + m.name + "' member must be a leaf");
}

void ClassSet::write(std::ostream& out) const {
  for (const auto& n : nodes_) {
    out << "class " << n.name << ' ' << (n.parent ? nodes_[n.parent->value].name : std::string("-")) << ' '
        << int(n.color.r) << ' ' << int(n.color.g) << ' ' << int(n.color.b) << ' ' << n.display_name << '\n';
  }
  for (const auto& m : meta_) {
    out << "meta " << m.name << ' ';
    for (std::size_t i = 0; i < m.members.size(); ++i) out << (i ? "," : "") << nodes_[m.members[i].value].name;
    out << ' ' << m.display_name << '\n';
  }
}

const ClassInfo& ClassSet::info(ClassId id) const { return nodes_.at(id.value); }

std::vector<ClassId> ClassSet::leaves() const {
  std::vector<ClassId> out;
  for (std::size_t i = 0; i < num_leaves_; ++i) out.push_back(nodes_[i].id);
  return out;
}

std::vector<ClassId> ClassSet::groundLeaves() const {
  std::vector<ClassId> out;
  for (std::size_t i = 0; i < num_leaves_; ++i)
    if (nodes_[i].is_ground) out.push_back(nodes_[i].id);
  return out;
}

std::vector<ClassId> ClassSet::nonGroundLeaves() const {
  std::vector<ClassId> out;
  for (std::size_t i = 0; i < num_leaves_; ++i)
    if (!nodes_[i].is_ground) out.push_back(nodes_[i].id);
  return out;
}

std::optional<ClassId> ClassSet::find(std::string_view name) const {
  for (const auto& n : nodes_)
    if (n.name == name) return n.id;
  return std::nullopt;
}

std::string ClassSet::namesList() const {
  std::string out;
  for (const auto& n : nodes_) out += (out.empty() ? "" : ", ") + n.name;
  return out;
}

bool ClassSet::covers(ClassId node, ClassId leaf) const {
  if (!contains(node) || !contains(leaf)) return false;
  std::optional<ClassId> cur = leaf;
  std::size_t steps = 0;
  while (cur && steps++ <= nodes_.size()) {
    if (*cur == node) return true;
    cur = nodes_[cur->value].parent;
  }
  return false;
}

std::vector<std::string> ClassSet::metaViewNames() const {
  std::vector<std::string> names;
  std::vector<bool> seen_meta(meta_.size(), false);
  for (std::size_t i = 0; i < num_leaves_; ++i) {
    bool in_meta = false;
    for (std::size_t m = 0; m < meta_.size(); ++m) {
      if (std::find(meta_[m].members.begin(), meta_[m].members.end(), nodes_[i].id) != meta_[m].members.end()) {
        in_meta = true;
        if (!seen_meta[m]) {
          seen_meta[m] = true;
          names.push_back(meta_[m].name);
        }
      }
    }
    if (!in_meta) names.push_back(nodes_[i].name);
  }
  return names;
}

int ClassSet::metaViewIndex(ClassId leaf) const {
  if (!contains(leaf) || !nodes_[leaf.value].is_leaf) return -1;
  const auto names = metaViewNames();
  std::string target = nodes_[leaf.value].name;
  for (const auto& m : meta_)
    if (std::find(m.members.begin(), m.members.end(), leaf) != m.members.end()) target = m.name;
  for (std::size_t i = 0; i < names.size(); ++i)
    if (names[i] == target) return static_cast<int>(i);
  return -1;
}

bool ClassSet::operator==(const ClassSet& other) const {
  std::ostringstream a, b;
  write(a);
  other.write(b);
  return a.str() == b.str();
}

}  // namespace semmap

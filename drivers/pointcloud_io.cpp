#include "drivers/pointcloud_io.hpp"

// PCL is heavy and warns through its own console; keep it to this file (docs/DESIGN.md).
#include <pcl/PCLPointCloud2.h>
#include <pcl/console/print.h>
#include <pcl/io/pcd_io.h>
#include <pcl/io/ply_io.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include <algorithm>
#include <cctype>
#include <charconv>
#include <fstream>
#include <limits>
#include <map>
#include <sstream>
#include <vector>
#include <cmath>
#include <cstring>
#include <mutex>
#include <string>
#include <string_view>
#include <system_error>

#include "pipeline/error.hpp"

namespace semmap {
namespace fs = std::filesystem;

namespace {

enum class CloudFormat { kPcd, kPly };

CloudFormat formatOf(const fs::path& path) {
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  if (ext == ".pcd") return CloudFormat::kPcd;
  if (ext == ".ply") return CloudFormat::kPly;
  throw Error(ErrorKind::kUnsupported, path.string(), "point cloud must be .pcd or .ply");
}

/// Library code does not print: PCL's console messages are turned off once, for the process.
void silencePcl() {
  static std::once_flag once;
  std::call_once(once, [] { pcl::console::setVerbosityLevel(pcl::console::L_ALWAYS); });
}

const pcl::PCLPointField* findField(const pcl::PCLPointCloud2& cloud, std::initializer_list<const char*> names) {
  for (const char* name : names)
    for (const auto& f : cloud.fields)
      if (f.name == name) return &f;
  return nullptr;
}

std::size_t fieldSize(std::uint8_t datatype) {
  switch (datatype) {
    case pcl::PCLPointField::INT8: case pcl::PCLPointField::UINT8: return 1;
    case pcl::PCLPointField::INT16: case pcl::PCLPointField::UINT16: return 2;
    case pcl::PCLPointField::INT32: case pcl::PCLPointField::UINT32: case pcl::PCLPointField::FLOAT32: return 4;
    case pcl::PCLPointField::FLOAT64: return 8;
    default: return 0;
  }
}

double readValue(const std::uint8_t* p, std::uint8_t datatype) {
  const auto as = [p](auto v) {
    std::memcpy(&v, p, sizeof v);
    return static_cast<double>(v);
  };
  switch (datatype) {
    case pcl::PCLPointField::INT8: return as(std::int8_t{});
    case pcl::PCLPointField::UINT8: return as(std::uint8_t{});
    case pcl::PCLPointField::INT16: return as(std::int16_t{});
    case pcl::PCLPointField::UINT16: return as(std::uint16_t{});
    case pcl::PCLPointField::INT32: return as(std::int32_t{});
    case pcl::PCLPointField::UINT32: return as(std::uint32_t{});
    case pcl::PCLPointField::FLOAT32: return as(float{});
    default: return as(double{});
  }
}

/// Checks a field's type and that it fits in the point step.
void checkField(const pcl::PCLPointCloud2& cloud, const pcl::PCLPointField& field, const std::string& where) {
  const std::size_t size = fieldSize(field.datatype);
  if (size == 0) throw Error(ErrorKind::kCorrupt, where, "field '" + field.name + "' has an unknown data type");
  if (field.offset + size > cloud.point_step)
    throw Error(ErrorKind::kCorrupt, where, "field '" + field.name + "' lies beyond the point size");
}

PointMatrix toPointMatrix(const pcl::PCLPointCloud2& cloud, const std::string& where) {
  const pcl::PCLPointField* fx = findField(cloud, {"x"});
  const pcl::PCLPointField* fy = findField(cloud, {"y"});
  const pcl::PCLPointField* fz = findField(cloud, {"z"});
  if (!fx || !fy || !fz) throw Error(ErrorKind::kCorrupt, where, "point cloud has no x, y, z fields");
  const pcl::PCLPointField* fi = findField(cloud, {"intensity", "reflectance", "i"});
  for (const auto* f : {fx, fy, fz, fi})
    if (f) checkField(cloud, *f, where);
  // width × height comes from the header (a PLY camera element's viewport sets them): checked
  // against the bytes read, by division, so that no product can overflow past the check.
  const std::size_t n = static_cast<std::size_t>(cloud.width) * cloud.height;
  if (cloud.point_step == 0 || n > cloud.data.size() / cloud.point_step)
    throw Error(ErrorKind::kCorrupt, where, "point data shorter than its header announces (truncated)");

  PointMatrix points(static_cast<Eigen::Index>(n), 4);
  double max_intensity = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint8_t* p = cloud.data.data() + i * cloud.point_step;
    const double x = readValue(p + fx->offset, fx->datatype), y = readValue(p + fy->offset, fy->datatype),
                 z = readValue(p + fz->offset, fz->datatype);
    const double intensity = fi ? readValue(p + fi->offset, fi->datatype) : 0.0;
    // Finite doubles beyond float's range would become infinite floats.
    const auto fits = [](double v) { return std::abs(v) <= std::numeric_limits<float>::max(); };  // false for NaN
    if (!fits(x) || !fits(y) || !fits(z))
      throw Error(ErrorKind::kCorrupt, where,
                  "point " + std::to_string(i) + " has a NaN or infinite coordinate, or one beyond float range");
    if (!std::isfinite(intensity) || intensity < 0.0)
      throw Error(ErrorKind::kCorrupt, where, "point " + std::to_string(i) + " has an invalid intensity");
    max_intensity = std::max(max_intensity, intensity);
    points.row(static_cast<Eigen::Index>(i)) << static_cast<float>(x), static_cast<float>(y), static_cast<float>(z),
        static_cast<float>(intensity);
  }
  // Intensity conventions: [0, 1] kept; 8- or 16-bit integer ranges scaled into [0, 1].
  if (max_intensity > 65535.0) throw Error(ErrorKind::kCorrupt, where, "intensity beyond 65535: unknown scale");
  if (max_intensity > 1.0) points.col(3) /= max_intensity > 255.0 ? 65535.0f : 255.0f;
  return points;
}

// ---- header checks ------------------------------------------------------------------------
// PCL's readers trust their input: a garbage PCD can crash pcl::io::loadPCDFile. We parse and
// check the header ourselves first and hand PCL only files whose header is consistent and whose
// body is as long as the header announces.

constexpr std::size_t kMaxHeaderBytes = 64 * 1024;

struct HeaderText {
  std::vector<std::string> lines;
  std::size_t body_offset = 0;  // first byte after the header
};

/// Reads header lines up to the one that ends the header: PCD the line starting with "DATA"
/// (`last_is_prefix`), PLY the line "end_header" exactly (PCL reads on past "end_headerX").
/// kCorrupt on binary junk.
HeaderText readHeaderLines(const std::vector<char>& head, const std::string& last_line, bool last_is_prefix,
                           const std::string& where) {
  HeaderText header;
  std::size_t start = 0;
  while (start < head.size()) {
    const auto end = std::find(head.begin() + static_cast<long>(start), head.end(), '\n');
    if (end == head.end()) break;
    std::string line(head.begin() + static_cast<long>(start), end);
    if (!line.empty() && line.back() == '\r') line.pop_back();
    for (const char c : line)
      if ((c < 32 && c != '\t') || c == 127)
        throw Error(ErrorKind::kCorrupt, where, "header holds binary data (not a point cloud file)");
    start = static_cast<std::size_t>(end - head.begin()) + 1;
    header.lines.push_back(line);
    if (last_is_prefix ? line.rfind(last_line, 0) == 0 : line == last_line) {
      header.body_offset = start;
      return header;
    }
  }
  throw Error(ErrorKind::kCorrupt, where, "no '" + last_line + "' line in the first 64 KiB: truncated or not a point cloud");
}

std::vector<std::string> tokens(const std::string& line) {
  std::istringstream in(line);
  std::vector<std::string> out;
  for (std::string t; in >> t;) out.push_back(t);
  return out;
}

std::size_t toCount(const std::string& text, const std::string& where, const std::string& key) {
  std::size_t value = 0;
  const auto [end, err] = std::from_chars(text.data(), text.data() + text.size(), value);
  if (err != std::errc() || end != text.data() + text.size())
    throw Error(ErrorKind::kCorrupt, where, key + ": '" + text + "' is not a non-negative whole number");
  return value;
}

// PCL's header reader (pcl::PCDReader::readHeader) takes lines as header up to the first line
// it does not know — a blank line or an unknown key ends the header silently, before DATA —, and
// goes on after DATA while lines still look like header lines. What it reads from such a header
// differs from what we checked, and a header cut short crashes it. So a PCD header must be one
// that PCL reads exactly as we do: known keys only, each once, no blank lines, and a body whose
// first line PCL cannot take for one more header line.
constexpr std::string_view kPcdKeys[] = {"VERSION", "FIELDS", "SIZE", "TYPE", "COUNT",
                                         "WIDTH",   "HEIGHT", "VIEWPOINT", "POINTS", "DATA"};

/// True when PCL reads a line starting with `word` as a header line (it matches key prefixes,
/// and knows COLUMNS as an old name of FIELDS).
bool pclReadsAsHeaderLine(const std::string& word) {
  if (word.rfind("COLUMNS", 0) == 0) return true;
  for (const std::string_view key : kPcdKeys)
    if (word.rfind(key, 0) == 0) return true;
  return false;
}

/// The body's first line that PCL does not skip (empty lines and comments) must not look like
/// a header line to it.
void checkPcdBodyStart(const std::vector<char>& head, std::size_t body_offset, const std::string& where) {
  for (std::size_t start = body_offset; start < head.size();) {
    const auto end = std::find(head.begin() + static_cast<long>(start), head.end(), '\n');
    const std::string line(head.begin() + static_cast<long>(start), end);
    start = static_cast<std::size_t>(end - head.begin()) + 1;
    if (line.empty()) continue;
    std::istringstream in(line);
    std::string word;
    in >> word;
    if (!word.empty() && word[0] == '#') continue;
    if (pclReadsAsHeaderLine(word))
      throw Error(ErrorKind::kCorrupt, where, "PCD body starts with a line that PCL reads as header ('" + word.substr(0, 20) + "')");
    return;
  }
}

void checkPcdHeader(const std::vector<char>& head, std::uintmax_t file_size, const std::string& where) {
  const HeaderText header = readHeaderLines(head, "DATA", /*last_is_prefix=*/true, where);
  std::map<std::string, std::vector<std::string>> keys;
  for (const std::string& line : header.lines) {
    const auto t = tokens(line);
    if (t.empty()) throw Error(ErrorKind::kCorrupt, where, "PCD header holds a blank line");
    if (t[0][0] == '#') continue;
    if (std::find(std::begin(kPcdKeys), std::end(kPcdKeys), t[0]) == std::end(kPcdKeys))
      throw Error(ErrorKind::kCorrupt, where, "PCD header: unknown line '" + line.substr(0, 40) + "'");
    if (!keys.emplace(t[0], std::vector<std::string>(t.begin() + 1, t.end())).second)
      throw Error(ErrorKind::kCorrupt, where, "PCD header: " + t[0] + " given twice");
  }
  for (const char* key : {"FIELDS", "SIZE", "TYPE", "WIDTH", "HEIGHT", "POINTS", "DATA"})
    if (!keys.count(key)) throw Error(ErrorKind::kCorrupt, where, std::string("PCD header lacks ") + key);
  for (const char* key : {"WIDTH", "HEIGHT", "POINTS", "DATA"})
    if (keys[key].size() != 1) throw Error(ErrorKind::kCorrupt, where, std::string("PCD header: ") + key + " needs one value");
  checkPcdBodyStart(head, header.body_offset, where);
  const std::size_t fields = keys["FIELDS"].size();
  std::vector<std::string> counts = keys.count("COUNT") ? keys["COUNT"] : std::vector<std::string>(fields, "1");
  if (fields == 0 || keys["SIZE"].size() != fields || keys["TYPE"].size() != fields || counts.size() != fields)
    throw Error(ErrorKind::kCorrupt, where, "PCD header: FIELDS, SIZE, TYPE and COUNT disagree in length");
  std::size_t point_bytes = 0;
  for (std::size_t i = 0; i < fields; ++i) {
    const std::size_t size = toCount(keys["SIZE"][i], where, "SIZE");
    const std::string& type = keys["TYPE"][i];
    if ((size != 1 && size != 2 && size != 4 && size != 8) || (type != "I" && type != "U" && type != "F") ||
        (type == "F" && size < 4))
      throw Error(ErrorKind::kCorrupt, where, "PCD header: unsupported field type " + type + keys["SIZE"][i]);
    const std::size_t count = toCount(counts[i], where, "COUNT");
    if (count == 0 || count > 4096) throw Error(ErrorKind::kCorrupt, where, "PCD header: COUNT out of range");
    point_bytes += size * count;
  }
  const std::size_t width = toCount(keys["WIDTH"][0], where, "WIDTH"), height = toCount(keys["HEIGHT"][0], where, "HEIGHT"),
                    points = toCount(keys["POINTS"][0], where, "POINTS");
  if (height == 0 || width > (std::size_t{1} << 32) / height || width * height != points)
    throw Error(ErrorKind::kCorrupt, where, "PCD header: WIDTH × HEIGHT differs from POINTS");
  const std::string& data = keys["DATA"][0];
  const std::uintmax_t body = file_size - header.body_offset;
  if (data == "binary") {
    if (body < static_cast<std::uintmax_t>(points) * point_bytes)
      throw Error(ErrorKind::kCorrupt, where,
                  "PCD body holds " + std::to_string(body) + " bytes but the header announces " +
                      std::to_string(points * point_bytes) + " (truncated)");
  } else if (data == "binary_compressed") {
    std::uint32_t sizes[2] = {0, 0};
    if (body < sizeof sizes || header.body_offset + sizeof sizes > head.size())
      throw Error(ErrorKind::kCorrupt, where, "PCD compressed body truncated");
    std::memcpy(sizes, head.data() + header.body_offset, sizeof sizes);
    if (sizes[0] > body - sizeof sizes || sizes[1] != points * point_bytes)
      throw Error(ErrorKind::kCorrupt, where, "PCD compressed body sizes are inconsistent (truncated or corrupt)");
  } else if (data != "ascii") {
    throw Error(ErrorKind::kCorrupt, where, "PCD header: DATA must be ascii, binary or binary_compressed");
  }
}

/// Bytes of a PLY scalar type; 0 for a name PLY does not define.
std::size_t plyTypeBytes(const std::string& type) {
  static const std::map<std::string, std::size_t> kBytes = {
      {"char", 1},   {"uchar", 1},  {"int8", 1},    {"uint8", 1},   {"short", 2},   {"ushort", 2},  {"int16", 2},
      {"uint16", 2}, {"int", 4},    {"uint", 4},    {"int32", 4},   {"uint32", 4},  {"float", 4},   {"float32", 4},
      {"double", 8}, {"float64", 8}};
  const auto it = kBytes.find(type);
  return it == kBytes.end() ? 0 : it->second;
}

/// The PLY header, checked before PCL reads the file: PCL asserts (aborts the process) on a list
/// property in the vertex element, and allocates what the header announces before reading it.
/// So: exactly the header PCL reads (known lines only, up to the line "end_header"); a known
/// format; known property types; no list in the vertex element; and the announced records must
/// fit in the body (binary: count × record size; ascii: at least two bytes a value).
void checkPlyHeader(const std::vector<char>& head, std::uintmax_t file_size, const std::string& where) {
  if (head.size() < 4 || std::string(head.begin(), head.begin() + 3) != "ply")
    throw Error(ErrorKind::kCorrupt, where, "not a PLY file (no 'ply' magic)");
  const HeaderText header = readHeaderLines(head, "end_header", /*last_is_prefix=*/false, where);
  if (header.lines.front() != "ply") throw Error(ErrorKind::kCorrupt, where, "not a PLY file (first line is not 'ply')");
  struct Element {
    std::string name;
    std::size_t count = 0, min_record_bytes = 0, values = 0;
  };
  std::vector<Element> elements;
  bool has_format = false, binary = false;
  for (std::size_t i = 1; i < header.lines.size(); ++i) {
    const std::string& line = header.lines[i];
    const auto t = tokens(line);
    if (t.empty()) continue;
    if (t[0] == "comment" || t[0] == "obj_info" || t[0] == "end_header") continue;
    if (t[0] != "format" && t[0] != "element" && t[0] != "property")
      throw Error(ErrorKind::kCorrupt, where, "PLY header: unknown line '" + line.substr(0, 40) + "'");
    if (t[0] == "format" && t.size() >= 2) {
      has_format = t[1] == "ascii" || t[1] == "binary_little_endian" || t[1] == "binary_big_endian";
      if (!has_format) throw Error(ErrorKind::kCorrupt, where, "PLY header: unknown format '" + t[1] + "'");
      binary = t[1] != "ascii";
    } else if (t[0] == "element") {
      if (t.size() < 3) throw Error(ErrorKind::kCorrupt, where, "PLY header: 'element' needs a name and a count");
      elements.push_back({t[1], toCount(t[2], where, "element " + t[1]), 0, 0});
    } else if (t[0] == "property") {
      if (elements.empty()) throw Error(ErrorKind::kCorrupt, where, "PLY header: a property before any element");
      Element& e = elements.back();
      if (t.size() >= 2 && t[1] == "list") {
        if (t.size() < 5 || !plyTypeBytes(t[2]) || !plyTypeBytes(t[3]))
          throw Error(ErrorKind::kCorrupt, where, "PLY header: malformed list property in element " + e.name);
        if (e.name == "vertex")
          throw Error(ErrorKind::kUnsupported, where, "PLY vertex element has a list property ('" + t[4] +
                                                          "'): only scalar vertex properties are supported");
        e.min_record_bytes += plyTypeBytes(t[2]);  // an empty list: its count alone
        e.values += 1;
      } else {
        if (t.size() < 3 || !plyTypeBytes(t[1]))
          throw Error(ErrorKind::kCorrupt, where, "PLY header: unknown property type in '" + line + "'");
        e.min_record_bytes += plyTypeBytes(t[1]);
        e.values += 1;
      }
    }
  }
  if (!has_format) throw Error(ErrorKind::kCorrupt, where, "PLY header lacks its format line");
  // Records without properties take no bytes, so no body bounds their count (PCL loops over them).
  for (const Element& e : elements)
    if (e.count > 0 && e.values == 0)
      throw Error(ErrorKind::kCorrupt, where, "PLY element " + e.name + " announces " + std::to_string(e.count) +
                                                  " records but has no properties");
  const std::uintmax_t body = file_size > header.body_offset ? file_size - header.body_offset : 0;
  long double needed = 0;  // long double: counts may be announced up to 2^64
  for (const Element& e : elements)
    needed += static_cast<long double>(e.count) * static_cast<long double>(binary ? e.min_record_bytes : 2 * e.values);
  if (needed > static_cast<long double>(body))
    throw Error(ErrorKind::kCorrupt, where,
                "PLY header announces records of at least " + std::to_string(static_cast<std::uintmax_t>(std::min<long double>(needed, 1e19L))) +
                    " bytes but the body holds " + std::to_string(body) + " (truncated, or a false count)");
}

void checkHeader(const fs::path& path, CloudFormat format) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(ErrorKind::kIo, path.string(), "cannot open for reading");
  std::vector<char> head(kMaxHeaderBytes);
  in.read(head.data(), static_cast<std::streamsize>(head.size()));
  head.resize(static_cast<std::size_t>(in.gcount()));
  std::error_code ec;
  const std::uintmax_t size = fs::file_size(path, ec);
  if (format == CloudFormat::kPcd)
    checkPcdHeader(head, size, path.string());
  else
    checkPlyHeader(head, size, path.string());
}

}  // namespace

PointMatrix loadPointCloud(const fs::path& path) {
  const CloudFormat format = formatOf(path);
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) throw Error(ErrorKind::kNotFound, path.string(), "file not found");
  if (fs::file_size(path, ec) == 0) throw Error(ErrorKind::kCorrupt, path.string(), "point cloud file is empty");
  checkHeader(path, format);
  silencePcl();
  pcl::PCLPointCloud2 cloud;
  int status = -1;
  try {
    status = format == CloudFormat::kPcd ? pcl::io::loadPCDFile(path.string(), cloud) : pcl::io::loadPLYFile(path.string(), cloud);
  } catch (const std::exception& e) {
    throw Error(ErrorKind::kCorrupt, path.string(), std::string("cannot parse point cloud: ") + e.what());
  }
  if (status < 0)
    throw Error(ErrorKind::kCorrupt, path.string(),
                std::string("cannot parse point cloud (not a valid ") + (format == CloudFormat::kPcd ? "PCD" : "PLY") +
                    " file, or truncated)");
  return toPointMatrix(cloud, path.string());
}

void savePointCloud(const fs::path& path, const PointMatrix& points) {
  const CloudFormat format = formatOf(path);
  silencePcl();
  pcl::PointCloud<pcl::PointXYZI> cloud;
  cloud.resize(static_cast<std::size_t>(points.rows()));
  for (Eigen::Index i = 0; i < points.rows(); ++i) {
    auto& p = cloud[static_cast<std::size_t>(i)];
    p.x = points(i, 0);
    p.y = points(i, 1);
    p.z = points(i, 2);
    p.intensity = points(i, 3);
  }
  const int status = format == CloudFormat::kPcd ? pcl::io::savePCDFileBinary(path.string(), cloud)
                                                 : pcl::io::savePLYFileBinary(path.string(), cloud);
  if (status < 0) throw Error(ErrorKind::kIo, path.string(), "cannot write point cloud");
}

}  // namespace semmap

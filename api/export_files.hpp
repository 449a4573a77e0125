#pragma once
// Map exports for HTTP: runs mapstore's exportMap() (the one implementation of every file
// format, shared with `semmap export`) into a private temporary folder, reads the files back
// and removes the folder. Responses are therefore byte-identical to the CLI's files.
#include <cstddef>
#include <string>
#include <vector>

#include "mapstore/export.hpp"

namespace semmap::api {

struct ExportedFile {
  std::string name;   // file name as exportMap wrote it ("map.ply", "costmap.pgm")
  std::string bytes;
};

struct ExportedFiles {
  ExportResult result;
  std::vector<ExportedFile> files;  // in the order exportMap listed them
  /// The file whose name ends with `suffix` (".pgm"); throws Error(kInternal) when absent.
  const ExportedFile& bySuffix(const std::string& suffix) const;
};

/// Exports into a fresh folder under $TMPDIR as `file_name`, reads every written file back
/// (refusing with Error(kInvalidArgument, "bbox") when they exceed `max_bytes` in total) and
/// deletes the folder whatever happens.
ExportedFiles exportToMemory(const SemanticMap& map, ExportFormat format, const std::string& file_name,
                             const ExportOptions& options, std::size_t max_bytes);

/// Re-encodes a binary PGM (as the costmap export writes it) as an 8-bit greyscale PNG with
/// the same pixels, for browsers and map_server alike.
std::string pgmToPng(const std::string& pgm);

}  // namespace semmap::api

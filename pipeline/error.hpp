#pragma once
// The one error type that crosses semmap's boundaries (files, HTTP, SQL, model files).
//
// Parsers, drivers, the map store and HTTP handlers throw semmap::Error with a kind (which the
// API maps to an HTTP status in one place), the field / file / parameter at fault, and a
// message that says what was wrong. Programmer errors (broken preconditions inside pipeline/)
// are assertions, not Errors.
#include <stdexcept>
#include <string>

namespace semmap {

enum class ErrorKind {
  kInvalidArgument,  // a parameter or value out of range, NaN, missing, conflicting
  kNotFound,         // a file, frame, class or id that does not exist
  kCorrupt,          // a file whose contents are malformed (wrong size, bad header, garbage)
  kIo,               // the operating system refused (open, read, write, disk full)
  kUnsupported,      // a format or feature we do not handle
  kConflict,         // state does not allow it (map already has that run, queue full)
  kInternal,         // a bug or an unexpected fault: never shown with internals to a client
};

const char* toString(ErrorKind kind);

class Error : public std::runtime_error {
 public:
  /// `where` names the file, field or parameter at fault ("velodyne/000012.bin", "k").
  Error(ErrorKind kind, std::string where, const std::string& message)
      : std::runtime_error(where.empty() ? message : where + ": " + message),
        kind_(kind),
        where_(std::move(where)),
        message_(message) {}

  ErrorKind kind() const { return kind_; }
  const std::string& where() const { return where_; }
  /// The message without the `where` prefix.
  const std::string& message() const { return message_; }

 private:
  ErrorKind kind_;
  std::string where_;
  std::string message_;
};

inline const char* toString(ErrorKind kind) {
  switch (kind) {
    case ErrorKind::kInvalidArgument: return "invalid_argument";
    case ErrorKind::kNotFound: return "not_found";
    case ErrorKind::kCorrupt: return "corrupt";
    case ErrorKind::kIo: return "io";
    case ErrorKind::kUnsupported: return "unsupported";
    case ErrorKind::kConflict: return "conflict";
    case ErrorKind::kInternal: return "internal";
  }
  return "internal";
}

}  // namespace semmap

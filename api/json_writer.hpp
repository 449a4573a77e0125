#pragma once
// JSON text appended straight to a string, without building a document: for the hottest
// reply (GET /v1/nearest), where nlohmann's tree of small allocations and its destruction cost
// ~10 µs of a request's ~80 µs of server CPU. The text parses to exactly what json_codec's
// nlohmann form of the same reply dumps (tests/api/json_writer_test.cpp checks both).
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace semmap::api {

class JsonWriter {
 public:
  JsonWriter& beginObject() { return open('{'); }
  JsonWriter& endObject() { return close('}'); }
  JsonWriter& beginArray() { return open('['); }
  JsonWriter& endArray() { return close(']'); }
  /// The next member's name (inside an object; the value call follows).
  JsonWriter& key(std::string_view name);
  /// Shortest text that reads back as the same double; NaN and ±inf are written as null (as
  /// nlohmann's dump does).
  JsonWriter& value(double v);
  JsonWriter& value(std::int64_t v);
  JsonWriter& value(std::uint64_t v);
  JsonWriter& value(int v) { return value(static_cast<std::int64_t>(v)); }
  JsonWriter& value(std::uint32_t v) { return value(static_cast<std::uint64_t>(v)); }
  JsonWriter& value(bool v);
  /// Escaped; bytes that are not valid UTF-8 become U+FFFD (nlohmann's "replace" handler).
  JsonWriter& value(std::string_view v);
  JsonWriter& value(const char* v) { return value(std::string_view(v)); }
  JsonWriter& null();

  /// The text so far. Precondition for a complete document: every begin has its end.
  const std::string& text() const { return out_; }
  std::string take() { return std::move(out_); }

 private:
  void separate();  // a comma before every element or member but the first
  JsonWriter& open(char bracket);
  JsonWriter& close(char bracket);
  std::string out_;
  std::vector<bool> has_items_;  // per open container: an item was written
  bool after_key_ = false;
};

}  // namespace semmap::api

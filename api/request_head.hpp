#pragma once
// Our own reading of an HTTP/1.1 request head, *before* cpp-httplib sees it.
//
// Debian's cpp-httplib 0.11.4 has flaws in exactly this part of its parser, with no hook in
// front of them: request lines and header lines grow without bound (CVE-2025-53628), header
// count is unbounded, chunked and length-less bodies ignore the payload limit
// (CVE-2025-46728) and negative chunk sizes are accepted (CVE-2026-45352), compressed bodies
// are inflated past the payload limit (CVE-2026-22776, CVE-2026-28435), client-sent
// REMOTE_ADDR / LOCAL_* headers shadow the values the server sets (CVE-2025-66570), and an
// out-of-range Range header throws from inside the parser. GuardedServer (guarded_server.hpp)
// reads each head off the socket itself, runs it through these checks, and hands httplib only
// a head that passed, rebuilt from the accepted fields.
//
// Pure functions over bytes: no sockets here, so every rule is unit-tested directly.
#include <cstddef>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace semmap::api {

struct HeadLimits {
  std::size_t max_request_line_bytes = 8192;  // longer request line → 414
  std::size_t max_header_line_bytes = 8192;   // longer header line → 431
  std::size_t max_header_count = 64;          // more header fields → 431
  std::size_t max_head_bytes = 32768;         // whole head, request line included → 431
  std::size_t max_body_bytes = 64u << 20;     // Content-Length of a POST above this → 413

  bool isValid(std::string* why = nullptr) const;
};

/// Why a request was refused: the status to answer, a short metric label and a message.
struct HeadRejection {
  int status = 400;
  std::string reason;   // "header_too_long", "chunked_body", ... (Prometheus label value)
  std::string message;  // for the client's {"error":{"message"}}
};

enum class HeadScanState { kIncomplete, kComplete, kRejected };

struct HeadScan {
  HeadScanState state = HeadScanState::kIncomplete;
  std::size_t head_bytes = 0;  // with the final CRLF CRLF, when complete
  HeadRejection rejection;     // when rejected
};

/// Looks for the end of a head in the bytes received so far. Applies the line-length, header
/// count and head-size limits to incomplete data too, so an endless line is refused as soon
/// as it passes its limit instead of being buffered.
HeadScan scanHead(std::string_view received, const HeadLimits& limits);

struct RequestHead {
  std::string method;
  std::string target;
  std::string version;  // "HTTP/1.1" or "HTTP/1.0"
  std::vector<std::pair<std::string, std::string>> headers;  // as accepted, in order
  std::size_t content_length = 0;
};

struct HeadCheck {
  std::optional<HeadRejection> rejection;  // empty when accepted
  RequestHead head;
  /// The head rebuilt from the accepted fields, ending in CRLF CRLF: what httplib parses.
  std::string sanitized;
};

/// Validates a complete head (as delimited by scanHead). Accepted: GET, HEAD, POST and
/// OPTIONS over HTTP/1.0 or 1.1 with an origin-form target; POST with a Content-Length
/// (411 without, 413 above the limit); no body on other methods; no Transfer-Encoding (501),
/// no Content-Encoding other than identity (415), no reserved REMOTE_* / LOCAL_* headers
/// (400), no obsolete line folding, bare LF or malformed field names (400). Range and
/// If-Range are dropped: this API never serves partial content.
HeadCheck checkHead(std::string_view head, const HeadLimits& limits);

}  // namespace semmap::api

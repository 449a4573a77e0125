#include "api/request_head.hpp"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cstring>

namespace semmap::api {
namespace {

HeadRejection reject(int status, std::string reason, std::string message) {
  return HeadRejection{status, std::move(reason), std::move(message)};
}

bool isTokenChar(unsigned char c) {
  return std::isalnum(c) || (c != 0 && std::strchr("!#$%&'*+-.^_`|~", c) != nullptr);
}

bool isToken(std::string_view s) {
  return !s.empty() && std::all_of(s.begin(), s.end(), [](char c) { return isTokenChar(static_cast<unsigned char>(c)); });
}

bool equalsIgnoreCase(std::string_view a, std::string_view b) {
  return a.size() == b.size() && std::equal(a.begin(), a.end(), b.begin(), [](char x, char y) {
           return std::tolower(static_cast<unsigned char>(x)) == std::tolower(static_cast<unsigned char>(y));
         });
}

std::string_view trimOws(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}

/// Field values may hold visible characters, spaces, tabs and obs-text; never CR, LF or NUL.
bool isFieldValue(std::string_view v) {
  return std::all_of(v.begin(), v.end(), [](char ch) {
    const unsigned char c = static_cast<unsigned char>(ch);
    return c == '\t' || c >= 0x20 ? c != 0x7f : false;
  });
}

bool isTargetChar(unsigned char c) { return c > 0x20 && c < 0x7f; }

// Headers the server itself sets on every request (httplib inserts them after parsing and
// looks them up first-match, so a client copy would shadow the real peer address).
constexpr std::string_view kReservedHeaders[] = {"REMOTE_ADDR", "REMOTE_PORT", "LOCAL_ADDR", "LOCAL_PORT"};
// Dropped: httplib would honour them, we never serve partial content, and 0.11.4's range
// parser throws on out-of-range numbers.
constexpr std::string_view kDroppedHeaders[] = {"Range", "If-Range"};
constexpr std::string_view kMethods[] = {"GET", "HEAD", "POST", "OPTIONS"};

std::optional<HeadRejection> parseRequestLine(std::string_view line, RequestHead& head) {
  const auto sp1 = line.find(' ');
  const auto sp2 = sp1 == std::string_view::npos ? sp1 : line.find(' ', sp1 + 1);
  if (sp2 == std::string_view::npos || line.find(' ', sp2 + 1) != std::string_view::npos)
    return reject(400, "bad_request_line", "request line must be 'METHOD /target HTTP/1.1'");
  const std::string_view method = line.substr(0, sp1);
  const std::string_view target = line.substr(sp1 + 1, sp2 - sp1 - 1);
  const std::string_view version = line.substr(sp2 + 1);
  if (!isToken(method)) return reject(400, "bad_request_line", "malformed method");
  if (target.empty() || target.front() != '/' ||
      !std::all_of(target.begin(), target.end(), [](char c) { return isTargetChar(static_cast<unsigned char>(c)); }))
    return reject(400, "bad_target", "request target must be an absolute path ('/v1/...') of visible ASCII");
  if (version != "HTTP/1.1" && version != "HTTP/1.0") {
    if (version.size() == 8 && version.substr(0, 5) == "HTTP/")
      return reject(505, "bad_version", "only HTTP/1.0 and HTTP/1.1 are served");
    return reject(400, "bad_request_line", "malformed HTTP version");
  }
  if (std::find(std::begin(kMethods), std::end(kMethods), method) == std::end(kMethods))
    return reject(501, "bad_method", "method not implemented; this API serves GET, HEAD, POST and OPTIONS");
  // httplib keeps the last '='-separated piece of a value ("class=tarmac=x=vehicle" would ask for
  // vehicle, "x=nan=5" for 5): a value holding a raw '=' is refused (an encoded %3D stays data).
  if (const auto q = target.find('?'); q != std::string_view::npos) {
    std::string_view query = target.substr(q + 1);
    while (!query.empty()) {
      const auto amp = query.find('&');
      const std::string_view pair = query.substr(0, amp);
      const auto eq = pair.find('=');
      if (eq != std::string_view::npos && pair.find('=', eq + 1) != std::string_view::npos)
        return reject(400, "bad_query", "query parameter '" + std::string(pair.substr(0, std::min<std::size_t>(eq, 64))) +
                                            "' has a '=' in its value (encode it as %3D)");
      if (amp == std::string_view::npos) break;
      query.remove_prefix(amp + 1);
    }
  }
  head.method = method;
  head.target = target;
  head.version = version;
  return std::nullopt;
}

std::optional<std::size_t> parseContentLength(std::string_view v) {
  if (v.empty() || v.size() > 19 || !std::all_of(v.begin(), v.end(), [](char c) { return c >= '0' && c <= '9'; }))
    return std::nullopt;
  std::size_t n = 0;
  std::from_chars(v.data(), v.data() + v.size(), n);
  return n;
}

}  // namespace

bool HeadLimits::isValid(std::string* why) const {
  const auto fail = [&](const char* m) {
    if (why) *why = m;
    return false;
  };
  if (max_request_line_bytes < 64) return fail("max_request_line_bytes must be at least 64");
  if (max_header_line_bytes < 64) return fail("max_header_line_bytes must be at least 64");
  if (max_header_count < 8) return fail("max_header_count must be at least 8");
  if (max_head_bytes < max_request_line_bytes) return fail("max_head_bytes must hold at least a request line");
  return true;
}

HeadScan scanHead(std::string_view received, const HeadLimits& limits) {
  HeadScan scan;
  std::size_t line_start = 0;
  std::size_t header_lines = 0;
  while (true) {
    const auto lf = received.find('\n', line_start);
    const bool first = line_start == 0;
    const std::size_t line_limit = first ? limits.max_request_line_bytes : limits.max_header_line_bytes;
    const std::size_t line_end = lf == std::string_view::npos ? received.size() : lf;
    if (line_end - line_start > line_limit) {
      scan.state = HeadScanState::kRejected;
      scan.rejection = first ? reject(414, "request_line_too_long",
                                      "request line longer than " + std::to_string(limits.max_request_line_bytes) + " bytes")
                             : reject(431, "header_too_long",
                                      "header line longer than " + std::to_string(limits.max_header_line_bytes) + " bytes");
      return scan;
    }
    if (lf == std::string_view::npos) break;
    if (lf == 0 || received[lf - 1] != '\r') {
      scan.state = HeadScanState::kRejected;
      scan.rejection = reject(400, "bare_lf", "lines must end with CRLF");
      return scan;
    }
    if (lf + 1 > limits.max_head_bytes) break;  // reported below
    if (!first && lf - 1 == line_start) {  // the empty line: end of head
      scan.state = HeadScanState::kComplete;
      scan.head_bytes = lf + 1;
      return scan;
    }
    if (!first && ++header_lines > limits.max_header_count) {
      scan.state = HeadScanState::kRejected;
      scan.rejection = reject(431, "too_many_headers",
                              "more than " + std::to_string(limits.max_header_count) + " header fields");
      return scan;
    }
    line_start = lf + 1;
  }
  if (received.size() > limits.max_head_bytes) {
    scan.state = HeadScanState::kRejected;
    scan.rejection = reject(431, "head_too_large", "request head larger than " + std::to_string(limits.max_head_bytes) + " bytes");
  }
  return scan;
}

HeadCheck checkHead(std::string_view head, const HeadLimits& limits) {
  HeadCheck check;
  const auto fail = [&](HeadRejection r) {
    check.rejection = std::move(r);
    return check;
  };
  auto lf = head.find("\r\n");
  if (lf == std::string_view::npos) return fail(reject(400, "bad_request_line", "incomplete request head"));
  if (auto r = parseRequestLine(head.substr(0, lf), check.head)) return fail(*r);

  std::optional<std::size_t> content_length;
  bool expect_continue = false;
  std::size_t pos = lf + 2;
  while (pos < head.size()) {
    lf = head.find("\r\n", pos);
    if (lf == std::string_view::npos) return fail(reject(400, "bad_header", "incomplete header line"));
    const std::string_view line = head.substr(pos, lf - pos);
    pos = lf + 2;
    if (line.empty()) break;
    if (line.front() == ' ' || line.front() == '\t')
      return fail(reject(400, "bad_header", "obsolete line folding is not accepted"));
    const auto colon = line.find(':');
    if (colon == std::string_view::npos) return fail(reject(400, "bad_header", "header line without ':'"));
    const std::string_view name = line.substr(0, colon);
    const std::string_view value = trimOws(line.substr(colon + 1));
    if (!isToken(name)) return fail(reject(400, "bad_header", "malformed header name (no spaces before ':')"));
    if (!isFieldValue(value)) return fail(reject(400, "bad_header", "control characters in a header value"));
    for (std::string_view reserved : kReservedHeaders)
      if (equalsIgnoreCase(name, reserved))
        return fail(reject(400, "reserved_header", "header " + std::string(reserved) + " is set by the server, not by clients"));
    if (equalsIgnoreCase(name, "Transfer-Encoding"))
      return fail(reject(501, "transfer_encoding", "Transfer-Encoding (chunked bodies) is not accepted; send Content-Length"));
    if (equalsIgnoreCase(name, "Content-Encoding") && !equalsIgnoreCase(value, "identity"))
      return fail(reject(415, "content_encoding", "compressed request bodies are not accepted"));
    if (equalsIgnoreCase(name, "Content-Length")) {
      if (content_length) return fail(reject(400, "bad_content_length", "Content-Length given more than once"));
      content_length = parseContentLength(value);
      if (!content_length) return fail(reject(400, "bad_content_length", "Content-Length must be a decimal byte count"));
    }
    if (equalsIgnoreCase(name, "Expect")) {
      if (!equalsIgnoreCase(value, "100-continue")) return fail(reject(417, "bad_expect", "only 'Expect: 100-continue' is supported"));
      expect_continue = true;
    }
    bool dropped = false;
    for (std::string_view d : kDroppedHeaders) dropped = dropped || equalsIgnoreCase(name, d);
    if (!dropped) check.head.headers.emplace_back(std::string(name), std::string(value));
  }
  if (pos != head.size()) return fail(reject(400, "bad_header", "bytes after the end of the head"));

  if (check.head.method == "POST") {
    if (!content_length) return fail(reject(411, "length_required", "POST needs a Content-Length"));
    if (*content_length > limits.max_body_bytes)
      return fail(reject(413, "body_too_large", "request body larger than " + std::to_string(limits.max_body_bytes) + " bytes"));
  } else {
    if (content_length.value_or(0) != 0)
      return fail(reject(400, "unexpected_body", check.head.method + " requests carry no body"));
    if (expect_continue) return fail(reject(417, "bad_expect", "Expect: 100-continue without a body"));
  }
  check.head.content_length = content_length.value_or(0);

  check.sanitized.reserve(head.size());
  check.sanitized.append(check.head.method).append(" ").append(check.head.target).append(" ").append(check.head.version);
  check.sanitized.append("\r\n");
  for (const auto& [name, value] : check.head.headers) check.sanitized.append(name).append(": ").append(value).append("\r\n");
  check.sanitized.append("\r\n");
  return check;
}

}  // namespace semmap::api

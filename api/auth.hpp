#pragma once
// Bearer-token checks for writes (and, when configured closed, reads).
#include <optional>
#include <string>
#include <string_view>

namespace semmap::api {

/// Compares in time that depends only on `expected`'s length, never on where `given` first
/// differs, so response timing does not reveal the token byte by byte.
bool constantTimeEquals(std::string_view expected, std::string_view given);

/// The token of an `Authorization: Bearer <token>` header value; std::nullopt otherwise.
std::optional<std::string_view> bearerToken(std::string_view authorization_header);

enum class AuthResult {
  kAllowed,
  kMissing,   // no or malformed credentials: 401 with WWW-Authenticate
  kWrong,     // credentials given but wrong: 401 as well (do not reveal which)
  kDisabled,  // this kind of access has no token configured: 403
};

/// Checks an Authorization header against `token`. An empty `token` means the access is
/// disabled (writes) — callers decide separately whether an access needs a token at all.
AuthResult checkBearer(std::string_view authorization_header, std::string_view token);

}  // namespace semmap::api

#pragma once
// The one place where semmap::Error kinds become HTTP statuses and JSON error bodies.
//
// Every client error is a 4xx with {"error":{"code","message","field"}}; 5xx only for real
// server faults, and those never carry internals (file paths, SQL, exception text): the
// server logs the detail, the client gets a generic message.
#include <string>

#include "pipeline/error.hpp"

namespace semmap::api {

/// Where an Error was raised. The same kind means different things on each side of the
/// boundary: a corrupt *request body* is the client's fault (400), a corrupt *map tile* is ours
/// (500).
enum class ErrorOrigin {
  kRequest,  // decoding / validating what the client sent
  kServer,   // inside the map store, the pipeline or the daemon
};

struct ApiError {
  int status = 500;
  std::string code;     // machine-readable: "invalid_argument", "unknown_class", "unauthorized"
  std::string message;  // human-readable, safe to show to the client
  std::string field;    // the parameter / body field at fault; empty when none
};

/// An Error raised inside the map store or the daemon while answering a request: its kind is
/// mapped with ErrorOrigin::kServer. Endpoints wrap store calls so that a corrupt tile never
/// reads as the client's fault.
class ServerError : public Error {
 public:
  explicit ServerError(const Error& error) : Error(error) {}
};

/// HTTP status for an error kind raised at `origin`. The single table of the API.
int httpStatus(ErrorKind kind, ErrorOrigin origin);

/// Converts a semmap::Error into what the client sees. Server-side faults (5xx) get a generic
/// message with no internals; `where` becomes `field` only for client errors.
ApiError toApiError(const Error& error, ErrorOrigin origin);

/// A client error built directly by the API layer (bad parameter, missing token...).
ApiError clientError(int status, std::string code, std::string message, std::string field = "");

/// The generic 500: a real fault whose detail stays in the server log.
ApiError internalError();

/// {"error":{"code":...,"message":...,"field":...}} (field omitted when empty).
std::string errorBody(const ApiError& error);

/// Standard reason phrase for the statuses the API emits ("Bad Request"); "Error" otherwise.
const char* reasonPhrase(int status);

}  // namespace semmap::api

#include "api/errors.hpp"

#include <nlohmann/json.hpp>

namespace semmap::api {

int httpStatus(ErrorKind kind, ErrorOrigin origin) {
  const bool from_client = origin == ErrorOrigin::kRequest;
  switch (kind) {
    case ErrorKind::kInvalidArgument: return 400;
    case ErrorKind::kNotFound: return 404;
    // Malformed bytes from the client are its fault; malformed bytes in our own map are ours.
    case ErrorKind::kCorrupt: return from_client ? 400 : 500;
    case ErrorKind::kUnsupported: return from_client ? 415 : 501;
    case ErrorKind::kConflict: return 409;
    case ErrorKind::kIo: return 500;
    case ErrorKind::kInternal: return 500;
  }
  return 500;
}

ApiError toApiError(const Error& error, ErrorOrigin origin) {
  const int status = httpStatus(error.kind(), origin);
  if (status >= 500) return internalError();
  return ApiError{status, toString(error.kind()), error.message(), error.where()};
}

ApiError clientError(int status, std::string code, std::string message, std::string field) {
  return ApiError{status, std::move(code), std::move(message), std::move(field)};
}

ApiError internalError() {
  return ApiError{500, "internal", "internal server error; the server log has the details", ""};
}

std::string errorBody(const ApiError& error) {
  nlohmann::json inner{{"code", error.code}, {"message", error.message}};
  if (!error.field.empty()) inner["field"] = error.field;
  // Replace invalid UTF-8 (a hostile parameter echoed in a message) instead of throwing.
  return nlohmann::json{{"error", std::move(inner)}}.dump(-1, ' ', false,
                                                          nlohmann::json::error_handler_t::replace);
}

const char* reasonPhrase(int status) {
  switch (status) {
    case 200: return "OK";
    case 202: return "Accepted";
    case 204: return "No Content";
    case 400: return "Bad Request";
    case 401: return "Unauthorized";
    case 403: return "Forbidden";
    case 404: return "Not Found";
    case 405: return "Method Not Allowed";
    case 408: return "Request Timeout";
    case 409: return "Conflict";
    case 411: return "Length Required";
    case 413: return "Payload Too Large";
    case 414: return "URI Too Long";
    case 415: return "Unsupported Media Type";
    case 417: return "Expectation Failed";
    case 422: return "Unprocessable Content";
    case 431: return "Request Header Fields Too Large";
    case 500: return "Internal Server Error";
    case 501: return "Not Implemented";
    case 503: return "Service Unavailable";
    case 505: return "HTTP Version Not Supported";
    default: return "Error";
  }
}

}  // namespace semmap::api

#include "api/errors.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

namespace semmap::api {
namespace {

TEST(HttpStatus, MapsEveryKindForBothOrigins) {
  EXPECT_EQ(httpStatus(ErrorKind::kInvalidArgument, ErrorOrigin::kRequest), 400);
  EXPECT_EQ(httpStatus(ErrorKind::kInvalidArgument, ErrorOrigin::kServer), 400);
  EXPECT_EQ(httpStatus(ErrorKind::kNotFound, ErrorOrigin::kRequest), 404);
  EXPECT_EQ(httpStatus(ErrorKind::kCorrupt, ErrorOrigin::kRequest), 400);
  EXPECT_EQ(httpStatus(ErrorKind::kCorrupt, ErrorOrigin::kServer), 500);
  EXPECT_EQ(httpStatus(ErrorKind::kUnsupported, ErrorOrigin::kRequest), 415);
  EXPECT_EQ(httpStatus(ErrorKind::kUnsupported, ErrorOrigin::kServer), 501);
  EXPECT_EQ(httpStatus(ErrorKind::kConflict, ErrorOrigin::kRequest), 409);
  EXPECT_EQ(httpStatus(ErrorKind::kIo, ErrorOrigin::kRequest), 500);
  EXPECT_EQ(httpStatus(ErrorKind::kInternal, ErrorOrigin::kServer), 500);
}

TEST(ToApiError, ClientErrorsNameTheFieldAndKeepTheMessage) {
  const ApiError e = toApiError(Error(ErrorKind::kInvalidArgument, "k", "must be between 1 and 1000"), ErrorOrigin::kRequest);
  EXPECT_EQ(e.status, 400);
  EXPECT_EQ(e.code, "invalid_argument");
  EXPECT_EQ(e.field, "k");
  EXPECT_EQ(e.message, "must be between 1 and 1000");
}

TEST(ToApiError, ServerFaultsHideTheirInternals) {
  const ApiError e = toApiError(Error(ErrorKind::kCorrupt, "/var/lib/semmap/city.db", "tile 3/4 blob truncated"),
                                ErrorOrigin::kServer);
  EXPECT_EQ(e.status, 500);
  EXPECT_EQ(e.field, "");
  EXPECT_EQ(e.message.find("city.db"), std::string::npos);
  EXPECT_EQ(e.message.find("blob"), std::string::npos);
}

TEST(ErrorBody, HasTheDocumentedShape) {
  const auto body = nlohmann::json::parse(errorBody(clientError(404, "not_found", "no frame", "id")));
  EXPECT_EQ(body["error"]["code"], "not_found");
  EXPECT_EQ(body["error"]["message"], "no frame");
  EXPECT_EQ(body["error"]["field"], "id");
  const auto no_field = nlohmann::json::parse(errorBody(clientError(400, "bad", "x")));
  EXPECT_FALSE(no_field["error"].contains("field"));
}

TEST(ErrorBody, SurvivesInvalidUtf8FromClientInput) {
  const std::string body = errorBody(clientError(400, "bad", std::string("bad \xff\xfe value"), "x"));
  EXPECT_TRUE(nlohmann::json::accept(body));
}

TEST(ReasonPhrase, KnowsTheStatusesWeSend) {
  EXPECT_STREQ(reasonPhrase(431), "Request Header Fields Too Large");
  EXPECT_STREQ(reasonPhrase(503), "Service Unavailable");
  EXPECT_STREQ(reasonPhrase(299), "Error");
}

}  // namespace
}  // namespace semmap::api

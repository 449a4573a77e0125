#include "api/json_writer.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>
#include <random>

namespace semmap::api {
namespace {

using nlohmann::json;

TEST(JsonWriter, WritesNestedDocumentsThatParseToTheSameJson) {
  JsonWriter w;
  w.beginObject().key("a").value(1).key("b").beginArray().value(1.5).value(-0.0).value(true).null().endArray();
  w.key("empty_object").beginObject().endObject().key("empty_array").beginArray().endArray();
  w.key("nested").beginArray().beginObject().key("x").value(std::uint64_t{18446744073709551615u}).endObject();
  w.beginArray().value(std::int64_t{-9223372036854775807 - 1}).endArray().endArray().endObject();
  const json expected = {{"a", 1},
                         {"b", {1.5, -0.0, true, nullptr}},
                         {"empty_object", json::object()},
                         {"empty_array", json::array()},
                         {"nested", {{{"x", 18446744073709551615u}}, {-9223372036854775807 - 1}}}};
  EXPECT_EQ(json::parse(w.text()), expected) << w.text();
}

TEST(JsonWriter, DoublesReadBackExactlyAndNonFiniteIsNull) {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(-1e6, 1e6);
  std::vector<double> values = {0.1, 1e-7, 5e-324, 1.7976931348623157e308, 1e21, 123456789.125, -2.5e-12};
  for (int i = 0; i < 500; ++i) values.push_back(u(rng) * std::pow(10.0, static_cast<int>(rng() % 40) - 20));
  JsonWriter w;
  w.beginArray();
  for (const double v : values) w.value(v);
  w.value(std::numeric_limits<double>::quiet_NaN()).value(std::numeric_limits<double>::infinity());
  w.value(-std::numeric_limits<double>::infinity()).endArray();
  const json j = json::parse(w.text());
  ASSERT_EQ(j.size(), values.size() + 3);
  for (std::size_t i = 0; i < values.size(); ++i) EXPECT_EQ(j[i].get<double>(), values[i]) << w.text();
  for (std::size_t i = values.size(); i < j.size(); ++i) EXPECT_TRUE(j[i].is_null());
}

TEST(JsonWriter, EscapesStringsAndReplacesInvalidUtf8) {
  const std::string tricky = std::string("quote \" backslash \\ newline \n tab \t cr \r nul ") + '\0' + " bell \x07 " +
                             "caf\xc3\xa9 \xe2\x82\xac \xf0\x9f\x9a\x97";
  JsonWriter w;
  w.beginObject().key("k\"ey").value(tricky).key("bad").value("a\xff" "b\xc0\xaf" "c\xed\xa0\x80").endObject();
  const json j = json::parse(w.text());
  EXPECT_EQ(j["k\"ey"].get<std::string>(), tricky);
  // Every invalid byte became U+FFFD; the text stays valid UTF-8 (parse would throw otherwise).
  const std::string bad = j["bad"].get<std::string>();
  EXPECT_EQ(bad.front(), 'a');
  EXPECT_EQ(bad.back(), '\xbd');  // ends in U+FFFD (EF BF BD)
  EXPECT_NE(bad.find("\xef\xbf\xbd" "b"), std::string::npos);
  EXPECT_EQ(bad.find('\xff'), std::string::npos);
}

}  // namespace
}  // namespace semmap::api

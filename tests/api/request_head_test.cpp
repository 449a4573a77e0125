#include "api/request_head.hpp"

#include <gtest/gtest.h>

namespace semmap::api {
namespace {

const HeadLimits kLimits{};

HeadCheck check(const std::string& head) { return checkHead(head, kLimits); }

int rejectedStatus(const std::string& head) {
  const HeadCheck c = check(head);
  return c.rejection ? c.rejection->status : 0;
}

TEST(ScanHead, FindsTheEndOfACompleteHead) {
  const std::string head = "GET /v1/health HTTP/1.1\r\nHost: a\r\n\r\n";
  const HeadScan s = scanHead(head + "GET /next", kLimits);
  EXPECT_EQ(s.state, HeadScanState::kComplete);
  EXPECT_EQ(s.head_bytes, head.size());
}

TEST(ScanHead, WaitsForMoreOnPartialInput) {
  EXPECT_EQ(scanHead("GET /v1/health HTTP/1.1\r\nHost: a\r\n", kLimits).state, HeadScanState::kIncomplete);
  EXPECT_EQ(scanHead("GET /v1/hea", kLimits).state, HeadScanState::kIncomplete);
  EXPECT_EQ(scanHead("", kLimits).state, HeadScanState::kIncomplete);
}

TEST(ScanHead, RefusesAnEndlessRequestLineBeforeItEnds) {
  const HeadScan s = scanHead("GET /" + std::string(kLimits.max_request_line_bytes, 'a'), kLimits);
  EXPECT_EQ(s.state, HeadScanState::kRejected);
  EXPECT_EQ(s.rejection.status, 414);
}

TEST(ScanHead, RefusesAnEndlessHeaderLine) {
  const HeadScan s = scanHead("GET / HTTP/1.1\r\nX-A: " + std::string(kLimits.max_header_line_bytes, 'b'), kLimits);
  EXPECT_EQ(s.state, HeadScanState::kRejected);
  EXPECT_EQ(s.rejection.status, 431);
  EXPECT_EQ(s.rejection.reason, "header_too_long");
}

TEST(ScanHead, RefusesTooManyHeaders) {
  std::string head = "GET / HTTP/1.1\r\n";
  for (std::size_t i = 0; i <= kLimits.max_header_count; ++i) head += "X-" + std::to_string(i) + ": v\r\n";
  const HeadScan s = scanHead(head, kLimits);
  EXPECT_EQ(s.state, HeadScanState::kRejected);
  EXPECT_EQ(s.rejection.reason, "too_many_headers");
}

TEST(ScanHead, RefusesAHeadLargerThanTheLimit) {
  HeadLimits small = kLimits;
  small.max_head_bytes = 8192;
  std::string head = "GET / HTTP/1.1\r\n";
  for (int i = 0; i < 40; ++i) head += "X-" + std::to_string(i) + ": " + std::string(300, 'v') + "\r\n";
  EXPECT_EQ(scanHead(head, small).rejection.reason, "head_too_large");
}

TEST(ScanHead, RefusesBareLineFeeds) {
  EXPECT_EQ(scanHead("GET / HTTP/1.1\nHost: a\n\n", kLimits).rejection.reason, "bare_lf");
}

TEST(CheckHead, AcceptsOrdinaryRequestsAndRebuildsThem) {
  const HeadCheck c = check("GET /v1/nearest?class=tarmac&x=1&y=2 HTTP/1.1\r\nHost: localhost\r\nAccept:  */*  \r\n\r\n");
  ASSERT_FALSE(c.rejection) << c.rejection->message;
  EXPECT_EQ(c.head.method, "GET");
  EXPECT_EQ(c.head.target, "/v1/nearest?class=tarmac&x=1&y=2");
  EXPECT_EQ(c.sanitized, "GET /v1/nearest?class=tarmac&x=1&y=2 HTTP/1.1\r\nHost: localhost\r\nAccept: */*\r\n\r\n");
}

TEST(CheckHead, RefusesAQueryValueHoldingARawEquals) {
  // httplib would keep the last piece: class=tarmac=garbage=vehicle would answer for vehicle.
  for (const char* target : {"/v1/nearest?class=tarmac=garbage=vehicle&x=0&y=0", "/v1/nearest?class=tarmac&x=nan=5&y=0",
                             "/v1/nearest?x==1"}) {
    const HeadCheck c = check(std::string("GET ") + target + " HTTP/1.1\r\nHost: a\r\n\r\n");
    ASSERT_TRUE(c.rejection) << target;
    EXPECT_EQ(c.rejection->status, 400) << target;
    EXPECT_EQ(c.rejection->reason, "bad_query") << target;
  }
  EXPECT_NE(check("GET /v1/nearest?class=tarmac=x HTTP/1.1\r\nHost: a\r\n\r\n").rejection->message.find("'class'"), std::string::npos);
  // Encoded, flags without values, empty pairs and no query at all pass.
  for (const char* target : {"/v1/nearest?class=tarmac%3Dx&x=0&y=0", "/v1/nearest?class=tarmac&&x=0&flag", "/v1/health", "/v1/health?"})
    EXPECT_EQ(rejectedStatus(std::string("GET ") + target + " HTTP/1.1\r\nHost: a\r\n\r\n"), 0) << target;
}

TEST(CheckHead, PostNeedsABoundedContentLength) {
  EXPECT_EQ(rejectedStatus("POST /v1/frames HTTP/1.1\r\nHost: a\r\n\r\n"), 411);
  EXPECT_EQ(rejectedStatus("POST /v1/frames HTTP/1.1\r\nContent-Length: " + std::to_string(kLimits.max_body_bytes + 1) +
                           "\r\n\r\n"),
            413);
  EXPECT_EQ(rejectedStatus("POST /v1/frames HTTP/1.1\r\nContent-Length: -1\r\n\r\n"), 400);
  EXPECT_EQ(rejectedStatus("POST /v1/frames HTTP/1.1\r\nContent-Length: 99999999999999999999999\r\n\r\n"), 400);
  EXPECT_EQ(rejectedStatus("POST /v1/frames HTTP/1.1\r\nContent-Length: 5\r\nContent-Length: 5\r\n\r\n"), 400);
  const HeadCheck ok = check("POST /v1/frames HTTP/1.1\r\nContent-Length: 12\r\n\r\n");
  ASSERT_FALSE(ok.rejection);
  EXPECT_EQ(ok.head.content_length, 12u);
}

TEST(CheckHead, RefusesChunkedAndCompressedBodies) {
  EXPECT_EQ(rejectedStatus("POST /v1/frames HTTP/1.1\r\nTransfer-Encoding: chunked\r\n\r\n"), 501);
  EXPECT_EQ(rejectedStatus("POST /v1/frames HTTP/1.1\r\nContent-Length: 4\r\nTransfer-Encoding: chunked\r\n\r\n"), 501);
  EXPECT_EQ(rejectedStatus("POST /v1/frames HTTP/1.1\r\nContent-Length: 4\r\nContent-Encoding: gzip\r\n\r\n"), 415);
  EXPECT_EQ(rejectedStatus("POST /v1/frames HTTP/1.1\r\nContent-Length: 4\r\ncontent-encoding: br\r\n\r\n"), 415);
  EXPECT_FALSE(check("POST /v1/frames HTTP/1.1\r\nContent-Length: 4\r\nContent-Encoding: identity\r\n\r\n").rejection);
}

TEST(CheckHead, RefusesReservedServerHeadersInAnyCase) {
  for (const char* name : {"REMOTE_ADDR", "remote_addr", "Remote_Port", "LOCAL_ADDR", "local_port"})
    EXPECT_EQ(rejectedStatus(std::string("GET / HTTP/1.1\r\n") + name + ": 10.0.0.1\r\n\r\n"), 400) << name;
}

TEST(CheckHead, DropsRangeHeaders) {
  const HeadCheck c = check("GET /v1/map HTTP/1.1\r\nRange: bytes=99999999999999999999-\r\nIf-Range: x\r\nHost: a\r\n\r\n");
  ASSERT_FALSE(c.rejection);
  EXPECT_EQ(c.sanitized, "GET /v1/map HTTP/1.1\r\nHost: a\r\n\r\n");
}

TEST(CheckHead, RefusesMalformedRequestLines) {
  EXPECT_EQ(rejectedStatus("GET  / HTTP/1.1\r\n\r\n"), 400);
  EXPECT_EQ(rejectedStatus("GET http://evil/ HTTP/1.1\r\n\r\n"), 400);
  EXPECT_EQ(rejectedStatus("GET / HTTP/2.0\r\n\r\n"), 505);
  EXPECT_EQ(rejectedStatus("GET / SPDY\r\n\r\n"), 400);
  EXPECT_EQ(rejectedStatus("DELETE /v1/map HTTP/1.1\r\n\r\n"), 501);
  EXPECT_EQ(rejectedStatus("G(T / HTTP/1.1\r\n\r\n"), 400);
  EXPECT_EQ(rejectedStatus("GET /a\x01z HTTP/1.1\r\n\r\n"), 400);
}

TEST(CheckHead, RefusesMalformedHeaders) {
  EXPECT_EQ(rejectedStatus("GET / HTTP/1.1\r\nHost : a\r\n\r\n"), 400);       // space before colon
  EXPECT_EQ(rejectedStatus("GET / HTTP/1.1\r\nHost: a\r\n folded\r\n\r\n"), 400);  // obs-fold
  EXPECT_EQ(rejectedStatus("GET / HTTP/1.1\r\nNoColon\r\n\r\n"), 400);
  EXPECT_EQ(rejectedStatus(std::string("GET / HTTP/1.1\r\nX: a") + '\0' + "b\r\n\r\n"), 400);
}

TEST(CheckHead, BodiesOnlyOnPost) {
  EXPECT_EQ(rejectedStatus("GET /v1/map HTTP/1.1\r\nContent-Length: 10\r\n\r\n"), 400);
  EXPECT_FALSE(check("GET /v1/map HTTP/1.1\r\nContent-Length: 0\r\n\r\n").rejection);
  EXPECT_EQ(rejectedStatus("GET /v1/map HTTP/1.1\r\nExpect: 100-continue\r\n\r\n"), 417);
  EXPECT_EQ(rejectedStatus("POST /v1/frames HTTP/1.1\r\nContent-Length: 3\r\nExpect: teapot\r\n\r\n"), 417);
  EXPECT_FALSE(check("POST /v1/frames HTTP/1.1\r\nContent-Length: 3\r\nExpect: 100-continue\r\n\r\n").rejection);
}

TEST(HeadLimits, ValidatesItself) {
  std::string why;
  EXPECT_TRUE(kLimits.isValid(&why));
  HeadLimits bad = kLimits;
  bad.max_header_count = 1;
  EXPECT_FALSE(bad.isValid(&why));
  EXPECT_NE(why.find("max_header_count"), std::string::npos);
}

}  // namespace
}  // namespace semmap::api

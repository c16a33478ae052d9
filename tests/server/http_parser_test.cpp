// The HTTP/1.1 request parser on bytes, without sockets: framing (RFC 9112),
// its limits, and what it refuses.
#include "server/http/target.h"
#include "server/http_parser.h"

#include <catch2/catch.hpp>
#include <limits>
#include <string>

using namespace deform::server::http;
using State = RequestParser::State;

namespace {

/// Feeds `bytes` in pieces of `piece` bytes until the request is complete,
/// refused, or the bytes run out; returns the bytes consumed.
std::size_t feedAll(RequestParser& parser, std::string_view bytes,
                    std::size_t piece = std::numeric_limits<std::size_t>::max()) {
  std::size_t used = 0;
  while (used < bytes.size() && parser.state() != State::Complete &&
         parser.state() != State::Failed) {
    const std::string_view next = bytes.substr(used, std::min(piece, bytes.size() - used));
    const std::size_t n = parser.feed(next);
    used += n;
    if (n == 0) break;
  }
  return used;
}

/// The state after feeding the whole of `bytes`.
RequestParser parsed(std::string_view bytes, ParserLimits limits = {}) {
  RequestParser parser(limits);
  feedAll(parser, bytes);
  return parser;
}

/// The status a request is refused with (0 when it is not).
int refusal(std::string_view bytes, ParserLimits limits = {}) {
  const RequestParser parser = parsed(bytes, limits);
  return parser.state() == State::Failed ? parser.error().status : 0;
}

std::string post(const std::string& fields, const std::string& body = "") {
  return "POST /v1/shapes HTTP/1.1\r\nHost: x\r\n" + fields + "\r\n" + body;
}

}  // namespace

TEST_CASE("A GET head is parsed whole, however it is split", "[http_parser]") {
  const std::string request =
      "GET /v1/shapes?x=1 HTTP/1.1\r\nHost: example\r\nAccept:  application/json \r\n\r\n";
  for (const std::size_t piece : {std::size_t{1}, std::size_t{2}, std::size_t{7}, request.size()}) {
    INFO("pieces of " << piece);
    RequestParser parser;
    CHECK(feedAll(parser, request, piece) == request.size());
    REQUIRE(parser.state() == State::Complete);
    const RequestHead& head = parser.head();
    CHECK(head.method == "GET");
    CHECK(head.target == "/v1/shapes?x=1");
    CHECK(head.minorVersion == 1);
    CHECK(head.keepAlive);
    CHECK_FALSE(head.hasBody());
    CHECK(head.field("accept") == "application/json");
    CHECK(head.field("HOST") == "example");
    CHECK(parser.takeBody().empty());
  }
}

TEST_CASE("A Content-Length body is read to its length, and no further", "[http_parser]") {
  const std::string request = post("Content-Length: 5\r\n", "hello") + "GET / HTTP/1.1\r\n";
  for (const std::size_t piece : {std::size_t{1}, std::size_t{4}, request.size()}) {
    RequestParser parser;
    const std::size_t used = feedAll(parser, request, piece);
    REQUIRE(parser.state() == State::Complete);
    CHECK(used == request.size() - std::string("GET / HTTP/1.1\r\n").size());
    CHECK(parser.takeBody() == "hello");
  }
}

TEST_CASE("The parser stops after the head so that the caller can act before the body",
          "[http_parser]") {
  RequestParser parser;
  const std::string head = post("Content-Length: 3\r\nExpect: 100-continue\r\n");
  const std::string bytes = head + "abc";
  CHECK(parser.feed(bytes) == head.size());
  CHECK(parser.state() == State::Body);
  CHECK(parser.head().expectContinue);
  CHECK(parser.feed(std::string_view(bytes).substr(head.size())) == 3);
  CHECK(parser.state() == State::Complete);
}

TEST_CASE("A request without Content-Length or Transfer-Encoding has no body", "[http_parser]") {
  RequestParser parser;
  const std::string head = post("");
  CHECK(parser.feed(head + "{}") == head.size());
  CHECK(parser.state() == State::Complete);
  CHECK(parser.takeBody().empty());
}

TEST_CASE("Content-Length must be plain decimal digits", "[http_parser]") {
  for (const char* value : {"-1", "+5", "5 5", "5,5", "1e20", "0x5", "5.0", "", " "}) {
    INFO("Content-Length: " << value);
    CHECK(refusal(post(std::string("Content-Length: ") + value + "\r\n", "hello")) == 400);
  }
  CHECK(refusal(post("Content-Length: 005\r\n", "hello")) == 0);
}

TEST_CASE("A Content-Length over the limit is refused with 413 at the end of the head",
          "[http_parser]") {
  ParserLimits limits;
  limits.maxBodyBytes = 100;
  for (const char* value : {"101", "18446744073709551615", "18446744073709551616",
                            "99999999999999999999999999999999"}) {
    INFO("Content-Length: " << value);
    RequestParser parser(limits);
    const std::string head = post(std::string("Content-Length: ") + value + "\r\n");
    CHECK(parser.feed(head) == head.size());  // no body needed to know
    CHECK(parser.state() == State::Failed);
    CHECK(parser.error().status == 413);
  }
  CHECK(refusal(post("Content-Length: 100\r\n", std::string(100, 'x')), limits) == 0);
}

TEST_CASE("Two Content-Length fields, or Content-Length with Transfer-Encoding, are 400",
          "[http_parser]") {
  CHECK(refusal(post("Content-Length: 5\r\nContent-Length: 6\r\n", "hello!")) == 400);
  CHECK(refusal(post("Content-Length: 5\r\nContent-Length: 5\r\n", "hello")) == 400);
  CHECK(refusal(post("Content-Length: 5\r\nTransfer-Encoding: chunked\r\n", "0\r\n\r\n")) == 400);
  CHECK(refusal(post("Transfer-Encoding: chunked\r\nContent-Length: 5\r\n", "0\r\n\r\n")) == 400);
}

TEST_CASE("A transfer coding other than chunked is 501; chunked not alone or last is 400",
          "[http_parser]") {
  CHECK(refusal(post("Transfer-Encoding: gzip, chunked\r\n")) == 501);
  CHECK(refusal(post("Transfer-Encoding: gzip\r\nTransfer-Encoding: chunked\r\n")) == 501);
  CHECK(refusal(post("Transfer-Encoding: gzip\r\n")) == 501);
  CHECK(refusal(post("Transfer-Encoding: identity\r\n")) == 501);
  CHECK(refusal(post("Transfer-Encoding: chunked, chunked\r\n")) == 400);
  CHECK(refusal(post("Transfer-Encoding: ,\r\n")) == 400);
  CHECK(refusal("POST / HTTP/1.0\r\nTransfer-Encoding: chunked\r\n\r\n0\r\n\r\n") == 400);
  CHECK(refusal(post("Transfer-Encoding: Chunked\r\n", "0\r\n\r\n")) == 0);
}

TEST_CASE("A chunked body is decoded, with extensions and trailers", "[http_parser]") {
  const std::string body =
      "5\r\nhello\r\n"
      "6;name=value;quoted=\"a \\\"b\\\" c\" ; flag\r\n world\r\n"
      "000A\r\n, chunked\n\r\n"
      "0;last\r\nX-Checksum: 1234\r\nX-Other: y\r\n\r\n";
  const std::string request = post("Transfer-Encoding: chunked\r\n", body) + "NEXT";
  for (const std::size_t piece : {std::size_t{1}, std::size_t{3}, request.size()}) {
    INFO("pieces of " << piece);
    RequestParser parser;
    CHECK(feedAll(parser, request, piece) == request.size() - 4);
    REQUIRE(parser.state() == State::Complete);
    CHECK(parser.head().chunked);
    CHECK(parser.takeBody() == "hello world, chunked\n");
    // Trailer fields are not headers.
    CHECK(parser.head().field("X-Checksum").empty());
  }
}

TEST_CASE("Malformed chunk framing is 400", "[http_parser]") {
  for (const char* body :
       {"g\r\nabc\r\n0\r\n\r\n", "\r\n", "-1\r\n", "0x5\r\nhello\r\n0\r\n\r\n",
        "5 x\r\nhello\r\n0\r\n\r\n", "5;\r\nhello\r\n0\r\n\r\n", "5;a=\"open\r\nhello\r\n0\r\n\r\n",
        "5\r\nhelloXY0\r\n\r\n", "5\r\nhello\n0\r\n\r\n", "5\nhello\r\n0\r\n\r\n",
        "0\r\nBad Trailer\r\n\r\n", "0\r\n folded: x\r\n\r\n"}) {
    INFO("body: " << body);
    CHECK(refusal(post("Transfer-Encoding: chunked\r\n", body)) == 400);
  }
  ParserLimits limits;
  limits.maxChunkLineBytes = 64;
  CHECK(refusal(post("Transfer-Encoding: chunked\r\n", "1;" + std::string(100, 'a') + "\r\n"),
                limits) == 400);
}

TEST_CASE("A chunked body is refused with 413 as soon as a chunk would pass the limit",
          "[http_parser]") {
  ParserLimits limits;
  limits.maxBodyBytes = 1000;
  SECTION("one chunk announced too large, before its data") {
    RequestParser parser(limits);
    const std::string head = post("Transfer-Encoding: chunked\r\n");
    const std::string bytes = head + "3e9\r\n" + std::string(1001, 'x');
    const std::size_t used = feedAll(parser, bytes);
    CHECK(parser.state() == State::Failed);
    CHECK(parser.error().status == 413);
    CHECK(used == head.size() + 5);
  }
  SECTION("a chunk size with more digits than any number") {
    CHECK(refusal(post("Transfer-Encoding: chunked\r\n", "ffffffffffffffffffffffff\r\n"), limits) ==
          413);
  }
  SECTION("many small chunks adding up") {
    std::string body;
    for (int k = 0; k < 200; ++k) body += "a\r\n0123456789\r\n";
    RequestParser parser(limits);
    const std::size_t used = feedAll(parser, post("Transfer-Encoding: chunked\r\n", body));
    CHECK(parser.state() == State::Failed);
    CHECK(parser.error().status == 413);
    CHECK(used < post("Transfer-Encoding: chunked\r\n").size() + 101 * 15);
  }
  SECTION("exactly the limit is accepted") {
    const std::string body = "3e8\r\n" + std::string(1000, 'x') + "\r\n0\r\n\r\n";
    const RequestParser parser = parsed(post("Transfer-Encoding: chunked\r\n", body), limits);
    CHECK(parser.state() == State::Complete);
  }
}

TEST_CASE("A head past the byte or field limit is 431; a long request line is 414",
          "[http_parser]") {
  ParserLimits limits;
  limits.maxHeadBytes = 4096;
  limits.maxHeaderFields = 10;
  limits.maxRequestLineBytes = 1024;
  std::string many;
  for (int k = 0; k < 11; ++k) many += "X-F" + std::to_string(k) + ": v\r\n";
  CHECK(refusal(post(many), limits) == 431);
  CHECK(refusal(post("X-Big: " + std::string(5000, 'a') + "\r\n"), limits) == 431);
  CHECK(refusal("GET /" + std::string(2000, 'a') + " HTTP/1.1\r\nHost: x\r\n\r\n", limits) == 414);
  // Refused while the head still arrives: a head without end costs at most the limit.
  RequestParser parser(limits);
  const std::string endless = "GET / HTTP/1.1\r\n" + std::string(100'000, 'a');
  CHECK(feedAll(parser, endless, 1000) <= 4096 + 1000);
  CHECK(parser.state() == State::Failed);
  CHECK(parser.error().status == 431);
  // A trailer section has the same limit.
  CHECK(refusal(post("Transfer-Encoding: chunked\r\n",
                     "0\r\nX-T: " + std::string(5000, 'a') + "\r\n\r\n"),
                limits) == 431);
}

TEST_CASE("Obs-fold, bare LF, bare CR and malformed fields are 400", "[http_parser]") {
  CHECK(refusal(post("X-A: one\r\n  two\r\n")) == 400);
  CHECK(refusal(post("X-A: one\r\n\ttwo\r\n")) == 400);
  CHECK(refusal("GET / HTTP/1.1\nHost: x\n\n") == 400);
  CHECK(refusal("GET / HTTP/1.1\r\nHost: x\n\r\n") == 400);
  CHECK(refusal("GET / HTTP/1.1\r\nHost: x\rY: z\r\n\r\n") == 400);
  CHECK(refusal(post("X-A : v\r\n")) == 400);
  CHECK(refusal(post(": v\r\n")) == 400);
  CHECK(refusal(post("No colon\r\n")) == 400);
  CHECK(refusal(post(std::string("X-A: a\x01") + "b\r\n")) == 400);
  CHECK(refusal(post(std::string("X-A: a\0b\r\n", 10))) == 400);
  CHECK(refusal(post("X-A: caf\xc3\xa9\r\n")) == 0);  // obs-text is allowed
}

TEST_CASE("The request line is method SP target SP HTTP/1.x", "[http_parser]") {
  CHECK(refusal("GET / HTTP/2.0\r\nHost: x\r\n\r\n") == 505);
  CHECK(refusal("GET / HTTP/1.1 \r\nHost: x\r\n\r\n") == 400);
  CHECK(refusal("GET  / HTTP/1.1\r\nHost: x\r\n\r\n") == 400);
  CHECK(refusal("GET / http/1.1\r\nHost: x\r\n\r\n") == 400);
  CHECK(refusal("GET / HTTP/1\r\nHost: x\r\n\r\n") == 400);
  CHECK(refusal("G(T / HTTP/1.1\r\nHost: x\r\n\r\n") == 400);
  CHECK(refusal("GET relative HTTP/1.1\r\nHost: x\r\n\r\n") == 400);
  CHECK(refusal("GET * HTTP/1.1\r\nHost: x\r\n\r\n") == 400);
  CHECK(refusal("OPTIONS * HTTP/1.1\r\nHost: x\r\n\r\n") == 0);
  CHECK(refusal("GET http://example.com/a?b HTTP/1.1\r\nHost: x\r\n\r\n") == 0);
  // Empty lines before a request line are skipped (RFC 9112 §2.2).
  const RequestParser parser = parsed("\r\n\r\nGET / HTTP/1.1\r\nHost: x\r\n\r\n");
  CHECK(parser.state() == State::Complete);
}

TEST_CASE("Host is required in HTTP/1.1; singleton fields may not repeat", "[http_parser]") {
  CHECK(refusal("GET / HTTP/1.1\r\n\r\n") == 400);
  CHECK(refusal("GET / HTTP/1.0\r\n\r\n") == 0);
  CHECK(refusal("GET / HTTP/1.1\r\nHost: a\r\nHost: b\r\n\r\n") == 400);
  CHECK(refusal(post("Authorization: Bearer a\r\nAuthorization: Bearer b\r\n")) == 400);
  CHECK(refusal(post("Content-Type: a/b\r\ncontent-type: a/b\r\n")) == 400);
  CHECK(refusal(post("Accept: a/b\r\nAccept: c/d\r\n")) == 0);
}

TEST_CASE("Keep-alive is HTTP/1.1's default and HTTP/1.0's on request", "[http_parser]") {
  CHECK(parsed("GET / HTTP/1.1\r\nHost: x\r\n\r\n").head().keepAlive);
  CHECK_FALSE(parsed("GET / HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n").head().keepAlive);
  CHECK_FALSE(parsed("GET / HTTP/1.0\r\n\r\n").head().keepAlive);
  CHECK(parsed("GET / HTTP/1.0\r\nConnection: Keep-Alive\r\n\r\n").head().keepAlive);
  CHECK(parsed("GET / HTTP/1.0\r\nConnection: keep-alive\r\n\r\n").head().minorVersion == 0);
}

TEST_CASE("Expect: 100-continue is flagged; other expectations are 417", "[http_parser]") {
  CHECK(parsed(post("Expect: 100-Continue\r\nContent-Length: 1\r\n", "x")).head().expectContinue);
  CHECK(refusal(post("Expect: something-else\r\n")) == 417);
  // Ignored in HTTP/1.0 (RFC 9110 §10.1.1).
  CHECK_FALSE(parsed("POST / HTTP/1.0\r\nExpect: 100-continue\r\nContent-Length: 1\r\n\r\nx")
                  .head()
                  .expectContinue);
}

TEST_CASE("Pipelined requests are parsed one after the other", "[http_parser]") {
  const std::string first = post("Content-Length: 2\r\n", "{}");
  const std::string second = "GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n";
  const std::string third = post("Transfer-Encoding: chunked\r\n", "2\r\n[]\r\n0\r\n\r\n");
  const std::string stream = first + second + third;
  RequestParser parser;
  std::size_t at = feedAll(parser, stream);
  REQUIRE(parser.state() == State::Complete);
  CHECK(at == first.size());
  CHECK(parser.takeBody() == "{}");
  parser.reset();
  CHECK_FALSE(parser.started());
  at += feedAll(parser, std::string_view(stream).substr(at));
  REQUIRE(parser.state() == State::Complete);
  CHECK(parser.head().target == "/healthz");
  parser.reset();
  at += feedAll(parser, std::string_view(stream).substr(at));
  REQUIRE(parser.state() == State::Complete);
  CHECK(parser.takeBody() == "[]");
  CHECK(at == stream.size());
}

TEST_CASE("A refused request consumes nothing more", "[http_parser]") {
  RequestParser parser;
  feedAll(parser, post("Content-Length: x\r\n"));
  REQUIRE(parser.state() == State::Failed);
  CHECK(parser.feed("more bytes") == 0);
  parser.reset();
  CHECK(parser.state() == State::Head);
}

TEST_CASE("Targets decode to a path and a query", "[http_parser]") {
  CHECK(targetPath("/a%20b+c/%7Ex?q=1") == "/a b+c/~x");
  CHECK(targetPath("/bad%zz%2") == "/bad%zz%2");
  CHECK(targetPath("http://example.com/p/q?x") == "/p/q");
  CHECK(targetPath("HTTPS://example.com") == "/");
  CHECK(targetPath("*") == "*");
  CHECK_FALSE(targetPath("relative/path").has_value());
  CHECK_FALSE(targetPath("ftp://example.com/").has_value());
  CHECK(targetQuery("/p?a=1&b=2") == "a=1&b=2");
  CHECK(targetQuery("/p").empty());
  const auto query = parseQuery("name=a+b%21&flag&&empty=&x=1=2");
  REQUIRE(query.size() == 4);
  CHECK(query[0] == std::make_pair(std::string("name"), std::string("a b!")));
  CHECK(query[1] == std::make_pair(std::string("flag"), std::string()));
  CHECK(query[2] == std::make_pair(std::string("empty"), std::string()));
  CHECK(query[3] == std::make_pair(std::string("x"), std::string("1=2")));
}

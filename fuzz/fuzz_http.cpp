// libFuzzer target for the HTTP/1.1 request parser (server/http_parser.h)
// and the multipart/form-data splitter (server/multipart.h).
//
// The first byte sets how the rest, a stream of pipelined requests, is cut
// into the pieces that reach the parser (1 to 256 bytes; 0: whole). The
// stream is parsed twice, cut that way and whole, and both must agree
// request by request: where each ends, its head, body and refusal. Beyond
// crashes and sanitizer reports, any broken invariant aborts:
//   - feed() consumes no more than it is given, and something while
//     reading;
//   - a body is never larger than the limit, and a Content-Length body has
//     exactly that length;
//   - a refusal has one of the parser's statuses and a message;
//   - the target of a parsed head decodes to a path;
//   - a multipart body either splits or throws MultipartError.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>
#include <string_view>
#include <vector>

#include "server/http/target.h"
#include "server/http_parser.h"
#include "server/multipart.h"

namespace {

using namespace deform::server;
using State = http::RequestParser::State;

/// What one request came to.
struct Outcome {
  /// Offset in the stream after a complete request (where a refusal is
  /// noticed depends on the pieces; that it is refused, and why, does not).
  std::size_t end = 0;
  State state = State::Head;
  int status = 0;
  std::string method, target, body;
  bool operator==(const Outcome& o) const {
    return end == o.end && state == o.state && status == o.status && method == o.method &&
           target == o.target && body == o.body;
  }
};

http::ParserLimits limits() {
  http::ParserLimits l;
  l.maxRequestLineBytes = 512;
  l.maxHeadBytes = 2048;
  l.maxHeaderFields = 16;
  l.maxBodyBytes = 4096;
  l.maxChunkLineBytes = 128;
  return l;
}

void check(bool condition) {
  if (!condition) std::abort();
}

void inspect(http::RequestParser& parser, Outcome& outcome) {
  outcome.state = parser.state();
  if (parser.state() == State::Failed) {
    const http::ParseError& error = parser.error();
    const int s = error.status;
    check(s == 400 || s == 413 || s == 414 || s == 417 || s == 431 || s == 501 || s == 505);
    check(!error.message.empty());
    outcome.status = s;
    return;
  }
  if (parser.state() != State::Complete) return;
  const http::RequestHead& head = parser.head();
  outcome.method = head.method;
  outcome.target = head.target;
  check(http::targetPath(head.target).has_value());
  (void)http::parseQuery(http::targetQuery(head.target));
  outcome.body = parser.takeBody();
  check(outcome.body.size() <= limits().maxBodyBytes);
  if (head.contentLength) check(outcome.body.size() == *head.contentLength);
  const std::string type = head.field("Content-Type");
  if (isMultipartFormData(type)) {
    try {
      const std::vector<FormPart> parts = parseMultipart(type, outcome.body);
      for (const FormPart& part : parts) check(part.content.size() <= outcome.body.size());
    } catch (const MultipartError&) {
    }
  }
}

/// Parses every request of `stream`, fed in pieces of `piece` bytes.
std::vector<Outcome> parseStream(std::string_view stream, std::size_t piece) {
  std::vector<Outcome> outcomes;
  http::RequestParser parser(limits());
  std::size_t at = 0;
  while (at < stream.size() && outcomes.size() < 64) {
    Outcome outcome;
    while (at < stream.size() && (parser.state() == State::Head || parser.state() == State::Body)) {
      const std::string_view next = stream.substr(at, std::min(piece, stream.size() - at));
      const std::size_t used = parser.feed(next);
      check(used <= next.size());
      check(used > 0 || parser.state() == State::Failed);
      at += used;
    }
    if (parser.state() == State::Complete) outcome.end = at;
    inspect(parser, outcome);
    outcomes.push_back(std::move(outcome));
    if (parser.state() != State::Complete) break;
    parser.reset();
  }
  return outcomes;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const std::size_t piece = data[0] == 0 ? size : data[0];
  const std::string_view stream(reinterpret_cast<const char*>(data) + 1, size - 1);
  const std::vector<Outcome> cut = parseStream(stream, piece);
  const std::vector<Outcome> whole = parseStream(stream, stream.size() + 1);
  check(cut == whole);
  return 0;
}

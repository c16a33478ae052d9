#pragma once
/// A strict, incremental HTTP/1.1 request parser (RFC 9112), without sockets.
///
/// Bytes are fed as they arrive, in pieces of any size; the parser keeps
/// what it needs of a line in progress and nothing else of the head, and
/// appends body bytes to the body as they come. It enforces the limits of
/// ParserLimits while reading, so that a request past one is refused as
/// soon as the limit is passed: a Content-Length over the body limit at the
/// end of the head, a chunked body when the chunk that would pass it is
/// announced, an oversized head as soon as it grows past the limit.
///
/// Anything ambiguous for message framing is an error, never guessed at:
/// two Content-Length fields, a Content-Length that is not 1*DIGIT ("+5",
/// "5 5", "-1", "1e20"), Content-Length together with Transfer-Encoding,
/// chunked not the final coding, a line folded with obs-fold, a line ended
/// by a bare LF or holding a bare CR, a chunk size that is not hex, a chunk
/// not followed by CRLF. An error carries the status to answer; after an
/// error the connection must be closed, since where the next request would
/// start is unknown.

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace deform::server::http {

struct ParserLimits {
  /// Longest request line ("GET /path HTTP/1.1", without CRLF); past it 414.
  std::size_t maxRequestLineBytes = 8 * 1024;
  /// Largest head (request line, fields, CRLFs), and likewise the largest
  /// trailer section of a chunked body; past it 431.
  std::size_t maxHeadBytes = 64 * 1024;
  /// Most header fields of a head (and of a trailer section); past it 431.
  std::size_t maxHeaderFields = 100;
  /// Largest body, counted as it arrives for a chunked one; past it 413.
  std::size_t maxBodyBytes = std::size_t{256} << 20;
  /// Longest chunk-size line with its extensions; past it 400.
  std::size_t maxChunkLineBytes = 4 * 1024;
};

/// Why a request was refused: the status to answer and a message for the
/// client. The connection is to be closed after answering.
struct ParseError {
  /// 400, 413, 414, 417, 431, 501 or 505.
  int status = 0;
  std::string message;
};

/// A request head as received, with what it says about framing.
struct RequestHead {
  std::string method;
  /// The request-target as sent ("/v1/shapes?name=a%20b").
  std::string target;
  /// 0 for HTTP/1.0, 1 for HTTP/1.1 (and later 1.x minors).
  int minorVersion = 1;
  /// The fields in order of arrival, names as sent, values without the
  /// surrounding whitespace.
  std::vector<std::pair<std::string, std::string>> fields;

  /// The body length when given by Content-Length.
  std::optional<std::uint64_t> contentLength;
  bool chunked = false;
  /// Whether the connection may carry another request after this one
  /// (HTTP/1.1 unless `Connection: close`; HTTP/1.0 only with
  /// `Connection: keep-alive`).
  bool keepAlive = true;
  /// `Expect: 100-continue` was sent.
  bool expectContinue = false;

  /// The value of the first field of that name (case-insensitive), or "".
  std::string field(std::string_view name) const;
  /// Whether the request has a body to read (Content-Length > 0 or chunked).
  bool hasBody() const { return chunked || (contentLength && *contentLength > 0); }
};

/// Parses one request at a time from a byte stream: feed() until state()
/// is Complete or Failed; take the body; reset() for the next request on
/// the same connection, then feed the bytes feed() left over.
class RequestParser {
 public:
  enum class State {
    /// Reading the head (nothing received yet, or part of it).
    Head,
    /// The head is complete (head() is valid); reading the body.
    Body,
    /// The whole request has been read.
    Complete,
    /// The request was refused: see error().
    Failed,
  };

  explicit RequestParser(ParserLimits limits = {});

  /// Consumes a prefix of `data` and returns its length. It stops right
  /// after the head (state Body, so that the caller can answer
  /// `Expect: 100-continue` or turn the request away before its body), at
  /// the end of the request (Complete), or at an error (Failed); once
  /// Complete or Failed it consumes nothing until reset().
  std::size_t feed(std::string_view data);

  State state() const { return state_; }
  /// Whether any byte of the current request has arrived (empty lines
  /// before a request line do not count).
  bool started() const { return started_; }
  /// Valid once the head is complete (state Body or Complete).
  const RequestHead& head() const { return head_; }
  const ParseError& error() const { return error_; }
  /// Body bytes received so far (the decoded data of a chunked body).
  std::size_t bodyBytes() const { return body_.size(); }
  /// Moves the body out (state Complete).
  std::string takeBody() { return std::move(body_); }
  /// Forgets the request, ready for the next one.
  void reset();

 private:
  enum class Step { RequestLine, Fields, LengthBody, ChunkSize, ChunkData, ChunkEnd, Trailer };

  /// Consumes up to a line's end; returns whether a whole line is in
  /// line_ (its CRLF removed). Fails on a bare LF or past `limit` bytes.
  bool takeLine(std::string_view data, std::size_t& used, std::size_t limit, int status,
                const char* what);
  void onRequestLine(const std::string& line);
  void onField(const std::string& line, bool trailer);
  void onHeadEnd();
  void onChunkSize(const std::string& line);
  void fail(int status, std::string message);

  ParserLimits limits_;
  State state_ = State::Head;
  Step step_ = Step::RequestLine;
  bool started_ = false;
  RequestHead head_;
  ParseError error_;
  std::string body_;
  /// The line in progress (request line, field, chunk size or trailer).
  std::string line_;
  /// Bytes of the head (or of the trailer section) so far.
  std::size_t sectionBytes_ = 0;
  std::size_t sectionFields_ = 0;
  /// Body bytes still to come: of a Content-Length body, or of the chunk.
  std::uint64_t remaining_ = 0;
  /// Bytes of the CRLF after a chunk's data seen so far.
  int chunkEndSeen_ = 0;
  /// Empty lines skipped before the request line.
  int emptyLines_ = 0;
};

}  // namespace deform::server::http

#include "server/http_parser.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <limits>

#include "server/http/ascii.h"
#include "server/http/target.h"

namespace deform::server::http {
namespace {

constexpr std::size_t npos = std::string::npos;

bool isTchar(unsigned char c) {
  if (std::isalnum(c)) return true;
  switch (c) {
    case '!':
    case '#':
    case '$':
    case '%':
    case '&':
    case '\'':
    case '*':
    case '+':
    case '-':
    case '.':
    case '^':
    case '_':
    case '`':
    case '|':
    case '~':
      return true;
    default:
      return false;
  }
}

bool isToken(std::string_view text) {
  return !text.empty() && std::all_of(text.begin(), text.end(), [](char c) {
    return isTchar(static_cast<unsigned char>(c));
  });
}

bool isWhitespace(char c) { return c == ' ' || c == '\t'; }

std::string_view trimmed(std::string_view text) {
  while (!text.empty() && isWhitespace(text.front())) text.remove_prefix(1);
  while (!text.empty() && isWhitespace(text.back())) text.remove_suffix(1);
  return text;
}

/// The elements of a comma-separated list field, trimmed and lowered;
/// empty elements (allowed by RFC 9110 §5.6.1) are dropped.
std::vector<std::string> listElements(std::string_view value) {
  std::vector<std::string> elements;
  while (true) {
    const std::size_t comma = value.find(',');
    const std::string_view element = trimmed(value.substr(0, comma));
    if (!element.empty()) elements.push_back(lowered(element));
    if (comma == npos) break;
    value.remove_prefix(comma + 1);
  }
  return elements;
}

/// Whether `text` is a valid chunk-ext: *( BWS ";" BWS ext-name [ BWS "=" BWS ext-val ] ).
bool validChunkExtensions(std::string_view text) {
  std::size_t i = 0;
  const auto skipSpace = [&] {
    while (i < text.size() && isWhitespace(text[i])) ++i;
  };
  const auto token = [&] {
    const std::size_t begin = i;
    while (i < text.size() && isTchar(static_cast<unsigned char>(text[i]))) ++i;
    return i > begin;
  };
  while (true) {
    skipSpace();
    if (i == text.size()) return true;
    if (text[i] != ';') return false;
    ++i;
    skipSpace();
    if (!token()) return false;
    skipSpace();
    if (i == text.size() || text[i] != '=') continue;
    ++i;
    skipSpace();
    if (i < text.size() && text[i] == '"') {
      ++i;
      bool closed = false;
      while (i < text.size()) {
        const auto c = static_cast<unsigned char>(text[i]);
        if (c == '"') {
          closed = true;
          ++i;
          break;
        }
        if (c == '\\') {
          if (++i == text.size()) return false;
        } else if ((c < 0x20 && c != '\t') || c == 0x7f) {
          return false;
        }
        ++i;
      }
      if (!closed) return false;
    } else if (!token()) {
      return false;
    }
  }
}

}  // namespace

std::string RequestHead::field(std::string_view name) const {
  for (const auto& [key, value] : fields)
    if (sameName(key, name)) return value;
  return {};
}

RequestParser::RequestParser(ParserLimits limits) : limits_(limits) {}

void RequestParser::reset() {
  state_ = State::Head;
  step_ = Step::RequestLine;
  started_ = false;
  head_ = {};
  error_ = {};
  body_.clear();
  line_.clear();
  sectionBytes_ = sectionFields_ = 0;
  remaining_ = 0;
  chunkEndSeen_ = 0;
  emptyLines_ = 0;
}

void RequestParser::fail(int status, std::string message) {
  state_ = State::Failed;
  error_ = {status, std::move(message)};
  line_.clear();
  body_.clear();
}

bool RequestParser::takeLine(std::string_view data, std::size_t& used, std::size_t limit,
                             int status, const char* what) {
  const bool counted =
      step_ == Step::RequestLine || step_ == Step::Fields || step_ == Step::Trailer;
  const std::size_t lf = data.find('\n', used);
  const std::size_t end = lf == npos ? data.size() : lf + 1;
  const std::size_t n = end - used;
  // The line's own limit first (CRLF not counted), then the section's.
  if (line_.size() + n > limit + 2) {
    fail(status, std::string(what) + " is longer than " + std::to_string(limit) + " bytes");
    return false;
  }
  if (counted && sectionBytes_ + n > limits_.maxHeadBytes) {
    fail(431, std::string(step_ == Step::Trailer ? "the trailer section" : "the request head") +
                  " is larger than " + std::to_string(limits_.maxHeadBytes) + " bytes");
    return false;
  }
  line_.append(data.data() + used, n);
  used = end;
  if (counted) sectionBytes_ += n;
  if (lf == npos) return false;
  line_.pop_back();
  if (line_.empty() || line_.back() != '\r') {
    fail(400, "a line ends with a bare LF instead of CRLF");
    return false;
  }
  line_.pop_back();
  if (line_.size() > limit) {
    fail(status, std::string(what) + " is longer than " + std::to_string(limit) + " bytes");
    return false;
  }
  if (line_.find('\r') != npos) {
    fail(400, "a line holds a bare CR");
    return false;
  }
  return true;
}

std::size_t RequestParser::feed(std::string_view data) {
  std::size_t used = 0;
  while (used < data.size() && (state_ == State::Head || state_ == State::Body)) {
    switch (step_) {
      case Step::RequestLine: {
        const bool whole =
            takeLine(data, used, limits_.maxRequestLineBytes, 414, "the request line");
        if (!line_.empty()) started_ = true;
        if (!whole) break;
        const std::string line = std::move(line_);
        line_.clear();
        onRequestLine(line);
        break;
      }
      case Step::Fields: {
        if (!takeLine(data, used, limits_.maxHeadBytes, 431, "a header field")) break;
        const std::string line = std::move(line_);
        line_.clear();
        if (line.empty()) {
          onHeadEnd();
          return used;
        }
        onField(line, false);
        break;
      }
      case Step::LengthBody: {
        const std::size_t n =
            static_cast<std::size_t>(std::min<std::uint64_t>(remaining_, data.size() - used));
        body_.append(data.data() + used, n);
        used += n;
        remaining_ -= n;
        if (remaining_ == 0) state_ = State::Complete;
        break;
      }
      case Step::ChunkSize: {
        if (!takeLine(data, used, limits_.maxChunkLineBytes, 400, "a chunk-size line")) break;
        const std::string line = std::move(line_);
        line_.clear();
        onChunkSize(line);
        break;
      }
      case Step::ChunkData: {
        const std::size_t n =
            static_cast<std::size_t>(std::min<std::uint64_t>(remaining_, data.size() - used));
        body_.append(data.data() + used, n);
        used += n;
        remaining_ -= n;
        if (remaining_ == 0) {
          step_ = Step::ChunkEnd;
          chunkEndSeen_ = 0;
        }
        break;
      }
      case Step::ChunkEnd: {
        const char expected = chunkEndSeen_ == 0 ? '\r' : '\n';
        if (data[used] != expected) {
          fail(400, "a chunk's data is not followed by CRLF");
          break;
        }
        ++used;
        if (++chunkEndSeen_ == 2) step_ = Step::ChunkSize;
        break;
      }
      case Step::Trailer: {
        if (!takeLine(data, used, limits_.maxHeadBytes, 431, "a trailer field")) break;
        const std::string line = std::move(line_);
        line_.clear();
        if (line.empty()) {
          state_ = State::Complete;
          break;
        }
        onField(line, true);
        break;
      }
    }
  }
  return used;
}

void RequestParser::onRequestLine(const std::string& line) {
  // RFC 9112 §2.2: empty lines before the request line are ignored (the
  // head's byte limit bounds them).
  if (line.empty()) {
    ++emptyLines_;
    return;
  }
  const std::size_t sp1 = line.find(' ');
  const std::size_t sp2 = sp1 == npos ? npos : line.find(' ', sp1 + 1);
  if (sp2 == npos || line.find(' ', sp2 + 1) != npos)
    return fail(400, "the request line is not `method SP target SP version`");
  const std::string_view view(line);
  const std::string_view method = view.substr(0, sp1);
  const std::string_view target = view.substr(sp1 + 1, sp2 - sp1 - 1);
  const std::string_view version = view.substr(sp2 + 1);
  if (!isToken(method)) return fail(400, "the method is not a token");
  if (target.empty() || std::any_of(target.begin(), target.end(), [](char c) {
        const auto u = static_cast<unsigned char>(c);
        return u <= 0x20 || u == 0x7f;
      }))
    return fail(400, "the request target is empty or holds a control character");
  if (version.size() != 8 || version.substr(0, 5) != "HTTP/" ||
      !std::isdigit(static_cast<unsigned char>(version[5])) || version[6] != '.' ||
      !std::isdigit(static_cast<unsigned char>(version[7])))
    return fail(400, "the HTTP version is malformed");
  if (version[5] != '1') return fail(505, "only HTTP/1.0 and HTTP/1.1 are supported");
  if (target == "*" ? method != "OPTIONS" : !targetPath(target))
    return fail(400, "the request target is not a path (origin-form) or an absolute URI");
  head_.method = std::string(method);
  head_.target = std::string(target);
  head_.minorVersion = version[7] == '0' ? 0 : 1;
  step_ = Step::Fields;
  sectionFields_ = 0;
}

void RequestParser::onField(const std::string& line, bool trailer) {
  if (isWhitespace(line.front()))
    return fail(400, "a field line is folded (obs-fold), which is not accepted");
  const std::size_t colon = line.find(':');
  if (colon == npos) return fail(400, "a field line has no colon");
  const std::string_view view(line);
  const std::string_view name = view.substr(0, colon);
  if (!isToken(name))
    return fail(400, "a field name is empty, or not a token (whitespace before the colon?)");
  const std::string_view value = trimmed(view.substr(colon + 1));
  for (const char c : value) {
    const auto u = static_cast<unsigned char>(c);
    if ((u < 0x20 && c != '\t') || u == 0x7f)
      return fail(400, "the value of " + std::string(name) + " holds a control character");
  }
  if (++sectionFields_ > limits_.maxHeaderFields)
    return fail(431, std::string(trailer ? "the trailer section" : "the request head") +
                         " has more than " + std::to_string(limits_.maxHeaderFields) + " fields");
  // Trailer fields are checked, then dropped: none is used, and none may
  // change the message's framing.
  if (!trailer) head_.fields.emplace_back(std::string(name), std::string(value));
}

void RequestParser::onHeadEnd() {
  // Fields a request may carry once: a second one is either an attack on
  // framing (Content-Length, Host) or makes the request ambiguous.
  static constexpr std::array<std::string_view, 4> singletons = {"Host", "Content-Length",
                                                                 "Content-Type", "Authorization"};
  for (const std::string_view name : singletons) {
    const auto count =
        std::count_if(head_.fields.begin(), head_.fields.end(),
                      [&](const auto& field) { return sameName(field.first, name); });
    if (count > 1)
      return fail(400, "the request has more than one " + std::string(name) + " field");
  }

  bool hasLength = false, hasCoding = false, hasHost = false, close = false, keepAlive = false;
  std::string length;
  std::vector<std::string> codings;
  for (const auto& [name, value] : head_.fields) {
    if (sameName(name, "Content-Length")) {
      hasLength = true;
      length = value;
    } else if (sameName(name, "Transfer-Encoding")) {
      hasCoding = true;
      for (std::string& coding : listElements(value))
        codings.push_back(coding.substr(0, coding.find(';')));
    } else if (sameName(name, "Host")) {
      hasHost = true;
    } else if (sameName(name, "Connection")) {
      for (const std::string& option : listElements(value)) {
        close = close || option == "close";
        keepAlive = keepAlive || option == "keep-alive";
      }
    } else if (sameName(name, "Expect")) {
      const std::string expectation = lowered(value);
      // RFC 9110 §10.1.1: a 100-continue of HTTP/1.0 is ignored.
      if (expectation == "100-continue") {
        head_.expectContinue = head_.minorVersion >= 1;
      } else if (!expectation.empty()) {
        return fail(417, "the expectation \"" + value + "\" is not supported");
      }
    }
  }
  if (head_.minorVersion >= 1 && !hasHost)
    return fail(400, "an HTTP/1.1 request needs a Host field");
  head_.keepAlive = head_.minorVersion >= 1 ? !close : keepAlive && !close;

  if (hasCoding) {
    // RFC 9112 §6.1: a request with both is to be refused (request smuggling).
    if (hasLength) return fail(400, "the request has both Content-Length and Transfer-Encoding");
    if (head_.minorVersion == 0) return fail(400, "Transfer-Encoding in an HTTP/1.0 request");
    for (const std::string& coding : codings)
      if (coding.empty() || !isToken(coding)) return fail(400, "Transfer-Encoding is malformed");
    for (const std::string& coding : codings)
      if (coding != "chunked")
        return fail(501, "the transfer coding \"" + coding + "\" is not supported (only chunked)");
    if (codings.size() != 1) return fail(400, "Transfer-Encoding names chunked more than once");
    head_.chunked = true;
    state_ = State::Body;
    step_ = Step::ChunkSize;
    return;
  }
  if (hasLength) {
    if (length.empty() ||
        !std::all_of(length.begin(), length.end(), [](char c) { return c >= '0' && c <= '9'; }))
      return fail(400, "Content-Length \"" + length + "\" is not a decimal number");
    // Saturates: any value past the limit is refused alike.
    std::uint64_t n = 0;
    for (const char c : length) {
      n = n * 10 + static_cast<std::uint64_t>(c - '0');
      if (n > limits_.maxBodyBytes) break;
    }
    if (n > limits_.maxBodyBytes)
      return fail(413, "the request body (Content-Length " + length +
                           ") exceeds the size limit of " + std::to_string(limits_.maxBodyBytes) +
                           " bytes");
    head_.contentLength = n;
    if (n > 0) {
      remaining_ = n;
      state_ = State::Body;
      step_ = Step::LengthBody;
      // Grown as the body comes, not to the announced length at once: a
      // client announcing 256 MiB and sending nothing costs nothing.
      body_.reserve(static_cast<std::size_t>(std::min<std::uint64_t>(n, 64 * 1024)));
      return;
    }
  }
  // RFC 9112 §6.3: neither field, no body.
  state_ = State::Complete;
}

void RequestParser::onChunkSize(const std::string& line) {
  std::size_t i = 0;
  std::uint64_t size = 0;
  while (i < line.size() && hexValue(line[i]) >= 0) {
    if (size > (std::numeric_limits<std::uint64_t>::max() >> 4) || size > limits_.maxBodyBytes)
      break;
    size = size * 16 + static_cast<std::uint64_t>(hexValue(line[i]));
    ++i;
  }
  if (i == 0) return fail(400, "a chunk size is not a hexadecimal number");
  const bool overflowed = i < line.size() && hexValue(line[i]) >= 0;
  if (!overflowed && !validChunkExtensions(std::string_view(line).substr(i)))
    return fail(400, "a chunk-size line is malformed");
  if (overflowed || size > limits_.maxBodyBytes - std::min(limits_.maxBodyBytes, body_.size()))
    return fail(413, "the chunked request body exceeds the size limit of " +
                         std::to_string(limits_.maxBodyBytes) + " bytes");
  if (size == 0) {
    step_ = Step::Trailer;
    sectionBytes_ = 0;
    sectionFields_ = 0;
    return;
  }
  remaining_ = size;
  step_ = Step::ChunkData;
}

}  // namespace deform::server::http

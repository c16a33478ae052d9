#include "server/multipart.h"

#include <algorithm>
#include <cctype>
#include <map>
#include <optional>

namespace deform::server {
namespace {

constexpr std::size_t npos = std::string_view::npos;

std::string lowered(std::string_view text) {
  std::string out(text);
  for (char& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

std::string_view trimmed(std::string_view text) {
  while (!text.empty() && (text.front() == ' ' || text.front() == '\t')) text.remove_prefix(1);
  while (!text.empty() && (text.back() == ' ' || text.back() == '\t')) text.remove_suffix(1);
  return text;
}

/// `value; name=token; other="quoted \"string\""` → the value (lowered) and
/// the parameters (names lowered, values unquoted).
struct HeaderValue {
  std::string value;
  std::map<std::string, std::string> parameters;
};

HeaderValue parseHeaderValue(std::string_view text) {
  HeaderValue out;
  std::size_t i = text.find(';');
  out.value = lowered(trimmed(text.substr(0, i)));
  while (i != npos && i < text.size()) {
    ++i;  // past ';'
    while (i < text.size() && (text[i] == ' ' || text[i] == '\t')) ++i;
    const std::size_t equals = text.find_first_of("=;", i);
    const std::string name = lowered(trimmed(text.substr(i, equals == npos ? npos : equals - i)));
    if (equals == npos || text[equals] == ';') {
      if (!name.empty()) out.parameters.emplace(name, "");
      i = equals;
      continue;
    }
    i = equals + 1;
    while (i < text.size() && (text[i] == ' ' || text[i] == '\t')) ++i;
    std::string value;
    if (i < text.size() && text[i] == '"') {
      ++i;
      bool closed = false;
      while (i < text.size()) {
        if (text[i] == '"') {
          closed = true;
          ++i;
          break;
        }
        if (text[i] == '\\' && i + 1 < text.size()) ++i;
        value += text[i++];
      }
      if (!closed) throw MultipartError("an unterminated quoted parameter value");
      i = text.find(';', i);
    } else {
      const std::size_t end = text.find(';', i);
      value = std::string(trimmed(text.substr(i, end == npos ? npos : end - i)));
      i = end;
    }
    if (!name.empty()) out.parameters.emplace(name, std::move(value));
  }
  return out;
}

/// The boundary of a multipart Content-Type (RFC 2046 §5.1.1: 1 to 70
/// characters, not ending in a space).
std::string boundaryOf(std::string_view contentType) {
  const HeaderValue type = parseHeaderValue(contentType);
  const auto it = type.parameters.find("boundary");
  if (it == type.parameters.end() || it->second.empty())
    throw MultipartError("the multipart Content-Type has no boundary parameter");
  const std::string& boundary = it->second;
  if (boundary.size() > 70 || boundary.back() == ' ')
    throw MultipartError("the multipart boundary is longer than 70 characters or ends in a space");
  return boundary;
}

FormPart parsePart(std::string_view headers, std::string_view content) {
  FormPart part;
  bool named = false;
  while (!headers.empty()) {
    const std::size_t end = headers.find("\r\n");
    const std::string_view line = headers.substr(0, end);
    headers.remove_prefix(end == npos ? headers.size() : end + 2);
    if (line.empty()) continue;
    const std::size_t colon = line.find(':');
    if (colon == npos || colon == 0) throw MultipartError("a part's header line has no name");
    const std::string name = lowered(trimmed(line.substr(0, colon)));
    const std::string_view value = trimmed(line.substr(colon + 1));
    if (name == "content-disposition") {
      const HeaderValue disposition = parseHeaderValue(value);
      if (disposition.value != "form-data")
        throw MultipartError("a part's Content-Disposition is not form-data");
      const auto partName = disposition.parameters.find("name");
      if (partName != disposition.parameters.end()) {
        part.name = partName->second;
        named = true;
      }
      const auto filename = disposition.parameters.find("filename");
      if (filename != disposition.parameters.end()) part.filename = filename->second;
    } else if (name == "content-type") {
      part.contentType = std::string(value);
    }
  }
  if (!named) throw MultipartError("a part has no Content-Disposition: form-data name");
  part.content = std::string(content);
  return part;
}

}  // namespace

bool isMultipartFormData(std::string_view contentType) {
  return lowered(trimmed(contentType.substr(0, contentType.find(';')))) == "multipart/form-data";
}

std::vector<FormPart> parseMultipart(std::string_view contentType, std::string_view body,
                                     std::size_t maxParts) {
  const std::string delimiter = "--" + boundaryOf(contentType);
  const std::string nextDelimiter = "\r\n" + delimiter;
  // The first delimiter opens the body or follows the preamble's CRLF.
  std::size_t at = 0;
  if (body.substr(0, delimiter.size()) != delimiter) {
    const std::size_t found = body.find(nextDelimiter);
    if (found == npos) throw MultipartError("the multipart body has no boundary delimiter");
    at = found + 2;
  }
  std::vector<FormPart> parts;
  while (true) {
    std::size_t p = at + delimiter.size();
    if (body.substr(p, 2) == "--") break;  // the close delimiter; the epilogue is ignored
    while (p < body.size() && (body[p] == ' ' || body[p] == '\t')) ++p;
    if (body.substr(p, 2) != "\r\n")
      throw MultipartError("a multipart boundary delimiter is not followed by CRLF");
    p += 2;
    std::size_t headersEnd, contentBegin;
    if (body.substr(p, 2) == "\r\n") {
      headersEnd = p;
      contentBegin = p + 2;
    } else {
      headersEnd = body.find("\r\n\r\n", p);
      if (headersEnd == npos) throw MultipartError("a part's headers do not end");
      contentBegin = headersEnd + 4;
    }
    const std::size_t contentEnd = body.find(nextDelimiter, contentBegin);
    if (contentEnd == npos)
      throw MultipartError("the multipart body ends before its close delimiter");
    if (parts.size() == maxParts)
      throw MultipartError("the multipart body has more than " + std::to_string(maxParts) +
                           " parts");
    parts.push_back(parsePart(body.substr(p, headersEnd - p),
                              body.substr(contentBegin, contentEnd - contentBegin)));
    at = contentEnd + 2;
  }
  std::stable_sort(parts.begin(), parts.end(),
                   [](const FormPart& a, const FormPart& b) { return a.name < b.name; });
  return parts;
}

}  // namespace deform::server

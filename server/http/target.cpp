#include "server/http/target.h"

#include "server/http/ascii.h"

namespace deform::server::http {
namespace {

constexpr std::size_t npos = std::string::npos;

}  // namespace

std::optional<std::string> targetPath(std::string_view target) {
  if (target == "*") return std::string(target);
  std::string_view path;
  if (!target.empty() && target.front() == '/') {
    path = target;
  } else {
    // absolute-form (RFC 9112 §3.2.2), which a server must accept.
    const std::size_t scheme = target.find("://");
    if (scheme == npos || scheme == 0) return std::nullopt;
    const std::string name = lowered(target.substr(0, scheme));
    if (name != "http" && name != "https") return std::nullopt;
    const std::string_view rest = target.substr(scheme + 3);
    const std::size_t slash = rest.find_first_of("/?");
    if (slash == npos || rest[slash] == '?') return std::string("/");
    path = rest.substr(slash);
  }
  return percentDecode(path.substr(0, path.find('?')), false);
}

std::string_view targetQuery(std::string_view target) {
  const std::size_t question = target.find('?');
  return question == npos ? std::string_view() : target.substr(question + 1);
}

std::string percentDecode(std::string_view text, bool plusAsSpace) {
  std::string out;
  out.reserve(text.size());
  for (std::size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (c == '%' && i + 2 < text.size() && hexValue(text[i + 1]) >= 0 &&
        hexValue(text[i + 2]) >= 0) {
      out += static_cast<char>(hexValue(text[i + 1]) * 16 + hexValue(text[i + 2]));
      i += 2;
    } else if (c == '+' && plusAsSpace) {
      out += ' ';
    } else {
      out += c;
    }
  }
  return out;
}

std::vector<std::pair<std::string, std::string>> parseQuery(std::string_view query) {
  std::vector<std::pair<std::string, std::string>> params;
  while (!query.empty()) {
    const std::size_t amp = query.find('&');
    const std::string_view piece = query.substr(0, amp);
    if (!piece.empty()) {
      const std::size_t equals = piece.find('=');
      params.emplace_back(
          percentDecode(piece.substr(0, equals), true),
          equals == npos ? std::string() : percentDecode(piece.substr(equals + 1), true));
    }
    if (amp == npos) break;
    query.remove_prefix(amp + 1);
  }
  return params;
}

}  // namespace deform::server::http

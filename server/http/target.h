#pragma once
/// The request-target of an HTTP request: its path and its query.

#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace deform::server::http {

/// The path of an origin-form or absolute-form request-target, without its
/// query, percent-decoded ('+' stays '+'); nothing when the target is
/// neither form (nor "*", returned as is).
std::optional<std::string> targetPath(std::string_view target);
/// The query of a request-target ("" when none), not decoded.
std::string_view targetQuery(std::string_view target);
/// Decodes %XX escapes (an escape that is not two hex digits stays as
/// sent); with `plusAsSpace`, '+' is a space, as in form-encoded queries.
std::string percentDecode(std::string_view text, bool plusAsSpace);
/// "a=1&b=x+y&c" → {a: "1", b: "x y", c: ""}, keys and values decoded.
std::vector<std::pair<std::string, std::string>> parseQuery(std::string_view query);

}  // namespace deform::server::http

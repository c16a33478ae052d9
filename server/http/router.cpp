#include "server/http/router.h"

#include <map>
#include <optional>
#include <utility>

#include "proto/errors.h"

namespace deform::server {

namespace {

/// "/v1/shapes/abc" → {"v1", "shapes", "abc"}; "/" → {""}. Empty segments
/// are kept, so "/v1/shapes/" does not match "/v1/shapes".
std::vector<std::string> splitPath(const std::string& path) {
  std::vector<std::string> segments;
  std::size_t begin = path.empty() || path.front() != '/' ? 0 : 1;
  while (true) {
    const std::size_t end = path.find('/', begin);
    segments.push_back(
        path.substr(begin, end == std::string::npos ? std::string::npos : end - begin));
    if (end == std::string::npos) break;
    begin = end + 1;
  }
  return segments;
}

/// A pattern segment "{name}" or "{name}suffix" ("{j}.png"): the name and
/// the literal suffix; nothing for a literal segment.
std::optional<std::pair<std::string, std::string>> parameterOf(const std::string& segment) {
  if (segment.size() < 3 || segment.front() != '{') return std::nullopt;
  const std::size_t close = segment.find('}');
  if (close == std::string::npos || close < 2) return std::nullopt;
  return std::make_pair(segment.substr(1, close - 1), segment.substr(close + 1));
}

bool matchRoute(const std::vector<std::string>& pattern, const std::vector<std::string>& path,
                std::map<std::string, std::string>& params) {
  if (pattern.size() != path.size()) return false;
  for (std::size_t i = 0; i < pattern.size(); ++i) {
    if (const auto parameter = parameterOf(pattern[i])) {
      const auto& [name, suffix] = *parameter;
      const std::string& segment = path[i];
      if (segment.size() <= suffix.size() ||
          segment.compare(segment.size() - suffix.size(), suffix.size(), suffix) != 0)
        return false;
      params[name] = segment.substr(0, segment.size() - suffix.size());
    } else if (pattern[i] != path[i]) {
      return false;
    }
  }
  return true;
}

}  // namespace

void Router::add(std::string method, const std::string& pattern, Handler handler) {
  routes_.push_back({std::move(method), splitPath(pattern), std::move(handler), pattern});
}

void Router::setFallback(Handler handler) { fallback_ = std::move(handler); }

void Router::setMiddleware(Middleware middleware) { middleware_ = std::move(middleware); }

Response Router::handle(Request request) const {
  if (!middleware_) return route(std::move(request));
  try {
    return middleware_(request, [this](const Request& r) { return route(r); });
  } catch (...) {
    return errorResponse(std::current_exception());
  }
}

Response Router::route(Request request) const {
  try {
    const std::vector<std::string> segments = splitPath(request.path);
    const std::string method = request.method == "HEAD" ? "GET" : request.method;
    std::string allowed;
    for (const Route& route : routes_) {
      std::map<std::string, std::string> params;
      if (!matchRoute(route.segments, segments, params)) continue;
      if (route.method == method) {
        request.pathParams = std::move(params);
        Response response = route.handler(request);
        response.route = route.pattern;
        return response;
      }
      if (allowed.find(route.method) == std::string::npos)
        allowed += (allowed.empty() ? "" : ", ") + route.method;
    }
    if (!allowed.empty()) {
      Response response = errorResponse(std::make_exception_ptr(proto::ApiError(
          405, "method_not_allowed",
          request.method + " is not allowed on " + request.path + "; allowed: " + allowed)));
      response.headers.emplace_back("Allow", allowed);
      return response;
    }
    if (fallback_ && method == "GET") {
      Response response = fallback_(request);
      response.route = "static";
      return response;
    }
    throw proto::notFound("no such path: " + request.path);
  } catch (...) {
    Response response = errorResponse(std::current_exception());
    response.route = matchedPattern(request);
    return response;
  }
}

std::string Router::matchedPattern(const Request& request) const {
  const std::vector<std::string> segments = splitPath(request.path);
  for (const Route& route : routes_) {
    std::map<std::string, std::string> params;
    if (matchRoute(route.segments, segments, params)) return route.pattern;
  }
  return request.method == "GET" || request.method == "HEAD" ? "static" : "unmatched";
}

}  // namespace deform::server

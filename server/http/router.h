#pragma once
/// Dispatch of requests to handlers by method and path pattern.

#include <functional>
#include <string>
#include <vector>

#include "server/http/message.h"

namespace deform::server {

/// Dispatches requests by method and path pattern.
///
/// Patterns are literal segments and `{name}` segments matching one
/// non-empty segment ("/v1/shapes/{id}/pins"); a parameter may be followed
/// by a literal suffix within its segment ("/weights/{j}.png" matches
/// "/weights/3.png" with j = "3", not "/weights/.png"). An unknown path gets 404, a
/// known path with another method 405 (with an Allow header), both in the
/// error shape; HEAD is served by the GET handler. Exceptions from handlers
/// become error responses (proto::describeError), so `handle` never throws.
class Router {
 public:
  void add(std::string method, const std::string& pattern, Handler handler);
  /// Called for GET/HEAD requests that match no route (static files); it may
  /// throw proto::ApiError 404.
  void setFallback(Handler handler);
  /// Wraps every request: the middleware gets the request and the routing
  /// as `next`, and may answer by itself (authorization, CORS preflight) or
  /// amend next's answer. Its exceptions become error responses too.
  using Middleware = std::function<Response(const Request&, const Handler& next)>;
  void setMiddleware(Middleware middleware);

  Response handle(Request request) const;

 private:
  struct Route {
    std::string method;
    std::vector<std::string> segments;
    Handler handler;
    std::string pattern;
  };
  Response route(Request request) const;
  /// The pattern of the first route matching the path (any method).
  std::string matchedPattern(const Request& request) const;

  std::vector<Route> routes_;
  Handler fallback_;
  Middleware middleware_;
};

}  // namespace deform::server

#pragma once
/// Who may call the API: the Host names answered, the pages (origins) that
/// may call it or change shapes, CORS, the API key, and whether shapes are
/// listed.

#include <string>

#include "server/app_options.h"
#include "server/http.h"

namespace deform::server {

class AccessGuard {
 public:
  /// Reads allowedHosts, loopbackOnly, corsOrigins, apiKey, listShapes and
  /// listShapesLocalOnly; `options` must outlive the guard.
  explicit AccessGuard(const AppOptions& options);

  /// Host, origin and authorization checks around `next`, with CORS headers
  /// on the answer for an allowed origin; answers a browser's preflight
  /// itself. Refusals are 403 (host, origin) or 401 (key) in the error shape.
  Response admit(const Request& request, const Handler& next) const;

  /// Whether GET /v1/shapes may list every session for this request.
  /// @throws proto::ApiError 403 forbidden when the server does not list
  ///         shapes, or lists them to its own machine and a proxy forwarded
  ///         the request
  void checkListing(const Request& request) const;

 private:
  /// Whether the request's Host is one this server answers to.
  bool hostAllowed(const Request& request) const;
  /// Whether the Authorization header carries the API key (always, without one).
  bool authorized(const Request& request) const;

  const AppOptions& options_;
};

/// Whether a proxy forwarded the request for a client that is not on this
/// machine (the last X-Forwarded-For entry, or Forwarded's last for=).
bool forwardedFromElsewhere(const Request& request);

}  // namespace deform::server

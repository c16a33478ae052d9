#include "server/api/guard.h"

#include <algorithm>

#include "proto/binary_reply.h"
#include "proto/errors.h"
#include "proto/json_text.h"
#include "server/config.h"
#include "server/http/negotiation.h"

namespace deform::server {

namespace {

/// "Host: example.com:8080" → "example.com"; "[::1]:8080" → "[::1]".
std::string hostName(const std::string& host) {
  if (!host.empty() && host.front() == '[') {
    const std::size_t close = host.find(']');
    return close == std::string::npos ? host : host.substr(0, close + 1);
  }
  return host.substr(0, host.find(':'));
}

/// "https://app.example.com:8443" → "app.example.com:8443".
std::string authorityOf(const std::string& origin) {
  const std::size_t scheme = origin.find("://");
  return lowercase(scheme == std::string::npos ? origin : origin.substr(scheme + 3));
}

Response refusal(int status, const std::string& code, const std::string& message) {
  return jsonResponse(status, proto::dumpJson(proto::errorBody(code, message)));
}

/// Whether the request may change state: a browser sends "simple" POSTs (no
/// Content-Type, a form) from any page without asking first.
bool changesState(const Request& request) {
  return request.method != "GET" && request.method != "HEAD" && request.method != "OPTIONS";
}

/// A browser's preflight: OPTIONS asking which method it may use.
bool isPreflight(const Request& request) {
  return request.method == "OPTIONS" && !request.header("Access-Control-Request-Method").empty();
}

/// The headers that let the page of `origin` read the answer.
Response withCors(Response response, const std::string& origin) {
  response.headers.emplace_back("Access-Control-Allow-Origin", origin);
  response.headers.emplace_back("Vary", "Origin");
  response.headers.emplace_back("Access-Control-Expose-Headers", proto::exposedReplyHeaders());
  return response;
}

Response preflightAnswer() {
  Response response;
  response.status = 204;
  response.headers = {{"Access-Control-Allow-Methods", "GET, POST, PUT, DELETE"},
                      {"Access-Control-Allow-Headers", "Authorization, Content-Type, Accept"},
                      {"Access-Control-Max-Age", "600"}};
  return response;
}

Response unauthorized(const Request& request) {
  Response response = refusal(401, "unauthorized",
                              request.header("Authorization").empty()
                                  ? "this server needs an API key: send Authorization: Bearer <key>"
                                  : "the API key is not valid");
  response.headers.emplace_back("WWW-Authenticate", "Bearer");
  return response;
}

}  // namespace

AccessGuard::AccessGuard(const AppOptions& options) : options_(options) {}

bool AccessGuard::hostAllowed(const Request& request) const {
  const std::string host = request.header("Host");
  if (host.empty()) return true;  // HTTP/1.0: no name a page could have used
  const std::string name = lowercase(hostName(host));
  if (!options_.allowedHosts.empty())
    return std::any_of(
        options_.allowedHosts.begin(), options_.allowedHosts.end(),
        [&](const std::string& allowed) { return allowed == "*" || lowercase(allowed) == name; });
  return !options_.loopbackOnly || isLoopbackHost(name);
}

bool AccessGuard::authorized(const Request& request) const {
  if (options_.apiKey.empty()) return true;
  if (request.path.rfind("/v1/", 0) != 0 && request.path != "/metrics") return true;
  const std::string expected = "Bearer " + options_.apiKey;
  const std::string given = request.header("Authorization");
  // Compared in time independent of where they differ.
  unsigned char difference = given.size() == expected.size() ? 0 : 1;
  for (std::size_t i = 0; i < given.size() && i < expected.size(); ++i)
    difference |= static_cast<unsigned char>(given[i] ^ expected[i]);
  return difference == 0;
}

Response AccessGuard::admit(const Request& request, const Handler& next) const {
  const std::string origin = request.header("Origin");
  const bool allowedOrigin =
      !origin.empty() && std::any_of(options_.corsOrigins.begin(), options_.corsOrigins.end(),
                                     [&](const std::string& o) { return o == "*" || o == origin; });
  if (request.path != "/healthz" && !hostAllowed(request))
    return refusal(403, "forbidden",
                   "this server does not answer to the host \"" + hostName(request.header("Host")) +
                       "\" (--allowed-hosts; by default only loopback names on a "
                       "loopback address)");
  // A state-changing request from another site's page: CORS alone does not
  // stop it. Pages of the server itself, and of the --cors-origins, may.
  if (changesState(request) && !origin.empty() && !allowedOrigin &&
      authorityOf(origin) != lowercase(request.header("Host")))
    return refusal(
        403, "forbidden",
        "a page on \"" + origin + "\" may not change this server's shapes (--cors-origins)");
  const auto cors = [&](Response response) {
    return allowedOrigin ? withCors(std::move(response), origin) : response;
  };
  // Answered before authorization: a preflight carries no credentials by design.
  if (isPreflight(request)) {
    if (!allowedOrigin)
      return refusal(403, "forbidden",
                     "the origin \"" + origin + "\" may not call this API (--cors-origins)");
    return cors(preflightAnswer());
  }
  if (!authorized(request)) return cors(unauthorized(request));
  return cors(next(request));
}

void AccessGuard::checkListing(const Request& request) const {
  if (!options_.listShapes)
    throw proto::ApiError(403, "forbidden",
                          "this server does not list shapes: their ids are their only key "
                          "(start it with an API key, or --list-shapes on)");
  if (options_.listShapesLocalOnly && forwardedFromElsewhere(request))
    throw proto::ApiError(403, "forbidden",
                          "this server lists shapes to its own machine only, and this request "
                          "came through a proxy: their ids are their only key (start it with "
                          "an API key, or --list-shapes on)");
}

bool forwardedFromElsewhere(const Request& request) {
  // The proxy's own entry is the last: what came before it, the client may
  // have written itself.
  std::string client;
  const std::string forwardedFor = request.header("X-Forwarded-For");
  if (!forwardedFor.empty()) client = forwardedFor.substr(forwardedFor.rfind(',') + 1);
  const std::string forwarded = lowercase(request.header("Forwarded"));
  if (client.empty() && !forwarded.empty()) {
    const std::size_t at = forwarded.rfind("for=");
    if (at == std::string::npos) return true;
    client = forwarded.substr(at + 4, forwarded.find_first_of(";,", at) - at - 4);
    client.erase(std::remove(client.begin(), client.end(), '"'), client.end());
    if (client.rfind('[', 0) == 0)
      client = hostName(client);
    else
      client = client.substr(0, client.find(':'));
  }
  if (client.empty()) return !forwarded.empty();
  client.erase(0, client.find_first_not_of(' '));
  client.erase(client.find_last_not_of(' ') + 1);
  return !isLoopbackHost(client);
}

}  // namespace deform::server

#pragma once
/// The plain request and response structs that handlers see, and what the
/// server itself writes of a response on the wire (status line, fields,
/// error answers) and in its log.

#include <chrono>
#include <exception>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace deform::server {

/// Orders header names case-insensitively.
struct CaseInsensitiveLess {
  bool operator()(const std::string& a, const std::string& b) const;
};

/// One part of a multipart/form-data body.
struct FormPart {
  std::string name;
  /// The file name the client gave ("" for a plain field).
  std::string filename;
  std::string contentType;
  std::string content;
};

struct Request {
  std::string method;  // "GET", "POST", ...
  std::string path;    // decoded, without the query string
  /// Values of the `{name}` segments of the matched route.
  std::map<std::string, std::string> pathParams;
  std::multimap<std::string, std::string> query;
  std::map<std::string, std::string, CaseInsensitiveLess> headers;
  /// The body, except for multipart/form-data, which comes as `parts`.
  std::string body;
  /// The parts of a multipart/form-data body, ordered by name.
  std::vector<FormPart> parts;

  /// The header's value, or "" when absent.
  std::string header(const std::string& name) const;
  /// The first value of a query parameter.
  std::optional<std::string> queryParam(const std::string& name) const;
  /// The value of a path parameter; "" when the route has none of that name.
  std::string pathParam(const std::string& name) const;
};

struct Response {
  int status = 200;
  std::string contentType;
  std::string body;
  /// Extra headers (Location, X-...).
  std::vector<std::pair<std::string, std::string>> headers;
  /// Set by the Router: the pattern of the route that answered
  /// ("/v1/shapes/{id}"), "static" for the fallback, "unmatched" otherwise;
  /// for metrics, not sent.
  std::string route;
};

/// A JSON response with `body` already serialized.
Response jsonResponse(int status, std::string body);
/// The error shape for any exception (see proto/errors.h).
Response errorResponse(std::exception_ptr error);

using Handler = std::function<Response(const Request&)>;

namespace http {

using Clock = std::chrono::steady_clock;

/// "Not Found" for 404; for a status without a phrase of its own, that of
/// its class ("OK", "Client Error", "Server Error").
const char* reasonPhrase(int status);
/// The error code of the error shape for a status the parser refuses with.
const char* errorCodeFor(int status);
/// Whether two field names are the same, ignoring case.
bool sameFieldName(const std::string& a, const char* b);
/// Statuses whose responses have no body (RFC 9110 §6.4.1).
bool bodiless(const Response& response);
/// A response's status line and fields, ending with the empty line. The
/// framing fields are the server's (Content-Length unless bodiless,
/// Connection: close when `close`, keep-alive for HTTP/1.0 otherwise);
/// the response's own framing fields and any field with a line break are
/// dropped.
std::string serializeHead(const Response& response, bool close, bool http10);
/// An answer in the error shape (proto::errorBody) made by the server itself.
Response errorAnswer(int status, const std::string& code, const std::string& message);
/// The one log line of a request: method, path ("-" when unknown), status
/// and the milliseconds since `since`.
void logRequest(const std::string& method, const std::string& path, int status,
                Clock::time_point since);

}  // namespace http
}  // namespace deform::server

#pragma once
/// Calling an App's handlers through its router, without sockets.

#include <string>

#include "proto/json_text.h"
#include "server/app.h"

namespace deform::test {

/// A request to `app`; a non-empty body is sent as JSON.
inline server::Response call(const server::App& app, const std::string& method,
                             const std::string& path, const std::string& body = "") {
  server::Request request;
  request.method = method;
  request.path = path;
  request.body = body;
  if (!body.empty()) request.headers.emplace("Content-Type", "application/json");
  return app.router().handle(request);
}

/// The body of a JSON answer.
inline proto::Json json(const server::Response& response) {
  return proto::parseJson(response.body);
}

}  // namespace deform::test

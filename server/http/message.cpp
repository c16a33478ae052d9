#include "server/http/message.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cctype>
#include <cstring>

#include "proto/errors.h"
#include "proto/json_text.h"
#include "server/http/ascii.h"

namespace deform::server {

bool CaseInsensitiveLess::operator()(const std::string& a, const std::string& b) const {
  return std::lexicographical_compare(a.begin(), a.end(), b.begin(), b.end(), [](char x, char y) {
    return std::tolower(static_cast<unsigned char>(x)) <
           std::tolower(static_cast<unsigned char>(y));
  });
}

std::string Request::header(const std::string& name) const {
  const auto it = headers.find(name);
  return it == headers.end() ? std::string() : it->second;
}

std::optional<std::string> Request::queryParam(const std::string& name) const {
  const auto it = query.find(name);
  if (it == query.end()) return std::nullopt;
  return it->second;
}

std::string Request::pathParam(const std::string& name) const {
  const auto it = pathParams.find(name);
  return it == pathParams.end() ? std::string() : it->second;
}

Response jsonResponse(int status, std::string body) {
  Response response;
  response.status = status;
  response.contentType = "application/json";
  response.body = std::move(body);
  return response;
}

Response errorResponse(std::exception_ptr error) {
  proto::ErrorReply reply = proto::describeError(error);
  if (reply.status >= 500) spdlog::error("internal error: {}", proto::dumpJson(reply.body));
  return jsonResponse(reply.status,
                      reply.body.is_null() ? std::string() : proto::dumpJson(reply.body));
}

namespace http {

const char* reasonPhrase(int status) {
  switch (status) {
    case 100:
      return "Continue";
    case 200:
      return "OK";
    case 201:
      return "Created";
    case 202:
      return "Accepted";
    case 204:
      return "No Content";
    case 301:
      return "Moved Permanently";
    case 302:
      return "Found";
    case 304:
      return "Not Modified";
    case 400:
      return "Bad Request";
    case 401:
      return "Unauthorized";
    case 403:
      return "Forbidden";
    case 404:
      return "Not Found";
    case 405:
      return "Method Not Allowed";
    case 408:
      return "Request Timeout";
    case 409:
      return "Conflict";
    case 413:
      return "Content Too Large";
    case 414:
      return "URI Too Long";
    case 415:
      return "Unsupported Media Type";
    case 417:
      return "Expectation Failed";
    case 422:
      return "Unprocessable Content";
    case 429:
      return "Too Many Requests";
    case 431:
      return "Request Header Fields Too Large";
    case 500:
      return "Internal Server Error";
    case 501:
      return "Not Implemented";
    case 503:
      return "Service Unavailable";
    case 505:
      return "HTTP Version Not Supported";
    default:
      return status < 300 ? "OK" : status < 500 ? "Client Error" : "Server Error";
  }
}

const char* errorCodeFor(int status) {
  switch (status) {
    case 413:
      return "payload_too_large";
    case 404:
      return "not_found";
    case 405:
      return "method_not_allowed";
    case 415:
      return "unsupported_media_type";
    default:
      return status >= 500 ? "internal" : "invalid_field";
  }
}

bool sameFieldName(const std::string& a, const char* b) { return sameName(a, b); }

namespace {

bool hasLineBreak(const std::string& text) {
  return text.find_first_of("\r\n") != std::string::npos;
}

}  // namespace

bool bodiless(const Response& response) {
  return response.status < 200 || response.status == 204 || response.status == 304;
}

std::string serializeHead(const Response& response, bool close, bool http10) {
  std::string head =
      "HTTP/1.1 " + std::to_string(response.status) + " " + reasonPhrase(response.status) + "\r\n";
  if (!response.contentType.empty() && !hasLineBreak(response.contentType))
    head += "Content-Type: " + response.contentType + "\r\n";
  for (const auto& [name, value] : response.headers) {
    // Framing is the server's; a field with a line break would split the head.
    if (sameFieldName(name, "Content-Length") || sameFieldName(name, "Transfer-Encoding") ||
        sameFieldName(name, "Connection") ||
        (sameFieldName(name, "Content-Type") && !response.contentType.empty()) ||
        hasLineBreak(name) || hasLineBreak(value) || name.empty())
      continue;
    head += name + ": " + value + "\r\n";
  }
  if (!bodiless(response))
    head += "Content-Length: " + std::to_string(response.body.size()) + "\r\n";
  if (close) {
    head += "Connection: close\r\n";
  } else if (http10) {
    head += "Connection: keep-alive\r\n";
  }
  head += "\r\n";
  return head;
}

Response errorAnswer(int status, const std::string& code, const std::string& message) {
  return jsonResponse(status, proto::dumpJson(proto::errorBody(code, message)));
}

void logRequest(const std::string& method, const std::string& path, int status,
                Clock::time_point since) {
  const double ms = std::chrono::duration<double, std::milli>(Clock::now() - since).count();
  spdlog::info("{} {} {} {:.1f} ms", method.empty() ? "-" : method, path.empty() ? "-" : path,
               status, ms);
}

}  // namespace http
}  // namespace deform::server

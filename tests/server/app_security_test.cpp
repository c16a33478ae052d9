// What a browser on another site, or behind a rebinding name, may do: the
// Host and Origin checks, and the listing behind a proxy. Through the
// router, without sockets.
#include <catch2/catch.hpp>

#include "core/mesh/shapes.h"
#include "proto/codec.h"
#include "server/app.h"
#include "server/config.h"

using namespace deform;
using namespace deform::server;
using proto::Json;

namespace {

Response call(const App& app, const std::string& method, const std::string& path,
              std::vector<std::pair<std::string, std::string>> headers,
              const std::string& body = "", const std::string& contentType = "") {
  Request request;
  request.method = method;
  request.path = path;
  request.body = body;
  for (auto& [name, value] : headers) request.headers.emplace(name, value);
  if (!contentType.empty()) request.headers.emplace("Content-Type", contentType);
  return app.router().handle(request);
}

std::string meshRequest() {
  return proto::dumpJson({{"mesh", proto::meshJson(makeBar(2))}, {"name", "bar"}});
}

AppOptions loopbackServer() {
  AppOptions options;
  options.createSample = false;
  options.loopbackOnly = true;
  return options;
}

}  // namespace

TEST_CASE("On a loopback address only loopback host names are answered (DNS rebinding)",
          "[security][host]") {
  const App app(loopbackServer());
  for (const char* host : {"127.0.0.1:8080", "localhost:8080", "LOCALHOST", "[::1]:8080",
                           "127.1.2.3", "app.localhost:8080"}) {
    INFO(host);
    CHECK(call(app, "GET", "/v1/shapes", {{"Host", host}}).status == 200);
  }
  for (const char* host : {"rebind.attacker.example", "rebind.attacker.example:8080",
                           "127.0.0.1.attacker.example", "10.0.0.1"}) {
    INFO(host);
    const Response refused = call(app, "GET", "/v1/shapes", {{"Host", host}});
    CHECK(refused.status == 403);
    CHECK(proto::parseJson(refused.body)["error"]["code"] == "forbidden");
  }
  // The probe stays open.
  CHECK(call(app, "GET", "/healthz", {{"Host", "rebind.attacker.example"}}).status == 200);
}

TEST_CASE("--allowed-hosts names the hosts answered, on any address", "[security][host]") {
  AppOptions options = loopbackServer();
  options.allowedHosts = {"deform.example.com"};
  const App app(options);
  CHECK(call(app, "GET", "/v1/shapes", {{"Host", "deform.example.com:443"}}).status == 200);
  CHECK(call(app, "GET", "/v1/shapes", {{"Host", "Deform.Example.com"}}).status == 200);
  CHECK(call(app, "GET", "/v1/shapes", {{"Host", "localhost:8080"}}).status == 403);
  options.allowedHosts = {"*"};
  CHECK(call(App(options), "GET", "/v1/shapes", {{"Host", "anything.example"}}).status == 200);
  // A server on all addresses answers any name by default.
  AppOptions open;
  open.createSample = false;
  CHECK(call(App(open), "GET", "/v1/shapes", {{"Host", "anything.example"}}).status == 200);
}

TEST_CASE("A page on another site cannot change shapes, even with a simple request",
          "[security][origin]") {
  AppOptions options = loopbackServer();
  const App app(options);
  const auto headers = [](const char* origin) {
    return std::vector<std::pair<std::string, std::string>>{{"Host", "127.0.0.1:8080"},
                                                            {"Origin", origin}};
  };
  // A form post and a body without a Content-Type: both "simple" requests.
  CHECK(call(app, "POST", "/v1/shapes", headers("https://evil.example"), meshRequest(),
             "multipart/form-data; boundary=x")
            .status == 403);
  CHECK(call(app, "POST", "/v1/shapes", headers("https://evil.example"), meshRequest()).status ==
        403);
  CHECK(call(app, "POST", "/v1/shapes", headers("null"), meshRequest(), "application/json").status ==
        403);
  CHECK(proto::parseJson(call(app, "GET", "/v1/shapes", {{"Host", "127.0.0.1:8080"}}).body)["shapes"]
            .empty());
  // The server's own page, and a request from no page at all, may.
  CHECK(call(app, "POST", "/v1/shapes", headers("http://127.0.0.1:8080"), meshRequest(),
             "application/json")
            .status == 201);
  CHECK(call(app, "POST", "/v1/shapes", {{"Host", "127.0.0.1:8080"}}, meshRequest(),
             "application/json")
            .status == 201);
  // So may an origin of --cors-origins.
  options.corsOrigins = {"https://app.example.com"};
  const App cors(options);
  CHECK(call(cors, "POST", "/v1/shapes", headers("https://app.example.com"), meshRequest(),
             "application/json")
            .status == 201);
  // Reading is not refused (CORS keeps other pages from reading the answer).
  CHECK(call(app, "GET", "/v1/shapes", headers("https://evil.example")).status == 200);
}

TEST_CASE("Behind a proxy a loopback server without a key does not list its shapes",
          "[security][listing]") {
  AppOptions options = loopbackServer();
  options.listShapesLocalOnly = true;
  const App app(options);
  const auto list = [&](std::vector<std::pair<std::string, std::string>> headers) {
    headers.emplace_back("Host", "127.0.0.1:8081");
    return call(app, "GET", "/v1/shapes", std::move(headers)).status;
  };
  CHECK(list({}) == 200);
  CHECK(list({{"X-Forwarded-For", "127.0.0.1"}}) == 200);
  CHECK(list({{"X-Forwarded-For", "203.0.113.5"}}) == 403);
  // What a client wrote itself before the proxy's entry does not count.
  CHECK(list({{"X-Forwarded-For", "127.0.0.1, 203.0.113.5"}}) == 403);
  CHECK(list({{"Forwarded", "for=\"[2001:db8::1]:4711\";proto=https"}}) == 403);
  CHECK(list({{"Forwarded", "for=127.0.0.1"}}) == 200);
  // The sample and a shape by id stay reachable.
  CHECK(call(app, "GET", "/v1/sample", {{"Host", "127.0.0.1:8081"}, {"X-Forwarded-For", "203.0.113.5"}})
            .status == 404);  // this app made no sample
}

TEST_CASE("Loopback host names are recognised", "[security][config]") {
  for (const char* host : {"localhost", "127.0.0.1", "127.255.0.9", "::1", "[::1]", "a.localhost"})
    CHECK(isLoopbackHost(host));
  for (const char* host : {"0.0.0.0", "10.0.0.1", "127.0.0.1.example", "localhost.example", "",
                           "127.0.0", "::"})
    CHECK_FALSE(isLoopbackHost(host));
  const ConfigResult parsed =
      parseConfig({"--allowed-hosts", "a.example, b.example"}, [](const char*) { return nullptr; });
  CHECK(parsed.config.allowedHosts == std::vector<std::string>{"a.example", "b.example"});
}

// The API key and the CORS allow-list over real HTTP.
#include <catch2/catch.hpp>

#include "http_test_support.h"

using namespace deform;
using namespace deform::test;

namespace {

const std::string kKey = "s3cret-test-key-0123456789";

}  // namespace

TEST_CASE("With an API key every /v1 route needs it, and health stays open", "[security]") {
  TestServerOptions options;
  options.apiKey = kKey;
  TestServer server(options);
  ApiClient client(server.port());

  const Reply none = client.get("/v1/shapes");
  CHECK(none.status == 401);
  CHECK(none.errorCode() == "unauthorized");
  CHECK(none.header("WWW-Authenticate") == "Bearer");
  const Reply wrong = client.get("/v1/shapes", {{"Authorization", "Bearer not-the-key-at-all!!"}});
  CHECK(wrong.status == 401);
  const Reply prefix = client.get("/v1/shapes", {{"Authorization", "Bearer " + kKey + "x"}});
  CHECK(prefix.status == 401);
  const Reply creating =
      client.sendRaw("POST", "/v1/shapes", meshBody(bar()).dump(), "application/json");
  CHECK(creating.status == 401);
  CHECK(client.get("/v1/openapi.json").status == 401);
  // Nothing was created without the key.
  const Headers auth = {{"Authorization", "Bearer " + kKey}};
  const Reply list = client.get("/v1/shapes", auth);
  REQUIRE(list.status == 200);
  CHECK(list.json().at("shapes").empty());
  const Reply created =
      client.sendRaw("POST", "/v1/shapes", meshBody(bar()).dump(), "application/json", auth);
  CHECK(created.status == 201);
  CHECK(client.get("/healthz").status == 200);
}

TEST_CASE("Browsers from allowed origins get CORS headers; others are refused", "[security]") {
  TestServerOptions options;
  options.corsOrigins = {"https://app.example.com"};
  options.apiKey = kKey;
  TestServer server(options);
  ApiClient client(server.port());

  // The preflight needs no key.
  const Reply preflight =
      client.sendRaw("OPTIONS", "/v1/shapes", "", "",
                     {{"Origin", "https://app.example.com"},
                      {"Access-Control-Request-Method", "POST"},
                      {"Access-Control-Request-Headers", "authorization, content-type"}});
  CHECK(preflight.status == 204);
  CHECK(preflight.header("Access-Control-Allow-Origin") == "https://app.example.com");
  CHECK(preflight.header("Access-Control-Allow-Headers").find("Authorization") !=
        std::string::npos);
  CHECK(preflight.header("Access-Control-Allow-Methods").find("POST") != std::string::npos);

  const Reply stranger = client.sendRaw(
      "OPTIONS", "/v1/shapes", "", "",
      {{"Origin", "https://evil.example.net"}, {"Access-Control-Request-Method", "POST"}});
  CHECK(stranger.status == 403);
  CHECK(stranger.errorCode() == "forbidden");
  CHECK(stranger.header("Access-Control-Allow-Origin").empty());

  const Reply call = client.get(
      "/v1/shapes", {{"Origin", "https://app.example.com"}, {"Authorization", "Bearer " + kKey}});
  CHECK(call.status == 200);
  CHECK(call.header("Access-Control-Allow-Origin") == "https://app.example.com");
  CHECK(call.header("Vary") == "Origin");
  // Errors carry the header too, so a page can read them.
  const Reply denied = client.get("/v1/shapes", {{"Origin", "https://app.example.com"}});
  CHECK(denied.status == 401);
  CHECK(denied.header("Access-Control-Allow-Origin") == "https://app.example.com");
  const Reply other = client.get("/healthz", {{"Origin", "https://evil.example.net"}});
  CHECK(other.status == 200);
  CHECK(other.header("Access-Control-Allow-Origin").empty());
}

TEST_CASE("Without an allow-list no CORS header is sent", "[security]") {
  TestServer server;
  ApiClient client(server.port());
  const Reply call = client.get("/v1/shapes", {{"Origin", "https://app.example.com"}});
  CHECK(call.status == 200);
  CHECK(call.header("Access-Control-Allow-Origin").empty());
  const Reply preflight = client.sendRaw(
      "OPTIONS", "/v1/shapes", "", "",
      {{"Origin", "https://app.example.com"}, {"Access-Control-Request-Method", "GET"}});
  CHECK(preflight.status == 403);
}

TEST_CASE("A server that does not list shapes refuses the listing but serves the sample",
          "[security]") {
  TestServerOptions options;
  options.listShapes = false;
  TestServer server(options);
  ApiClient client(server.port());
  CHECK(client.get("/v1/sample").status == 404);  // this test server made none

  const Reply created =
      client.sendRaw("POST", "/v1/shapes", meshBody(bar()).dump(), "application/json");
  REQUIRE(created.status == 201);
  const Reply list = client.get("/v1/shapes");
  CHECK(list.status == 403);
  CHECK(list.errorCode() == "forbidden");
  CHECK(list.json().at("error").at("message").get<std::string>().find("--list-shapes") !=
        std::string::npos);
  // The id is the key: known ids are served.
  CHECK(client.get("/v1/shapes/" + created.json().at("id").get<std::string>()).status == 200);
}

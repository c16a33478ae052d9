// Routing and static files as plain function calls, without sockets.
#include <catch2/catch.hpp>
#include <fstream>

#include "proto/errors.h"
#include "proto/json_text.h"
#include "server/http.h"
#include "server/static_files.h"

using namespace deform;
using namespace deform::server;

namespace {

Request request(std::string method, std::string path) {
  Request r;
  r.method = std::move(method);
  r.path = std::move(path);
  return r;
}

proto::Json errorOf(const Response& response) {
  REQUIRE(response.contentType == "application/json");
  return proto::parseJson(response.body).at("error");
}

Router sampleRouter() {
  Router router;
  router.add("GET", "/v1/shapes", [](const Request&) { return jsonResponse(200, "[]"); });
  router.add("POST", "/v1/shapes", [](const Request&) { return jsonResponse(201, "{}"); });
  router.add("GET", "/v1/shapes/{id}",
             [](const Request& r) { return jsonResponse(200, "\"" + r.pathParam("id") + "\""); });
  router.add("PUT", "/v1/shapes/{id}/pins", [](const Request&) -> Response {
    throw proto::ApiError(409, "pins_not_set", "nope", "/pins");
  });
  router.add("GET", "/v1/shapes/{id}/weights/{j}.png", [](const Request& r) {
    return jsonResponse(200, "\"" + r.pathParam("id") + " " + r.pathParam("j") + "\"");
  });
  router.add("GET", "/boom", [](const Request&) -> Response { throw std::logic_error("bug"); });
  return router;
}

}  // namespace

TEST_CASE("The router matches methods and patterns and fills path parameters", "[router]") {
  const Router router = sampleRouter();
  CHECK(router.handle(request("GET", "/v1/shapes")).status == 200);
  CHECK(router.handle(request("POST", "/v1/shapes")).status == 201);
  const Response shape = router.handle(request("GET", "/v1/shapes/abc"));
  CHECK(shape.status == 200);
  CHECK(shape.body == "\"abc\"");
  CHECK(router.handle(request("HEAD", "/v1/shapes/abc")).status == 200);
}

TEST_CASE("A parameter may end in a literal suffix within its segment", "[router]") {
  const Router router = sampleRouter();
  CHECK(router.handle(request("GET", "/v1/shapes/abc/weights/12.png")).body == "\"abc 12\"");
  for (const char* path : {"/v1/shapes/abc/weights/.png", "/v1/shapes/abc/weights/12.jpg",
                           "/v1/shapes/abc/weights/12"}) {
    INFO(path);
    CHECK(router.handle(request("GET", path)).status == 404);
  }
}

TEST_CASE("Unknown paths are 404 and wrong methods 405, in the error shape", "[router]") {
  const Router router = sampleRouter();
  for (const char* path : {"/v1/nothing", "/v1/shapes/", "/v1/shapes/a/b", "/", ""}) {
    INFO(path);
    const Response response = router.handle(request("GET", path));
    CHECK(response.status == 404);
    CHECK(errorOf(response)["code"] == "not_found");
  }
  const Response wrong = router.handle(request("DELETE", "/v1/shapes"));
  CHECK(wrong.status == 405);
  CHECK(errorOf(wrong)["code"] == "method_not_allowed");
  REQUIRE(wrong.headers.size() == 1);
  CHECK(wrong.headers[0] == std::pair<std::string, std::string>("Allow", "GET, POST"));
}

TEST_CASE("Exceptions from handlers become error responses", "[router]") {
  const Router router = sampleRouter();
  const Response conflict = router.handle(request("PUT", "/v1/shapes/x/pins"));
  CHECK(conflict.status == 409);
  CHECK(errorOf(conflict)["field"] == "/pins");
  const Response bug = router.handle(request("GET", "/boom"));
  CHECK(bug.status == 500);
  CHECK(errorOf(bug)["code"] == "internal");
}

TEST_CASE("GET requests no route takes go to the fallback", "[router]") {
  Router router = sampleRouter();
  router.setFallback([](const Request& r) { return jsonResponse(200, "\"" + r.path + "\""); });
  CHECK(router.handle(request("GET", "/index.html")).body == "\"/index.html\"");
  CHECK(router.handle(request("POST", "/index.html")).status == 404);
}

TEST_CASE("Headers are looked up case-insensitively", "[router]") {
  Request r = request("GET", "/");
  r.headers.emplace("Content-Type", "application/json");
  CHECK(r.header("content-type") == "application/json");
  CHECK(r.header("CONTENT-TYPE") == "application/json");
  CHECK(r.header("Accept").empty());
}

TEST_CASE("Static files are served from their folder only", "[static]") {
  const auto root = std::filesystem::temp_directory_path() / "deform-static-test";
  std::filesystem::remove_all(root);
  std::filesystem::create_directories(root / "site" / "js");
  std::ofstream(root / "site" / "index.html") << "<p>home</p>";
  std::ofstream(root / "site" / "js" / "app.js") << "let x;";
  std::ofstream(root / "outside.txt") << "secret";

  const StaticFiles files(root / "site");
  const Response home = files.serve(request("GET", "/"));
  CHECK(home.body == "<p>home</p>");
  CHECK(home.contentType == "text/html; charset=utf-8");
  const Response script = files.serve(request("GET", "/js/app.js"));
  CHECK(script.body == "let x;");
  CHECK(script.contentType == "text/javascript; charset=utf-8");

  for (const char* path : {"/../outside.txt", "/js/../../outside.txt", "/js", "/js/", "//x",
                           "/missing", "/js/./app.js", "/js\\app.js"}) {
    INFO(path);
    CHECK_THROWS_AS(files.serve(request("GET", path)), proto::ApiError);
  }
  CHECK_THROWS_AS(StaticFiles(root / "absent").serve(request("GET", "/")), proto::ApiError);
  std::filesystem::remove_all(root);
}

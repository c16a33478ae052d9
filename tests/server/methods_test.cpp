// The table of deform methods (server/methods.h) against the other places
// that list the methods: the request and response schemas and the page's
// method menu. Adding a method to one and not the others fails here.

#include "server/methods.h"

#include <catch2/catch.hpp>
#include <fstream>
#include <iterator>
#include <map>
#include <regex>
#include <string>
#include <vector>

#include "proto/codec.h"
#include "proto/errors.h"
#include "proto/json_text.h"
#include "proto_test_support.h"

using namespace deform;
using namespace deform::server;

namespace {

/// The text of <repository>/<path>; a missing file fails the test case.
std::string repositoryFile(const std::string& path) {
  const std::string full = std::string(DEFORM_REPO_ROOT) + "/" + path;
  std::ifstream in(full, std::ios::binary);
  if (!in) FAIL("cannot read " << full);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

proto::Json schema(const std::string& name) {
  return proto::Json::parse(repositoryFile("proto/schemas/" + name));
}

std::vector<std::string> namesOf(const proto::Json& strings) {
  std::vector<std::string> names;
  for (const proto::Json& name : strings) names.push_back(name.get<std::string>());
  return names;
}

std::vector<std::string> registryNames() {
  std::vector<std::string> names;
  for (const DeformMethod& method : deformMethods()) names.push_back(method.name);
  return names;
}

std::vector<std::string> registryNames(MethodDriver driver) {
  std::vector<std::string> names;
  for (const DeformMethod& method : deformMethods())
    if (method.driver == driver) names.push_back(method.name);
  return names;
}

/// The method ids of web/methods.js's METHODS, in menu order: the literal
/// entries' `id: '…'` and the `pinMethod('…', …)` ones.
std::vector<std::string> pageMethodIds() {
  const std::string text = repositoryFile("web/methods.js");
  const std::size_t start = text.find("export const METHODS = [");
  REQUIRE(start != std::string::npos);
  const std::string list = text.substr(start, text.find("\n];", start) - start);
  static const std::regex id(R"(\bid:\s*'([^']+)'|\bpinMethod\('([^']+)')");
  std::vector<std::string> ids;
  for (auto it = std::sregex_iterator(list.begin(), list.end(), id); it != std::sregex_iterator();
       ++it)
    ids.push_back((*it)[1].matched ? (*it)[1].str() : (*it)[2].str());
  return ids;
}

}  // namespace

TEST_CASE("the request schema's methods are the table's, in its order", "[methods]") {
  CHECK(namesOf(schema("deform_request.json")["properties"]["method"]["enum"]) == registryNames());
}

TEST_CASE("the response schema's methods are the table's, in its order", "[methods]") {
  CHECK(namesOf(schema("deform_response.json")["properties"]["method"]["enum"]) == registryNames());
}

TEST_CASE("the response schema gives each kind of method the table's timings", "[methods]") {
  // Each conditional of the response names the methods whose answers carry
  // one kind of timing_ms; that kind follows from what drives the method.
  const std::map<std::string, MethodDriver> drivers = {
      {"#/$defs/arap_timing", MethodDriver::SessionArap},
      {"#/$defs/method_timing", MethodDriver::Pins},
      {"#/$defs/lbs_timing", MethodDriver::Handles}};
  const proto::Json response = schema("deform_response.json");
  std::map<MethodDriver, std::vector<std::string>> seen;
  for (const proto::Json& rule : response["allOf"]) {
    const proto::Json& method = rule["if"]["properties"]["method"];
    const auto driver = drivers.find(rule["then"]["properties"]["timing_ms"]["$ref"]);
    REQUIRE(driver != drivers.end());
    std::vector<std::string>& names = seen[driver->second];
    if (method.contains("const")) names.push_back(method["const"]);
    for (const std::string& name : namesOf(method.value("enum", proto::Json::array())))
      names.push_back(name);
  }
  for (const auto& [ref, driver] : drivers) {
    INFO(ref);
    CHECK(seen[driver] == registryNames(driver));
  }
}

TEST_CASE("the page offers the table's methods, in its order", "[methods]") {
  CHECK(pageMethodIds() == registryNames());
}

TEST_CASE("exactly the pin-deformer methods have a factory", "[methods]") {
  for (const DeformMethod& method : deformMethods()) {
    INFO(method.name);
    CHECK((method.make != nullptr) == (method.driver == MethodDriver::Pins));
    CHECK(&deformMethod(method.name) == &method);
  }
  CHECK_THROWS_AS(deformMethod("mls"), std::invalid_argument);
}

TEST_CASE("precomputation keys name the parameters the precomputation depends on", "[methods]") {
  const MethodParameters parameters{0.5, 0.25};
  std::map<std::string, std::string> keys;
  for (const DeformMethod& method : deformMethods())
    keys[method.name] = precomputationKey(method, parameters);
  CHECK(keys["arap-two-step"] == "arap-two-step");
  CHECK(keys["mls-rigid"] == "mls-rigid|alpha=0.5");
  CHECK(keys["mls-similarity"] == "mls-similarity|alpha=0.5");
  CHECK(keys["mls-affine"] == "mls-affine|alpha=0.5");
  CHECK(keys["affine"] == "affine");
  CHECK(keys["tps"] == "tps|lambda=0.25");
  // All 17 significant digits: distinct values never share an entry.
  CHECK(precomputationKey(deformMethod("mls-rigid"), {0.1, 0}) ==
        "mls-rigid|alpha=0.10000000000000001");
}

TEST_CASE("the parser knows the table's methods and lists them for an unknown one", "[methods]") {
  const proto::ApiError error = test::apiErrorOf([] {
    proto::parseDeformRequest(proto::Json::parse(R"({"method": "mls"})"), deformMethodSyntax());
  });
  CHECK(test::fieldOf(error) == "/method");
  CHECK(std::string(error.what()) ==
        R"(unknown method "mls"; supported: "arap", "arap-two-step", "lbs", "mls-rigid", )"
        R"("mls-similarity", "mls-affine", "affine", "tps")");
}

// JSON log lines: the message is escaped so that every line parses.
#include "server/logging.h"

#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

using namespace deform::server;

TEST_CASE("Log messages are escaped into valid JSON strings", "[logging]") {
  const std::string message = "GET /v1/shapes/x\"y\\z 404 1.5 ms\n\ttab\x01";
  const std::string line = "{\"message\":\"" + jsonEscaped(message) + "\"}";
  const nlohmann::json parsed = nlohmann::json::parse(line);
  CHECK(parsed.at("message") == message);
  CHECK(jsonEscaped("plain") == "plain");
}

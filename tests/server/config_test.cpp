// Command-line and environment configuration.
#include "server/config.h"

#include <catch2/catch.hpp>
#include <map>

using namespace deform::server;

namespace {

/// parseConfig with a fake environment.
ConfigResult parse(const std::vector<std::string>& args,
                   const std::map<std::string, std::string>& env = {}) {
  return parseConfig(args, [&](const char* name) -> const char* {
    const auto it = env.find(name);
    return it == env.end() ? nullptr : it->second.c_str();
  });
}

}  // namespace

TEST_CASE("The defaults serve on 127.0.0.1:8080 from ./data", "[config]") {
  const ServerConfig config = parse({}).config;
  CHECK(config.host == "127.0.0.1");
  CHECK(config.port == 8080);
  CHECK(config.dataDir == "./data");
  CHECK(config.storeUrl.empty());
  CHECK(config.threads == 32);
  CHECK(config.maxBodyMb == 256);
  CHECK(config.webDir == ServerConfig::defaultWebDir());
  CHECK_FALSE(parse({}).help);
}

TEST_CASE("Flags override environment variables, which override defaults", "[config]") {
  const std::map<std::string, std::string> env = {
      {"DEFORM_HOST", "0.0.0.0"}, {"DEFORM_PORT", "9000"},    {"DEFORM_DATA_DIR", "/srv"},
      {"DEFORM_THREADS", "3"},    {"DEFORM_WEB_DIR", "/www"}, {"DEFORM_MAX_BODY_MB", "10"}};
  const ServerConfig fromEnv = parse({}, env).config;
  CHECK(fromEnv.host == "0.0.0.0");
  CHECK(fromEnv.port == 9000);
  CHECK(fromEnv.dataDir == "/srv");
  CHECK(fromEnv.threads == 3);
  CHECK(fromEnv.webDir == "/www");
  CHECK(fromEnv.maxBodyMb == 10);

  const ServerConfig flags =
      parse({"--port", "9100", "--host=::1", "--threads=2", "--max-body-mb", "1"}, env).config;
  CHECK(flags.port == 9100);
  CHECK(flags.host == "::1");
  CHECK(flags.threads == 2);
  CHECK(flags.maxBodyMb == 1);
  CHECK(flags.dataDir == "/srv");
}

TEST_CASE("A PostgreSQL store is chosen by URL, from the flag or the environment", "[config]") {
  CHECK(parse({"--store", "postgres://deform@db/deform"}).config.storeUrl ==
        "postgres://deform@db/deform");
  CHECK(parse({}, {{"DEFORM_STORE", "postgresql:///deform?host=/run/pg"}}).config.storeUrl ==
        "postgresql:///deform?host=/run/pg");
  try {
    parse({"--store", "mysql://user:secret@db"});
    FAIL("a store of another scheme was accepted");
  } catch (const ConfigError& e) {
    // Named, without echoing what may hold a password.
    CHECK(std::string(e.what()).find("--store") != std::string::npos);
    CHECK(std::string(e.what()).find("secret") == std::string::npos);
  }
}

TEST_CASE("Bad flags and values are configuration errors", "[config]") {
  CHECK_THROWS_AS(parse({"--prot", "1"}), ConfigError);
  CHECK_THROWS_AS(parse({"--port"}), ConfigError);
  CHECK_THROWS_AS(parse({"--port", "http"}), ConfigError);
  CHECK_THROWS_AS(parse({"--port", "70000"}), ConfigError);
  CHECK_THROWS_AS(parse({"--threads", "0"}), ConfigError);
  CHECK_THROWS_AS(parse({"--threads", "2x"}), ConfigError);
  CHECK_THROWS_AS(parse({"--data-dir="}), ConfigError);
  CHECK_THROWS_AS(parse({"--store", "mysql://db"}), ConfigError);
  CHECK_THROWS_AS(parse({"--store", "./data"}), ConfigError);
  CHECK_THROWS_AS(parse({}, {{"DEFORM_PORT", "-1"}}), ConfigError);
  // A bad variable does not matter when its flag is given.
  CHECK(parse({"--port", "1"}, {{"DEFORM_PORT", "-1"}}).config.port == 1);
}

TEST_CASE("--help lists every flag with its variable and default", "[config]") {
  CHECK(parse({"--help"}).help);
  const std::string text = helpText();
  for (const char* word :
       {"--host", "--port", "--data-dir", "--threads", "--web-dir", "--max-body-mb", "DEFORM_HOST",
        "DEFORM_PORT", "DEFORM_DATA_DIR", "DEFORM_THREADS", "DEFORM_WEB_DIR", "DEFORM_MAX_BODY_MB",
        "8080", "127.0.0.1", "./data"}) {
    INFO(word);
    CHECK(text.find(word) != std::string::npos);
  }
}

TEST_CASE("The API key and the CORS origins come from flags or the environment", "[config]") {
  const ServerConfig fromEnv =
      parse({}, {{"DEFORM_API_KEY", "0123456789abcdef-key"},
                 {"DEFORM_CORS_ORIGINS", "https://a.example, https://b.example ,"}})
          .config;
  CHECK(fromEnv.apiKey == "0123456789abcdef-key");
  CHECK(fromEnv.corsOrigins == std::vector<std::string>{"https://a.example", "https://b.example"});
  CHECK(parse({"--cors-origins", "*"}).config.corsOrigins == std::vector<std::string>{"*"});
  CHECK(parse({}).config.apiKey.empty());
  CHECK_THROWS_AS(parse({"--api-key", "short"}), ConfigError);
}

TEST_CASE("Logs are text unless JSON lines are asked for", "[config]") {
  CHECK_FALSE(parse({}).config.jsonLogs);
  CHECK(parse({"--log-format", "json"}).config.jsonLogs);
  CHECK(parse({}, {{"DEFORM_LOG_FORMAT", "json"}}).config.jsonLogs);
  CHECK_THROWS_AS(parse({"--log-format", "xml"}), ConfigError);
}

TEST_CASE("The queue, memory, expiry and listing settings", "[config]") {
  const ServerConfig defaults = parse({}).config;
  CHECK(defaults.maxQueue == 256);
  CHECK(defaults.queueWaitSeconds == 10);
  CHECK(defaults.ioTimeoutSeconds == 30);
  CHECK(defaults.memoryBudgetMb == 0);
  CHECK(defaults.idleExpirySeconds == 0);
  CHECK(defaults.listShapes == ListShapes::Auto);

  const ServerConfig set =
      parse({"--max-queue", "8", "--queue-wait=2", "--io-timeout", "5", "--memory-budget-mb",
             "512", "--list-shapes", "off"},
            {{"DEFORM_IDLE_EXPIRY", "3600"}})
          .config;
  CHECK(set.maxQueue == 8);
  CHECK(set.queueWaitSeconds == 2);
  CHECK(set.ioTimeoutSeconds == 5);
  CHECK(set.memoryBudgetMb == 512);
  CHECK(set.idleExpirySeconds == 3600);
  CHECK(set.listShapes == ListShapes::Off);
  CHECK_THROWS_AS(parse({"--max-queue", "0"}), ConfigError);
  CHECK_THROWS_AS(parse({"--queue-wait", "0"}), ConfigError);
  CHECK_THROWS_AS(parse({"--idle-expiry", "-1"}), ConfigError);
  CHECK_THROWS_AS(parse({"--list-shapes", "maybe"}), ConfigError);

  // auto: listed on loopback or with an API key, not otherwise.
  CHECK(listsShapes(parse({}).config));
  CHECK(listsShapes(parse({"--host", "::1"}).config));
  CHECK_FALSE(listsShapes(parse({"--host", "0.0.0.0"}).config));
  CHECK(listsShapes(parse({"--host", "0.0.0.0", "--api-key", "0123456789abcdef"}).config));
  CHECK(listsShapes(parse({"--host", "0.0.0.0", "--list-shapes", "on"}).config));
  CHECK_FALSE(listsShapes(parse({"--list-shapes", "off"}).config));
  for (const char* flag : {"--max-queue", "--queue-wait", "--io-timeout", "--memory-budget-mb",
                           "--idle-expiry", "--list-shapes", "DEFORM_LIST_SHAPES"}) {
    INFO(flag);
    CHECK(helpText().find(flag) != std::string::npos);
  }
}

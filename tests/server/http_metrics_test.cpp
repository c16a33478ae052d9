// GET /metrics: the Prometheus text exposition over real HTTP.
#include <catch2/catch.hpp>
#include <map>
#include <sstream>
#include <string>

#include "http_test_support.h"
#include "server/metrics.h"

using namespace deform;
using namespace deform::test;

namespace {

/// A series: its name and its labels (the exposition may write them in any
/// order).
struct Series {
  std::string name;
  std::map<std::string, std::string> labels;
  bool operator==(const Series& other) const {
    return name == other.name && labels == other.labels;
  }
};

/// `name{a="b",c="d"}` read up to the end of its labels, with \\, \" and
/// \n unescaped; `rest` gets what follows.
Series parseSeries(const std::string& text, std::string* rest = nullptr) {
  Series series;
  std::size_t k = text.find_first_of("{ ");
  series.name = text.substr(0, k);
  if (k != std::string::npos && text[k] == '{') {
    ++k;
    while (k < text.size() && text[k] != '}') {
      const std::size_t eq = text.find("=\"", k);
      if (eq == std::string::npos) break;
      const std::string label = text.substr(k, eq - k);
      std::string value;
      for (k = eq + 2; k < text.size() && text[k] != '"'; ++k) {
        if (text[k] == '\\' && k + 1 < text.size()) {
          ++k;
          value += text[k] == 'n' ? '\n' : text[k];
        } else {
          value += text[k];
        }
      }
      series.labels[label] = value;
      ++k;  // the closing quote
      if (k < text.size() && text[k] == ',') ++k;
    }
    ++k;  // the closing brace
  }
  if (rest) *rest = k < text.size() ? text.substr(k) : "";
  return series;
}

/// The value of the sample `series` (a name with its labels, in any order),
/// or -1.
double sample(const std::string& exposition, const std::string& series) {
  const Series wanted = parseSeries(series);
  std::istringstream lines(exposition);
  for (std::string line; std::getline(lines, line);) {
    if (line.empty() || line[0] == '#') continue;
    std::string rest;
    if (parseSeries(line, &rest) == wanted && !rest.empty() && rest[0] == ' ')
      return std::stod(rest.substr(1));
  }
  return -1;
}

}  // namespace

TEST_CASE("Histograms count cumulatively per bucket", "[metrics]") {
  server::Metrics metrics;
  metrics.observePrecompute("t", 0.0005);
  metrics.observePrecompute("t", 0.03);
  metrics.observePrecompute("t", 7);
  const std::string text = metrics.render({});
  const std::string name = "deform_precompute_duration_seconds";
  CHECK(sample(text, name + R"(_bucket{kind="t",le="0.001"})") == 1);
  CHECK(sample(text, name + R"(_bucket{kind="t",le="0.025"})") == 1);
  CHECK(sample(text, name + R"(_bucket{kind="t",le="0.05"})") == 2);
  CHECK(sample(text, name + R"(_bucket{kind="t",le="5"})") == 2);
  CHECK(sample(text, name + R"(_bucket{kind="t",le="+Inf"})") == 3);
  CHECK(sample(text, name + R"(_count{kind="t"})") == 3);
  CHECK(sample(text, name + R"(_sum{kind="t"})") == Approx(7.0305));
}

TEST_CASE("A series is found whatever the order of its labels", "[metrics]") {
  const std::string text = "x{b=\"2\",a=\"q\\\"1\"} 4\ny 5\n";
  CHECK(sample(text, R"(x{a="q\"1",b="2"})") == 4);
  CHECK(sample(text, R"(x{a="q\"1"})") == -1);
  CHECK(sample(text, "y") == 5);
  CHECK(sample(text, "x") == -1);
}

TEST_CASE("The metrics count requests by route and status, precomputations and sessions",
          "[metrics]") {
  TestServer server;
  ApiClient client(server.port());
  const std::string id = createShape(client, bar());
  setPins(client, id, barEndPins());
  for (int k = 0; k < 3; ++k)
    REQUIRE(client.post(shapePath(id, "/deform"), deformBody(barSwingTargets(), 5, 0)).status ==
            200);
  CHECK(client.get(shapePath("0123456789abcdef0123456789abcdef")).status == 404);
  CHECK(client.get("/no/such/page").status == 404);

  const Reply reply = client.get("/metrics");
  REQUIRE(reply.status == 200);
  CHECK(reply.header("Content-Type").rfind("text/plain; version=0.0.4", 0) == 0);
  const std::string& text = reply.body;
  INFO(text.substr(0, 3000));
  CHECK(
      sample(
          text,
          R"(deform_http_request_duration_seconds_count{route="/v1/shapes",method="POST",status="201"})") ==
      1);
  CHECK(
      sample(
          text,
          R"(deform_http_request_duration_seconds_count{route="/v1/shapes/{id}/deform",method="POST",status="200"})") ==
      3);
  CHECK(
      sample(
          text,
          R"(deform_http_request_duration_seconds_count{route="/v1/shapes/{id}",method="GET",status="404"})") ==
      1);
  CHECK(
      sample(
          text,
          R"(deform_http_request_duration_seconds_count{route="static",method="GET",status="404"})") ==
      1);
  CHECK(sample(text, R"(deform_precompute_duration_seconds_count{kind="arap"})") == 1);
  CHECK(sample(text, "deform_sessions") == 1);
  CHECK(sample(text, "deform_resident_memory_bytes") > 1e6);
  CHECK(sample(text, R"(deform_jobs{state="queued"})") == 0);
  CHECK(text.find("# TYPE deform_http_request_duration_seconds histogram") != std::string::npos);
}

TEST_CASE("With an API key the metrics need it too", "[metrics]") {
  TestServerOptions options;
  options.apiKey = "metrics-test-key-0123456789";
  TestServer server(options);
  ApiClient client(server.port());
  CHECK(client.get("/metrics").status == 401);
  CHECK(client.get("/metrics", {{"Authorization", "Bearer " + options.apiKey}}).status == 200);
}

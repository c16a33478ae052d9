// GET /metrics: the Prometheus text exposition over real HTTP.
#include <catch2/catch.hpp>
#include <regex>
#include <sstream>

#include "http_test_support.h"
#include "server/metrics.h"

using namespace deform;
using namespace deform::test;

namespace {

/// The value of the sample line `name` (with its labels, as written), or -1.
double sample(const std::string& exposition, const std::string& series) {
  std::istringstream lines(exposition);
  for (std::string line; std::getline(lines, line);)
    if (line.rfind(series + " ", 0) == 0) return std::stod(line.substr(series.size() + 1));
  return -1;
}

}  // namespace

TEST_CASE("Histograms count cumulatively per bucket", "[metrics]") {
  server::Histogram histogram;
  histogram.observe(0.0005);
  histogram.observe(0.03);
  histogram.observe(7);
  const std::string text = histogram.render("t", "a=\"b\"");
  CHECK(sample(text, R"(t_bucket{a="b",le="0.001"})") == 1);
  CHECK(sample(text, R"(t_bucket{a="b",le="0.025"})") == 1);
  CHECK(sample(text, R"(t_bucket{a="b",le="0.05"})") == 2);
  CHECK(sample(text, R"(t_bucket{a="b",le="5"})") == 2);
  CHECK(sample(text, R"(t_bucket{a="b",le="+Inf"})") == 3);
  CHECK(sample(text, R"(t_count{a="b"})") == 3);
  CHECK(sample(text, R"(t_sum{a="b"})") == Approx(7.0305));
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

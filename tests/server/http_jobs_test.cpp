// Background weight computations over real HTTP: 202 and polling, the same
// handle set not recomputed, newer handle sets winning, shapes deleted under
// a running job.
#include <catch2/catch.hpp>

#include "http_test_support.h"

using namespace deform;
using namespace deform::test;

namespace {

constexpr int kColumns = 17;  // bar(): 17×5
constexpr int kLeftMiddle = 2 * kColumns, kRightMiddle = 2 * kColumns + kColumns - 1;

/// A server that sends every handle set to a background job.
TestServerOptions backgroundOnly() {
  TestServerOptions options;
  options.backgroundWeightsWork = 0;
  return options;
}

std::string jobOf(const Reply& reply) {
  INFO(reply.body.substr(0, 400));
  REQUIRE(reply.status == 202);
  const std::string job = reply.json()["job"].get<std::string>();
  CHECK(reply.header("Location") == "/v1/jobs/" + job);
  return job;
}

}  // namespace

TEST_CASE("Large handle sets are computed by a job polled to done", "[http][jobs]") {
  TestServer server(backgroundOnly());
  ApiClient client(server.port());
  const std::string id = createShape(client, bar());
  const Reply reply =
      client.put(shapePath(id, "/handles"), pointHandlesBody({kLeftMiddle, kRightMiddle, 8}));
  const std::string job = jobOf(reply);
  CHECK(reply.json()["handles"].size() == 3);

  std::vector<double> progress;
  const Json done = waitForJob(client, job, &progress);
  REQUIRE(done["status"] == "done");
  CHECK(done["id"] == job);
  CHECK(done["progress"] == 1.0);
  for (std::size_t i = 0; i < progress.size(); ++i) {
    CHECK(progress[i] >= 0);
    CHECK(progress[i] <= 1);
    if (i > 0) CHECK(progress[i] >= progress[i - 1]);
  }
  CHECK(done["result"]["handles"] == reply.json()["handles"]);
  CHECK(done["result"]["weights"]["kkt_residual"].get<double>() >= 0);

  // Once done, the weights are the session's.
  const Json shape = client.get(shapePath(id)).json();
  CHECK(shape["weights"] == done["result"]["weights"]);
  CHECK(client.get(shapePath(id, "/weights")).status == 200);
  const Json identity = Json::array({Json::object(), Json::object(), Json::object()});
  CHECK(client.post(shapePath(id, "/deform"), lbsBody(identity)).status == 200);
}

TEST_CASE("The same handle set is never computed twice", "[http][jobs]") {
  TestServer server(backgroundOnly());
  ApiClient client(server.port());
  const std::string id = createShape(client, bar());
  const Json body = pointHandlesBody({kLeftMiddle, kRightMiddle});
  const Json first = setHandles(client, id, body);
  REQUIRE(server.app().jobs().submitted() == 1);

  // Again, the same set: the stored result at once, without a job.
  const Reply again = client.put(shapePath(id, "/handles"), body);
  REQUIRE(again.status == 200);
  CHECK(again.json() == first);
  // The same vertices named by position are the same set.
  const Reply byPoint =
      client.put(shapePath(id, "/handles"), {{"handles",
                                              {{{"type", "point"}, {"point", {0.01, 0.49}}},
                                               {{"type", "point"}, {"vertex", kRightMiddle}}}}});
  REQUIRE(byPoint.status == 200);
  CHECK(server.app().jobs().submitted() == 1);

  // Sent again while its job is queued: the same job.
  JobGate gate(server.app());
  const Json other = pointHandlesBody({kLeftMiddle});
  const std::string job = jobOf(client.put(shapePath(id, "/handles"), other));
  CHECK(jobOf(client.put(shapePath(id, "/handles"), other)) == job);
  CHECK(client.get(shapePath(id)).json()["weights_job"] == job);
  gate.open();
  CHECK(waitForJob(client, job)["status"] == "done");
  CHECK(server.app().jobs().submitted() == 3);  // the gate, and one for `other`
}

TEST_CASE("Deforming while the weights are computed is a 409 weights_pending",
          "[http][jobs][errors]") {
  TestServer server(backgroundOnly());
  JobGate gate(server.app());
  ApiClient client(server.port());
  const std::string id = createShape(client, bar());
  const std::string job =
      jobOf(client.put(shapePath(id, "/handles"), pointHandlesBody({kLeftMiddle, kRightMiddle})));

  const Json queued = client.get("/v1/jobs/" + job).json();
  CHECK(queued["status"] == "running");
  CHECK(queued["progress"] == 0.0);
  const Json identity = Json::array({Json::object(), Json::object()});
  for (const Reply& reply :
       {client.post(shapePath(id, "/deform"), lbsBody(identity)),
        client.get(shapePath(id, "/weights")), client.get(shapePath(id, "/weights/0.png"))}) {
    CHECK(reply.status == 409);
    CHECK(reply.errorCode() == "weights_pending");
  }
  gate.open();
  REQUIRE(waitForJob(client, job)["status"] == "done");
  CHECK(client.post(shapePath(id, "/deform"), lbsBody(identity)).status == 200);
}

TEST_CASE("A newer handle set supersedes the job of an older one", "[http][jobs]") {
  TestServer server(backgroundOnly());
  JobGate gate(server.app());
  ApiClient client(server.port());
  const std::string id = createShape(client, bar());
  const std::string older =
      jobOf(client.put(shapePath(id, "/handles"), pointHandlesBody({kLeftMiddle, kRightMiddle})));
  const std::string newer = jobOf(
      client.put(shapePath(id, "/handles"), pointHandlesBody({kLeftMiddle, 8, kRightMiddle})));
  gate.open();

  const Json lost = waitForJob(client, older);
  CHECK(lost["status"] == "failed");
  CHECK(lost["error"]["code"] == "superseded");
  const Json won = waitForJob(client, newer);
  REQUIRE(won["status"] == "done");
  const Json shape = client.get(shapePath(id)).json();
  CHECK(shape["handles"].size() == 3);
  CHECK(shape["handles"] == won["result"]["handles"]);
  CHECK(client.get(shapePath(id, "/weights")).json()["weights"][0].size() == 3);
}

TEST_CASE("Deleting a shape while its job waits or runs leaves the server serving",
          "[http][jobs]") {
  TestServer server(backgroundOnly());
  ApiClient client(server.port());
  const Json handles = pointHandlesBody({kLeftMiddle, kRightMiddle});

  SECTION("queued") {
    JobGate gate(server.app());
    const std::string id = createShape(client, bar());
    const std::string job = jobOf(client.put(shapePath(id, "/handles"), handles));
    REQUIRE(client.del(shapePath(id)).status == 204);
    gate.open();
    const Json failed = waitForJob(client, job);
    CHECK(failed["status"] == "failed");
    CHECK(failed["error"]["code"] == "not_found");
  }
  SECTION("running") {
    // Large enough that the job is still running when the shape goes.
    const std::string id = createShape(client, bar(41));
    const std::string job = jobOf(
        client.put(shapePath(id, "/handles"), {{"handles",
                                                {{{"type", "point"}, {"point", {0.0, 0.5}}},
                                                 {{"type", "point"}, {"point", {4.0, 0.5}}}}}}));
    REQUIRE(client.del(shapePath(id)).status == 204);
    const Json finished = waitForJob(client, job);
    INFO(finished.dump());
    CHECK((finished["status"] == "failed" || finished["status"] == "done"));
    if (finished["status"] == "failed") CHECK(finished["error"]["code"] == "not_found");
  }
  CHECK(client.get("/healthz").status == 200);
  const std::string other = createShape(client, bar(), "after");
  CHECK(client.put(shapePath(other, "/handles"), handles).status == 202);
}

TEST_CASE("An unknown job is a 404", "[http][jobs][errors]") {
  TestServer server;
  ApiClient client(server.port());
  for (const char* id : {"0123456789abcdef0123456789abcdef", "nope"}) {
    const Reply reply = client.get(std::string("/v1/jobs/") + id);
    CHECK(reply.status == 404);
    CHECK(reply.errorCode() == "not_found");
  }
}

TEST_CASE("A full job queue answers 429 with Retry-After and leaves the handles as they were",
          "[http][jobs][errors]") {
  TestServerOptions options = backgroundOnly();
  options.maxJobs = 2;
  TestServer server(options);
  JobGate gate(server.app());  // one job running
  ApiClient client(server.port());
  const std::string first = createShape(client, bar()), second = createShape(client, bar());
  const std::string queued =
      jobOf(client.put(shapePath(first, "/handles"), pointHandlesBody({kLeftMiddle})));
  const Reply full = client.put(shapePath(second, "/handles"), pointHandlesBody({kRightMiddle}));
  expectError(full, 429, "too_many_jobs", "<none>");
  CHECK(full.header("Retry-After") == "5");
  CHECK(!client.get(shapePath(second)).json().contains("handles"));
  gate.open();
  CHECK(waitForJob(client, queued)["status"] == "done");
  // Room again.
  const std::string later =
      jobOf(client.put(shapePath(second, "/handles"), pointHandlesBody({kRightMiddle})));
  CHECK(waitForJob(client, later)["status"] == "done");
}

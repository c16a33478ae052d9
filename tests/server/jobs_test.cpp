// The job registry without HTTP: results, errors, progress and order.
#include "server/jobs.h"

#include <catch2/catch.hpp>
#include <chrono>
#include <future>
#include <thread>

#include "proto/errors.h"

using namespace deform;
using namespace deform::server;
using proto::Json;

namespace {

JobSnapshot waitFor(const JobRegistry& jobs, const std::string& id) {
  for (int wait = 0; wait < 2000; ++wait) {
    const auto job = jobs.find(id);
    REQUIRE(job);
    if (job->status != proto::JobStatus::Running) return *job;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  FAIL("the job did not finish");
  return {};
}

}  // namespace

TEST_CASE("Jobs run in order and keep their result or error", "[jobs]") {
  JobRegistry jobs;
  std::promise<void> release;
  std::shared_future<void> released = release.get_future().share();
  const std::string first = jobs.submit([released](const JobRegistry::Progress& progress) {
    progress(0.5);
    released.wait();
    progress(0.25);  // progress never goes back
    return Json{{"answer", 42}};
  });
  const std::string second = jobs.submit([](const JobRegistry::Progress&) -> Json {
    throw proto::ApiError(409, "superseded", "newer");
  });
  CHECK(first.size() == 32);
  CHECK(first != second);
  CHECK(jobs.submitted() == 2);

  for (int wait = 0; wait < 2000 && jobs.find(first)->progress < 0.5; ++wait)
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  CHECK(jobs.find(first)->progress == 0.5);
  CHECK(jobs.find(first)->status == proto::JobStatus::Running);
  CHECK(jobs.find(second)->status == proto::JobStatus::Running);  // queued
  CHECK(jobs.find(second)->progress == 0);
  release.set_value();

  const JobSnapshot done = waitFor(jobs, first);
  CHECK(done.status == proto::JobStatus::Done);
  CHECK(done.progress == 1);
  CHECK(done.result == Json{{"answer", 42}});
  const JobSnapshot failed = waitFor(jobs, second);
  CHECK(failed.status == proto::JobStatus::Failed);
  CHECK(failed.error["error"]["code"] == "superseded");
  CHECK_FALSE(jobs.find("0123456789abcdef0123456789abcdef"));
}

TEST_CASE("Only the newest finished jobs are kept", "[jobs]") {
  JobRegistryOptions options;
  options.keepFinished = 2;
  JobRegistry jobs(options);
  std::vector<std::string> ids;
  for (int i = 0; i < 4; ++i)
    ids.push_back(jobs.submit([i](const JobRegistry::Progress&) { return Json(i); }));
  waitFor(jobs, ids.back());
  CHECK_FALSE(jobs.find(ids[0]));
  CHECK_FALSE(jobs.find(ids[1]));
  CHECK(jobs.find(ids[2])->result == 2);
  CHECK(jobs.find(ids[3])->result == 3);
}

TEST_CASE("Destroying the registry drops queued jobs and waits for the running one", "[jobs]") {
  std::atomic<int> ran{0};
  {
    JobRegistry jobs;
    std::promise<void> started;
    jobs.submit([&](const JobRegistry::Progress&) {
      started.set_value();
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
      ++ran;
      return Json();
    });
    for (int i = 0; i < 5; ++i)
      jobs.submit([&](const JobRegistry::Progress&) {
        ++ran;
        return Json();
      });
    started.get_future().wait();
  }
  CHECK(ran == 1);
}

TEST_CASE("A small job does not wait behind a large one", "[jobs]") {
  JobRegistryOptions options;
  options.smallJobCost = 1000;
  JobRegistry jobs(options);
  std::promise<void> release;
  std::shared_future<void> released = release.get_future().share();
  const std::string large = jobs.submit(
      [released](const JobRegistry::Progress&) {
        released.wait();
        return Json("large");
      },
      "", 1'000'000);
  const std::string queuedLarge =
      jobs.submit([](const JobRegistry::Progress&) { return Json("next large"); }, "", 2000);
  const std::string small =
      jobs.submit([](const JobRegistry::Progress&) { return Json("small"); }, "", 500);
  // The small one finishes while the large one still runs.
  const JobSnapshot done = waitFor(jobs, small);
  CHECK(done.result.get<std::string>() == "small");
  CHECK(jobs.find(large)->status == proto::JobStatus::Running);
  CHECK(jobs.find(queuedLarge)->status == proto::JobStatus::Running);  // behind the large one
  release.set_value();
  CHECK(waitFor(jobs, queuedLarge).result.get<std::string>() == "next large");
}

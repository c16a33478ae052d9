#include "server/http/heap_trimmer.h"

#include <atomic>
#include <catch2/catch.hpp>
#include <chrono>
#include <thread>

using deform::server::http::HeapTrimmer;
using namespace std::chrono_literals;

namespace {

/// Calls request() every `every` for `span`.
void keepAsking(HeapTrimmer& trimmer, std::chrono::milliseconds every,
                std::chrono::milliseconds span) {
  const auto end = std::chrono::steady_clock::now() + span;
  while (std::chrono::steady_clock::now() < end) {
    trimmer.request();
    std::this_thread::sleep_for(every);
  }
}

/// Waits up to `limit` for `count` to reach `target`.
bool reaches(const std::atomic<int>& count, int target, std::chrono::milliseconds limit) {
  const auto end = std::chrono::steady_clock::now() + limit;
  while (count.load() < target && std::chrono::steady_clock::now() < end)
    std::this_thread::sleep_for(5ms);
  return count.load() >= target;
}

}  // namespace

TEST_CASE("The heap is trimmed once requests for it pause, not between them", "[trimmer]") {
  std::atomic<int> trims{0};
  HeapTrimmer trimmer([&] { ++trims; }, 250ms, 60s);
  // A drag of a large shape: a large answer every 20 ms.
  keepAsking(trimmer, 20ms, 600ms);
  CHECK(trims.load() == 0);
  // Quiet afterwards: one trim for all of them.
  CHECK(reaches(trims, 1, 5000ms));
  std::this_thread::sleep_for(400ms);
  CHECK(trims.load() == 1);
}

TEST_CASE("Requests that come put off a trim asked for before them, until they pause",
          "[trimmer]") {
  std::atomic<int> trims{0};
  HeapTrimmer trimmer([&] { ++trims; }, 250ms, 60s);
  // A large upload asks for a trim; small drag requests follow, 5 ms each
  // with 20 ms between them (their answers too small to ask for one).
  trimmer.request();
  const auto end = std::chrono::steady_clock::now() + 700ms;
  while (std::chrono::steady_clock::now() < end) {
    {
      const HeapTrimmer::Busy busy(trimmer);
      std::this_thread::sleep_for(5ms);
    }
    std::this_thread::sleep_for(20ms);
  }
  CHECK(trims.load() == 0);
  CHECK(reaches(trims, 1, 5000ms));
}

TEST_CASE("No trim starts while a request runs, however long it takes", "[trimmer]") {
  std::atomic<int> trims{0};
  HeapTrimmer trimmer([&] { ++trims; }, 100ms, 60s);
  trimmer.request();
  {
    // The pins of a large shape, after its upload asked for a trim.
    const HeapTrimmer::Busy busy(trimmer);
    std::this_thread::sleep_for(600ms);
    CHECK(trims.load() == 0);
  }
  // Trimmed `quiet` after the request ended.
  CHECK(reaches(trims, 1, 2000ms));
}

TEST_CASE("Requests alone never trim the heap", "[trimmer]") {
  std::atomic<int> trims{0};
  HeapTrimmer trimmer([&] { ++trims; }, 50ms, 100ms);
  for (int i = 0; i < 10; ++i) {
    const HeapTrimmer::Busy busy(trimmer);
    std::this_thread::sleep_for(20ms);
  }
  std::this_thread::sleep_for(300ms);
  CHECK(trims.load() == 0);
}

TEST_CASE("A stream of trim requests that never pauses still trims now and then", "[trimmer]") {
  std::atomic<int> trims{0};
  HeapTrimmer trimmer([&] { ++trims; }, 250ms, 300ms);
  std::thread asker([&] { keepAsking(trimmer, 20ms, 1500ms); });
  // `longest` (300 ms) after the first request the trim is due however busy.
  const bool trimmed = reaches(trims, 1, 1400ms);
  asker.join();
  CHECK(trimmed);
}

TEST_CASE("A trim asked for but not yet due is dropped on shutdown", "[trimmer]") {
  std::atomic<int> trims{0};
  {
    HeapTrimmer trimmer([&] { ++trims; }, 10s, 10s);
    trimmer.request();
  }
  CHECK(trims.load() == 0);
}

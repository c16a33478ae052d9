#include "server/http/heap_trimmer.h"

#include <malloc.h>

#include <algorithm>
#include <utility>

namespace deform::server::http {
namespace {

/// Blocks up to this size come from the heap and are kept there when freed
/// (glibc's dynamic threshold starts at 128 KB and unmaps larger ones).
constexpr int kMmapThreshold = 32 << 20;
/// Free memory at the top of a heap kept without a trim.
constexpr int kTrimThreshold = 256 << 20;

std::function<void()> mallocTrim() {
  ::mallopt(M_MMAP_THRESHOLD, kMmapThreshold);
  ::mallopt(M_TRIM_THRESHOLD, kTrimThreshold);
  return [] { ::malloc_trim(0); };
}

}  // namespace

HeapTrimmer::HeapTrimmer() : HeapTrimmer(mallocTrim(), kQuiet, kLongest) {}

HeapTrimmer::HeapTrimmer(std::function<void()> trim, Clock::duration quiet,
                         Clock::duration longest)
    : trim_(std::move(trim)), quiet_(quiet), longest_(longest), thread_([this] { loop(); }) {}

HeapTrimmer::~HeapTrimmer() {
  {
    std::lock_guard lock(mutex_);
    stop_ = true;
  }
  wake_.notify_one();
  thread_.join();
}

void HeapTrimmer::request() {
  {
    std::lock_guard lock(mutex_);
    const Clock::time_point now = Clock::now();
    if (!wanted_) first_ = now;
    last_ = now;
    wanted_ = true;
  }
  wake_.notify_one();
}

void HeapTrimmer::postpone() {
  std::lock_guard lock(mutex_);
  if (wanted_) last_ = Clock::now();
}

void HeapTrimmer::loop() {
  std::unique_lock lock(mutex_);
  while (true) {
    wake_.wait(lock, [this] { return wanted_ || stop_; });
    if (stop_) return;
    // Due once requests have paused for `quiet_`, or `longest_` after the
    // first. (postpone() only moves last_ later: the wait below wakes at the
    // time due before it, and waits again.)
    const Clock::time_point due = std::min(last_ + quiet_, first_ + longest_);
    if (Clock::now() < due) {
      wake_.wait_until(lock, due, [this] { return stop_; });
      continue;  // a request meanwhile may have moved the time due
    }
    wanted_ = false;
    lock.unlock();
    trim_();
    lock.lock();
  }
}

}  // namespace deform::server::http

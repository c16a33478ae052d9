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

void HeapTrimmer::begin() {
  std::lock_guard lock(mutex_);
  ++busy_;
  if (wanted_) last_ = Clock::now();
}

void HeapTrimmer::end() {
  bool wake = false;
  {
    std::lock_guard lock(mutex_);
    --busy_;
    ++ended_;
    if (wanted_) {
      last_ = Clock::now();
      wake = busy_ == 0;  // the loop waits for `longest` while requests run
    }
  }
  if (wake) wake_.notify_one();
}

void HeapTrimmer::loop() {
  std::unique_lock lock(mutex_);
  while (true) {
    wake_.wait(lock, [this] { return wanted_ || stop_; });
    if (stop_) return;
    // Due once no request runs and they have paused for `quiet_`, or
    // `longest_` after the first request for it. (Requests only move the
    // time due later, but the end of the last one running moves it earlier:
    // the wait below wakes then, or at the time due, and looks again.)
    const Clock::time_point latest = first_ + longest_;
    const Clock::time_point due = busy_ > 0 ? latest : std::min(last_ + quiet_, latest);
    if (Clock::now() < due) {
      const std::uint64_t ended = ended_;
      wake_.wait_until(lock, due, [&] { return stop_ || (busy_ == 0 && ended_ != ended); });
      continue;
    }
    wanted_ = false;
    lock.unlock();
    trim_();
    lock.lock();
  }
}

}  // namespace deform::server::http

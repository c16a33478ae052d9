#include "server/http/heap_trimmer.h"

#include <malloc.h>

#include <chrono>

namespace deform::server::http {
namespace {

/// Trims run at most this often; requests in between share the next one.
constexpr std::chrono::milliseconds kTrimPause{200};

}  // namespace

HeapTrimmer::HeapTrimmer() : thread_([this] { loop(); }) {}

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
    wanted_ = true;
  }
  wake_.notify_one();
}

void HeapTrimmer::loop() {
  std::unique_lock lock(mutex_);
  while (true) {
    wake_.wait(lock, [this] { return wanted_ || stop_; });
    if (stop_) return;
    wanted_ = false;
    lock.unlock();
    ::malloc_trim(0);
    lock.lock();
    wake_.wait_for(lock, kTrimPause, [this] { return stop_; });
  }
}

}  // namespace deform::server::http

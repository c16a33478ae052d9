#include "server/store/flusher.h"

namespace deform::server {

Flusher::Flusher(Store& store, std::chrono::milliseconds interval, std::function<void()> upkeep)
    : store_(store), interval_(interval), upkeep_(std::move(upkeep)) {
  thread_ = std::thread([this] { loop(); });
}

Flusher::~Flusher() {
  {
    std::lock_guard lock(mutex_);
    stopping_ = true;
  }
  wake_.notify_all();
  thread_.join();
}

void Flusher::loop() {
  std::unique_lock lock(mutex_);
  while (!stopping_) {
    wake_.wait_for(lock, interval_, [this] { return stopping_; });
    if (stopping_) break;
    lock.unlock();
    store_.flush();
    if (upkeep_) upkeep_();
    lock.lock();
  }
}

}  // namespace deform::server

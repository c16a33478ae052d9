#pragma once
/// The background thread that writes changed sessions back and runs the
/// store's periodic upkeep.

#include <chrono>
#include <condition_variable>
#include <functional>
#include <mutex>
#include <thread>

#include "server/store/store.h"

namespace deform::server {

/// About once per interval: Store::flush (which writes only the sessions
/// that changed since they were last written), then `upkeep` (idle expiry,
/// the memory budget). Deforms only change sessions in memory, so no request
/// waits for the disk on the drag path.
class Flusher {
 public:
  /// Starts the thread; the first round runs one interval from now.
  Flusher(Store& store, std::chrono::milliseconds interval, std::function<void()> upkeep = {});
  /// Stops the thread (a round in progress finishes first); does not flush.
  ~Flusher();
  Flusher(const Flusher&) = delete;
  Flusher& operator=(const Flusher&) = delete;

 private:
  void loop();

  Store& store_;
  const std::chrono::milliseconds interval_;
  const std::function<void()> upkeep_;
  std::mutex mutex_;
  std::condition_variable wake_;
  bool stopping_ = false;
  std::thread thread_;
};

}  // namespace deform::server

#pragma once
/// Giving freed heap memory back to the system, off the request path.

#include <condition_variable>
#include <cstddef>
#include <mutex>
#include <thread>

namespace deform::server::http {

/// After a request or response body at least this large is freed, the heap
/// is trimmed: glibc keeps freed memory inside its arenas (a parsed 8 MB mesh
/// leaves hundreds of MB of small free blocks), and only malloc_trim hands
/// the free pages in the middle of a heap back.
constexpr std::size_t kTrimAfterBytes = std::size_t{1} << 20;

/// Returns free heap memory to the system on a thread of its own: a trim
/// takes 10–90 ms on a heap of a few hundred MB, which neither the reactor
/// nor a worker should spend.
class HeapTrimmer {
 public:
  HeapTrimmer();
  /// Stops and joins the thread (a trim under way finishes first).
  ~HeapTrimmer();
  HeapTrimmer(const HeapTrimmer&) = delete;
  HeapTrimmer& operator=(const HeapTrimmer&) = delete;

  /// Asks for a trim soon; from any thread.
  void request();

 private:
  void loop();

  std::mutex mutex_;
  std::condition_variable wake_;
  bool wanted_ = false, stop_ = false;
  std::thread thread_;
};

}  // namespace deform::server::http

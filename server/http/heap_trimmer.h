#pragma once
/// Giving freed heap memory back to the system, off the request path.

#include <chrono>
#include <condition_variable>
#include <cstddef>
#include <functional>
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
///
/// A trim waits until no trim has been asked for during `quiet`, or at most
/// `longest` after the first request of its kind: a drag of a large shape
/// answers a megabyte-sized body every few tens of milliseconds, and trimming
/// between its requests handed back the very pages the next solve needed, so
/// that each one faulted its working memory in afresh (a 99,382-vertex drag
/// took 60 ms a request instead of 29). Set up by the default constructor,
/// glibc's malloc also keeps freed blocks of up to 32 MB in the process
/// rather than unmapping them, for the same reason; the trim returns them
/// once the server is quiet.
class HeapTrimmer {
 public:
  using Clock = std::chrono::steady_clock;
  static constexpr Clock::duration kQuiet = std::chrono::milliseconds(300);
  static constexpr Clock::duration kLongest = std::chrono::seconds(5);

  /// Trims with malloc_trim, with the defaults above, and sets malloc's
  /// thresholds (M_MMAP_THRESHOLD 32 MB, M_TRIM_THRESHOLD 256 MB).
  HeapTrimmer();
  /// Calls `trim` instead (tests), with the given pauses.
  HeapTrimmer(std::function<void()> trim, Clock::duration quiet, Clock::duration longest);
  /// Stops and joins the thread (a trim under way finishes first; one asked
  /// for and not yet due is dropped).
  ~HeapTrimmer();
  HeapTrimmer(const HeapTrimmer&) = delete;
  HeapTrimmer& operator=(const HeapTrimmer&) = delete;

  /// Asks for a trim soon; from any thread.
  void request();

 private:
  void loop();

  const std::function<void()> trim_;
  const Clock::duration quiet_, longest_;
  std::mutex mutex_;
  std::condition_variable wake_;
  bool wanted_ = false, stop_ = false;
  Clock::time_point first_, last_;  // of the requests since the last trim
  std::thread thread_;
};

}  // namespace deform::server::http

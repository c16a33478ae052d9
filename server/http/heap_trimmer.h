#pragma once
/// Giving freed heap memory back to the system, off the request path.

#include <chrono>
#include <condition_variable>
#include <cstddef>
#include <cstdint>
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
/// A trim waits until the server has been quiet for `quiet`: no request in
/// progress (Busy), and none begun or ended and no trim asked for in that
/// time; or at most `longest` after the first request for it. A drag of a large shape answers a
/// megabyte-sized body every few tens of milliseconds, and a trim between
/// its requests hands back the very pages the next solve needs: each solve
/// after one faulted its working memory in afresh, or waited for the
/// arena's lock while the trim held it (a 99,382-vertex drag took 60 ms a
/// request instead of 29 with trims between its requests; with a pause of
/// 0.25–0.4 s before each request, its median solve took 47–59 ms while the
/// pauses trimmed and takes 30–33 now: docs/benchmarks.md). Set up by the
/// default constructor, glibc's malloc also keeps freed blocks of up to
/// 32 MB in the process rather than unmapping them, for the same reason;
/// the trim returns them once the server is quiet.
class HeapTrimmer {
 public:
  using Clock = std::chrono::steady_clock;
  /// Longer than a pause in a drag.
  static constexpr Clock::duration kQuiet = std::chrono::seconds(1);
  static constexpr Clock::duration kLongest = std::chrono::seconds(30);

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

  /// A request in progress, from its construction to its destruction: no
  /// trim starts meanwhile (but past `longest`), and one asked for waits
  /// until `quiet` after its end. From any thread; O(1).
  class Busy {
   public:
    explicit Busy(HeapTrimmer& trimmer) : trimmer_(trimmer) { trimmer_.begin(); }
    ~Busy() { trimmer_.end(); }
    Busy(const Busy&) = delete;
    Busy& operator=(const Busy&) = delete;

   private:
    HeapTrimmer& trimmer_;
  };

 private:
  void loop();
  void begin();
  void end();

  const std::function<void()> trim_;
  const Clock::duration quiet_, longest_;
  std::mutex mutex_;
  std::condition_variable wake_;
  bool wanted_ = false, stop_ = false;
  // Of the requests for a trim since the last one; last_ also moves on as
  // requests begin and end while a trim is wanted.
  Clock::time_point first_, last_;
  int busy_ = 0;            // requests in progress
  std::uint64_t ended_ = 0;  // requests ended, to wake the loop
  std::thread thread_;
};

}  // namespace deform::server::http

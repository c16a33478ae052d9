#pragma once
/// Wall-clock laps, for breakdowns of where a computation's time goes.

#include <chrono>

namespace deform {

/// Successive laps of wall time from its construction.
class Stopwatch {
 public:
  using Clock = std::chrono::steady_clock;

  /// Milliseconds since the previous lap (or the construction), starting the next lap.
  double lap() {
    const Clock::time_point now = Clock::now();
    const double ms = std::chrono::duration<double, std::milli>(now - last_).count();
    last_ = now;
    return ms;
  }
  /// Milliseconds since the construction.
  double total() const {
    return std::chrono::duration<double, std::milli>(Clock::now() - start_).count();
  }

 private:
  Clock::time_point start_ = Clock::now();
  Clock::time_point last_ = start_;
};

}  // namespace deform

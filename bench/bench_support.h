#pragma once
/// Small utilities of the benchmark: wall-clock timing, medians, number
/// formatting, a markdown table and a description of the machine.

#include <chrono>
#include <cstddef>
#include <string>
#include <vector>

namespace deform::bench {

using Clock = std::chrono::steady_clock;

/// Milliseconds elapsed since `start`.
double msSince(Clock::time_point start);

/// Median of `samples` (the mean of the two middle ones for an even count);
/// NaN when empty.
double median(std::vector<double> samples);

/// Times `run` `count` times; returns the median wall time in ms.
template <class Run>
double medianMs(int count, Run&& run) {
  std::vector<double> samples;
  samples.reserve(static_cast<std::size_t>(count));
  for (int i = 0; i < count; ++i) {
    const auto start = Clock::now();
    run();
    samples.push_back(msSince(start));
  }
  return median(std::move(samples));
}

/// Milliseconds with three significant digits or more: 0.123, 12.35, 1234.5.
std::string formatMs(double ms);
/// A ratio with two decimals ("1.23"), or "–" when not finite.
std::string formatRatio(double ratio);
/// An energy with six significant digits.
std::string formatEnergy(double energy);
/// An integer with thousands separators: 99,382.
std::string formatCount(long value);

/// "n cores, <CPU model>" from the runtime and /proc/cpuinfo.
std::string machineDescription();

/// A markdown table whose columns are padded to a common width, so it reads
/// aligned as plain text too. The first column is left-aligned, the others
/// right-aligned.
class Table {
 public:
  explicit Table(std::vector<std::string> header);
  /// Adds a row; it is padded or cut to the header's width.
  void addRow(std::vector<std::string> cells);
  std::string toMarkdown() const;

 private:
  std::vector<std::string> header_;
  std::vector<std::vector<std::string>> rows_;
};

}  // namespace deform::bench

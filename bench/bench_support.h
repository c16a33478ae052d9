#pragma once
/// Small utilities of the benchmark: wall-clock timing, medians, number
/// formatting, a markdown table, a description of the machine, and the
/// command-line handling every bench program shares.

#include <chrono>
#include <cstddef>
#include <functional>
#include <stdexcept>
#include <string>
#include <utility>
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
/// One number in a printf format, e.g. formatted("%.1e", 3.2e-6).
std::string formatted(const char* format, double value);
/// An energy with six significant digits.
std::string formatEnergy(double energy);
/// An integer with thousands separators: 99,382.
std::string formatCount(long value);

/// What a timing depends on besides the code, as lines to print above a
/// program's first table, each ending in a newline:
///   machine: the processor model and vendor (/proc/cpuinfo), the logical
///            CPUs online and those this process may run on (its affinity
///            mask, which taskset or a container narrows);
///   threads: OMP_NUM_THREADS and omp_get_max_threads(), OMP_WAIT_POLICY,
///            OPENBLAS_NUM_THREADS, OPENBLAS_CORETYPE, and the OpenBLAS
///            kernel in use (none when the process loaded another BLAS, or
///            none at all, as a client of the server does);
///   memory:  the kernel's transparent-huge-page mode and GLIBC_TUNABLES
///            (glibc.malloc.hugetlb=1 has malloc advise huge pages), on
///            which the cost of first touching new memory depends;
///   build:   compiler, build type and flags, sanitizers if any.
/// Unset variables are printed as "unset".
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

/// A mistake on the command line: benchMain prints it with the usage and
/// exits 2.
struct UsageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

/// `text` as a positive integer; the whole of it must be one ("5x", "0" and
/// "" are not). Throws UsageError naming `flag` otherwise.
int parsePositive(const std::string& text, const std::string& flag);

/// A comma-separated list of integers, each at least `minimum` (≥ 1), e.g.
/// "16,50". Throws UsageError naming `flag` for an item that is not such an
/// integer, or for an empty list.
std::vector<int> parseList(const std::string& text, const std::string& flag, int minimum);

/// One command-line flag of a bench program: its name and what it does.
struct Flag {
  /// A flag that takes a value: `take` is called with the argument after it.
  Flag(std::string name, std::function<void(const std::string& value)> take)
      : name(std::move(name)), take(std::move(take)) {}
  /// A flag without a value (a switch such as --exact).
  Flag(std::string name, std::function<void()> set) : name(std::move(name)), set(std::move(set)) {}

  std::string name;
  std::function<void(const std::string& value)> take;
  std::function<void()> set;
};

/// A flag whose value is a positive integer (parsePositive) stored in `target`.
Flag positiveFlag(const std::string& name, int& target);
/// A flag whose value is a list of integers ≥ `minimum` (parseList).
Flag listFlag(const std::string& name, std::vector<int>& target, int minimum);
/// A flag whose value is stored as it is.
Flag textFlag(const std::string& name, std::string& target);
/// A switch that sets `target` to true.
Flag switchFlag(const std::string& name, bool& target);

/// Reads argv[1 …] in order against `flags`. Throws UsageError for an unknown
/// argument or a missing or bad value; --help and -h stop the reading and
/// make benchMain print the usage.
void parseFlags(int argc, char** argv, const std::vector<Flag>& flags);

/// The main function of a bench program: returns what `body` (which parses
/// the arguments and runs) returns. On --help or -h (seen by parseFlags) it
/// prints `usage` and returns 0; on UsageError, "<program>: <message>" and
/// the usage on stderr, and returns 2; on any other exception,
/// "<program>: <message>" on stderr, and returns EXIT_FAILURE.
int benchMain(const char* program, const char* usage, const std::function<int()>& body);

}  // namespace deform::bench

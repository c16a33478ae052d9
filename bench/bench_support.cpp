#include "bench/bench_support.h"

#include <omp.h>
#include <sched.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <limits>
#include <sstream>

// OpenBLAS names the kernel it picked for this processor (or the one
// OPENBLAS_CORETYPE forced). Weak, so that it is null when the BLAS loaded
// (through CHOLMOD) is another one, or when there is none.
extern "C" char* openblas_get_corename(void) __attribute__((weak));

namespace deform::bench {
namespace {

/// Display width of UTF-8 text: its code points (the table's labels use
/// "≤", "×", "–", which are one column wide but several bytes long).
std::size_t displayWidth(const std::string& text) {
  std::size_t width = 0;
  for (unsigned char c : text)
    if ((c & 0xC0) != 0x80) ++width;
  return width;
}

std::string pad(const std::string& text, std::size_t width, bool left) {
  const std::size_t fill = width - std::min(width, displayWidth(text));
  return left ? text + std::string(fill, ' ') : std::string(fill, ' ') + text;
}

std::string printed(const char* format, double value) {
  char text[64];
  std::snprintf(text, sizeof text, format, value);
  return text;
}

/// The value of environment variable `name`, or "unset".
std::string environment(const char* name) {
  const char* value = std::getenv(name);
  return value ? value : "unset";
}

std::string compilerName() {
#if defined(__clang__)
  return "clang " __clang_version__;
#elif defined(__GNUC__)
  return "GCC " __VERSION__;
#else
  return "unknown compiler";
#endif
}

/// Thrown by parseFlags for --help or -h; benchMain prints the usage.
struct HelpRequested {};

}  // namespace

double msSince(Clock::time_point start) {
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

double median(std::vector<double> samples) {
  if (samples.empty()) return std::numeric_limits<double>::quiet_NaN();
  const std::size_t mid = samples.size() / 2;
  std::nth_element(samples.begin(), samples.begin() + mid, samples.end());
  if (samples.size() % 2 == 1) return samples[mid];
  const double upper = samples[mid];
  const double lower = *std::max_element(samples.begin(), samples.begin() + mid);
  return 0.5 * (lower + upper);
}

std::string formatMs(double ms) {
  if (!std::isfinite(ms)) return "–";
  if (ms < 10) return printed("%.3f", ms);
  if (ms < 1000) return printed("%.2f", ms);
  return printed("%.1f", ms);
}

std::string formatted(const char* format, double value) {
  char text[32];
  std::snprintf(text, sizeof text, format, value);
  return text;
}

std::string formatRatio(double ratio) {
  return std::isfinite(ratio) ? printed("%.2f", ratio) : "–";
}

std::string formatEnergy(double energy) {
  return std::isfinite(energy) ? printed("%.6g", energy) : "–";
}

std::string formatCount(long value) {
  std::string digits = std::to_string(value < 0 ? -value : value);
  for (int at = static_cast<int>(digits.size()) - 3; at > 0; at -= 3) digits.insert(at, ",");
  return value < 0 ? "-" + digits : digits;
}

namespace {

/// The transparent-huge-page mode the kernel uses ("always", "madvise",
/// "never"): the bracketed word of its setting, or "unknown".
std::string hugePageMode() {
  std::ifstream setting("/sys/kernel/mm/transparent_hugepage/enabled");
  std::string line;
  std::getline(setting, line);
  const auto open = line.find('['), close = line.find(']');
  if (open == std::string::npos || close == std::string::npos || close < open) return "unknown";
  return line.substr(open + 1, close - open - 1);
}

}  // namespace

std::string machineDescription() {
  std::string model = "unknown CPU", vendor;
  std::ifstream cpuinfo("/proc/cpuinfo");
  for (std::string line;
       std::getline(cpuinfo, line) && (model == "unknown CPU" || vendor.empty());) {
    const auto colon = line.find(':');
    if (colon == std::string::npos) continue;
    const auto start = line.find_first_not_of(" \t", colon + 1);
    const std::string value = start == std::string::npos ? "" : line.substr(start);
    if (line.rfind("model name", 0) == 0 && model == "unknown CPU") model = value;
    if (line.rfind("vendor_id", 0) == 0 && vendor.empty()) vendor = value;
  }
  const long online = sysconf(_SC_NPROCESSORS_ONLN);
  cpu_set_t allowed;
  CPU_ZERO(&allowed);
  const std::string usable = sched_getaffinity(0, sizeof allowed, &allowed) == 0
                                 ? std::to_string(CPU_COUNT(&allowed))
                                 : std::string("unknown");
  const char* corename = openblas_get_corename ? openblas_get_corename() : nullptr;

  std::string build = compilerName();
  build += std::string(", ") + DEFORM_BUILD_TYPE + " (" + DEFORM_BUILD_FLAGS + ")";
  if (*DEFORM_BUILD_SANITIZE) build += std::string(", sanitizers ") + DEFORM_BUILD_SANITIZE;
#ifndef NDEBUG
  build += ", assertions on";
#endif

  std::ostringstream text;
  text << "machine: " << model << (vendor.empty() ? "" : " (" + vendor + ")") << "; " << online
       << " logical CPUs online, " << usable << " usable by this process\n";
  text << "threads: OMP_NUM_THREADS=" << environment("OMP_NUM_THREADS")
       << " (omp_get_max_threads() " << omp_get_max_threads()
       << "), OMP_WAIT_POLICY=" << environment("OMP_WAIT_POLICY")
       << ", OPENBLAS_NUM_THREADS=" << environment("OPENBLAS_NUM_THREADS")
       << ", OPENBLAS_CORETYPE=" << environment("OPENBLAS_CORETYPE") << ", OpenBLAS kernel "
       << (corename ? corename : "– (no OpenBLAS in this process)") << "\n";
  text << "memory: transparent huge pages " << hugePageMode()
       << ", GLIBC_TUNABLES=" << environment("GLIBC_TUNABLES") << "\n";
  text << "build: " << build << "\n";
  return text.str();
}

Table::Table(std::vector<std::string> header) : header_(std::move(header)) {}

void Table::addRow(std::vector<std::string> cells) {
  cells.resize(header_.size());
  rows_.push_back(std::move(cells));
}

std::string Table::toMarkdown() const {
  const std::size_t columns = header_.size();
  std::vector<std::size_t> width(columns, 3);  // "---" at least
  for (std::size_t c = 0; c < columns; ++c) {
    width[c] = std::max(width[c], displayWidth(header_[c]));
    for (const auto& row : rows_) width[c] = std::max(width[c], displayWidth(row[c]));
  }
  const auto line = [&](const std::vector<std::string>& cells) {
    std::string text = "|";
    for (std::size_t c = 0; c < columns; ++c) text += " " + pad(cells[c], width[c], c == 0) + " |";
    return text + "\n";
  };
  std::string text = line(header_);
  text += "|";
  for (std::size_t c = 0; c < columns; ++c)
    text += c == 0 ? " " + std::string(width[c], '-') + " |"
                   : " " + std::string(width[c] - 1, '-') + ": |";
  text += "\n";
  for (const auto& row : rows_) text += line(row);
  return text;
}

int parsePositive(const std::string& text, const std::string& flag) {
  int value = 0;
  if (!text.empty() && text.find_first_not_of("0123456789") == std::string::npos) {
    try {
      value = std::stoi(text);
    } catch (const std::out_of_range&) {
      value = 0;
    }
  }
  if (value < 1) throw UsageError(flag + " needs a positive integer, got \"" + text + "\"");
  return value;
}

std::vector<int> parseList(const std::string& text, const std::string& flag, int minimum) {
  std::vector<int> values;
  std::stringstream stream(text);
  for (std::string item; std::getline(stream, item, ',');) {
    const std::string wanted =
        flag + ": \"" + item + "\" must be an integer ≥ " + std::to_string(minimum);
    int value = 0;
    try {
      value = parsePositive(item, flag);
    } catch (const UsageError&) {
      throw UsageError(wanted);
    }
    if (value < minimum) throw UsageError(wanted);
    values.push_back(value);
  }
  if (values.empty()) throw UsageError(flag + ": empty list");
  return values;
}

Flag positiveFlag(const std::string& name, int& target) {
  return {name, [name, &target](const std::string& value) { target = parsePositive(value, name); }};
}

Flag listFlag(const std::string& name, std::vector<int>& target, int minimum) {
  return {name, [name, &target, minimum](const std::string& value) {
            target = parseList(value, name, minimum);
          }};
}

Flag textFlag(const std::string& name, std::string& target) {
  return {name, [&target](const std::string& value) { target = value; }};
}

Flag switchFlag(const std::string& name, bool& target) {
  return {name, [&target] { target = true; }};
}

void parseFlags(int argc, char** argv, const std::vector<Flag>& flags) {
  for (int i = 1; i < argc; ++i) {
    const std::string argument = argv[i];
    if (argument == "--help" || argument == "-h") throw HelpRequested{};
    const auto flag =
        std::find_if(flags.begin(), flags.end(), [&](const Flag& f) { return f.name == argument; });
    if (flag == flags.end()) throw UsageError("unknown argument \"" + argument + "\"");
    if (!flag->take) {
      flag->set();
      continue;
    }
    if (i + 1 >= argc) throw UsageError(argument + " needs a value");
    flag->take(argv[++i]);
  }
}

int benchMain(const char* program, const char* usage, const std::function<int()>& body) {
  try {
    return body();
  } catch (const HelpRequested&) {
    std::cout << usage;
    return EXIT_SUCCESS;
  } catch (const UsageError& e) {
    std::cerr << program << ": " << e.what() << "\n" << usage;
    return 2;
  } catch (const std::exception& e) {
    std::cerr << program << ": " << e.what() << "\n";
    return EXIT_FAILURE;
  }
}

}  // namespace deform::bench

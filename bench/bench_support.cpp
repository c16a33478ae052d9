#include "bench/bench_support.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <thread>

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

std::string machineDescription() {
  std::string model = "unknown CPU";
  std::ifstream cpuinfo("/proc/cpuinfo");
  for (std::string line; std::getline(cpuinfo, line);) {
    if (line.rfind("model name", 0) != 0) continue;
    const auto colon = line.find(':');
    if (colon != std::string::npos) model = line.substr(line.find_first_not_of(" \t", colon + 1));
    break;
  }
  const unsigned cores = std::thread::hardware_concurrency();
  return std::to_string(cores) + (cores == 1 ? " core, " : " cores, ") + model;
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

}  // namespace deform::bench

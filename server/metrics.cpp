#include "server/metrics.h"

#include <unistd.h>

#include <cstdio>
#include <fstream>

namespace deform::server {

namespace {

std::string number(double value) {
  char text[32];
  std::snprintf(text, sizeof text, "%.9g", value);
  return text;
}

/// A label value with \\, " and newlines escaped.
std::string escaped(const std::string& value) {
  std::string out;
  for (const char c : value) {
    if (c == '\\' || c == '"') out += '\\';
    if (c == '\n') {
      out += "\\n";
      continue;
    }
    out += c;
  }
  return out;
}

std::string braces(const std::string& labels) { return labels.empty() ? "" : "{" + labels + "}"; }

}  // namespace

void Histogram::observe(double seconds) {
  for (std::size_t k = 0; k < kBounds.size(); ++k)
    if (seconds <= kBounds[k]) ++counts_[k];
  ++total_;
  sum_ += seconds;
}

std::string Histogram::render(const std::string& name, const std::string& labels) const {
  std::string out;
  const std::string sep = labels.empty() ? "" : ",";
  for (std::size_t k = 0; k < kBounds.size(); ++k)
    out += name + "_bucket{" + labels + sep + "le=\"" + number(kBounds[k]) + "\"} " +
           std::to_string(counts_[k]) + "\n";
  out += name + "_bucket{" + labels + sep + "le=\"+Inf\"} " + std::to_string(total_) + "\n";
  out += name + "_sum" + braces(labels) + " " + number(sum_) + "\n";
  out += name + "_count" + braces(labels) + " " + std::to_string(total_) + "\n";
  return out;
}

void Metrics::observeRequest(const std::string& route, const std::string& method, int status,
                             double seconds) {
  std::lock_guard lock(mutex_);
  requests_[{route, method, status}].observe(seconds);
}

void Metrics::observePrecompute(const std::string& kind, double seconds) {
  std::lock_guard lock(mutex_);
  precompute_[kind].observe(seconds);
}

std::string Metrics::render(const Gauges& gauges) const {
  std::string out;
  out +=
      "# HELP deform_http_request_duration_seconds Time to answer a request, by route pattern, "
      "method and status.\n";
  out += "# TYPE deform_http_request_duration_seconds histogram\n";
  {
    std::lock_guard lock(mutex_);
    for (const auto& [key, histogram] : requests_) {
      const auto& [route, method, status] = key;
      out += histogram.render("deform_http_request_duration_seconds",
                              "route=\"" + escaped(route) + "\",method=\"" + escaped(method) +
                                  "\",status=\"" + std::to_string(status) + "\"");
    }
    out +=
        "# HELP deform_precompute_duration_seconds Precomputations: pin factorizations, "
        "pin methods, weights, interpolators.\n";
    out += "# TYPE deform_precompute_duration_seconds histogram\n";
    for (const auto& [kind, histogram] : precompute_)
      out +=
          histogram.render("deform_precompute_duration_seconds", "kind=\"" + escaped(kind) + "\"");
  }
  out += "# HELP deform_sessions Shape sessions held.\n# TYPE deform_sessions gauge\n";
  out += "deform_sessions " + std::to_string(gauges.sessions) + "\n";
  out +=
      "# HELP deform_resident_memory_bytes Resident set size of the process.\n"
      "# TYPE deform_resident_memory_bytes gauge\n";
  out += "deform_resident_memory_bytes " + std::to_string(gauges.residentBytes) + "\n";
  out += "# HELP deform_jobs Background jobs by state.\n# TYPE deform_jobs gauge\n";
  out += "deform_jobs{state=\"queued\"} " + std::to_string(gauges.jobsQueued) + "\n";
  out += "deform_jobs{state=\"running\"} " + std::to_string(gauges.jobsRunning) + "\n";
  out +=
      "# HELP deform_jobs_submitted_total Background jobs submitted.\n"
      "# TYPE deform_jobs_submitted_total counter\n";
  out += "deform_jobs_submitted_total " + std::to_string(gauges.jobsSubmitted) + "\n";
  out +=
      "# HELP deform_precompute_evictions_total Sessions whose precomputations were dropped "
      "for the memory budget.\n"
      "# TYPE deform_precompute_evictions_total counter\n";
  out += "deform_precompute_evictions_total " + std::to_string(gauges.evictions) + "\n";
  out +=
      "# HELP deform_sessions_expired_total Sessions deleted after the idle expiry.\n"
      "# TYPE deform_sessions_expired_total counter\n";
  out += "deform_sessions_expired_total " + std::to_string(gauges.expirations) + "\n";
  out +=
      "# HELP deform_http_queue_depth Connections waiting for a worker thread.\n"
      "# TYPE deform_http_queue_depth gauge\n";
  out += "deform_http_queue_depth " + std::to_string(gauges.httpQueued) + "\n";
  out +=
      "# HELP deform_http_rejected_total Requests answered 503 because the work queue was "
      "full or they waited in it too long.\n"
      "# TYPE deform_http_rejected_total counter\n";
  out += "deform_http_rejected_total " + std::to_string(gauges.httpRejected) + "\n";
  return out;
}

std::uint64_t residentBytes() {
  std::ifstream statm("/proc/self/statm");
  std::uint64_t size = 0, resident = 0;
  if (!(statm >> size >> resident)) return 0;
  return resident * static_cast<std::uint64_t>(sysconf(_SC_PAGESIZE));
}

}  // namespace deform::server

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

/// The HELP and TYPE lines of a metric family.
std::string header(const std::string& name, const std::string& type, const std::string& help) {
  return "# HELP " + name + " " + help + "\n# TYPE " + name + " " + type + "\n";
}

/// A family of one unlabelled sample.
std::string single(const std::string& name, const std::string& type, const std::string& help,
                   std::uint64_t value) {
  return header(name, type, help) + name + " " + std::to_string(value) + "\n";
}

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
  std::string out = header("deform_http_request_duration_seconds", "histogram",
                           "Time to answer a request, by route pattern, method and status.");
  {
    std::lock_guard lock(mutex_);
    for (const auto& [key, histogram] : requests_) {
      const auto& [route, method, status] = key;
      out += histogram.render("deform_http_request_duration_seconds",
                              "route=\"" + escaped(route) + "\",method=\"" + escaped(method) +
                                  "\",status=\"" + std::to_string(status) + "\"");
    }
    out += header("deform_precompute_duration_seconds", "histogram",
                  "Precomputations: pin factorizations, pin methods, weights, interpolators.");
    for (const auto& [kind, histogram] : precompute_)
      out +=
          histogram.render("deform_precompute_duration_seconds", "kind=\"" + escaped(kind) + "\"");
  }
  out += single("deform_sessions", "gauge", "Shape sessions held.", gauges.sessions);
  out += single("deform_resident_memory_bytes", "gauge", "Resident set size of the process.",
                gauges.residentBytes);
  out += header("deform_jobs", "gauge", "Background jobs by state.");
  out += "deform_jobs{state=\"queued\"} " + std::to_string(gauges.jobsQueued) + "\n";
  out += "deform_jobs{state=\"running\"} " + std::to_string(gauges.jobsRunning) + "\n";
  out += single("deform_jobs_submitted_total", "counter", "Background jobs submitted.",
                gauges.jobsSubmitted);
  out += single("deform_precompute_evictions_total", "counter",
                "Sessions whose precomputations were dropped for the memory budget.", gauges.evictions);
  out += single("deform_sessions_expired_total", "counter",
                "Sessions deleted after the idle expiry.", gauges.expirations);
  out += single("deform_http_queue_depth", "gauge", "Requests waiting for a worker thread.",
                gauges.httpQueued);
  out += single("deform_http_rejected_total", "counter",
                "Requests answered 503 because the work queue was full or they waited in it too long.",
                gauges.httpRejected);
  return out;
}

std::uint64_t residentBytes() {
  std::ifstream statm("/proc/self/statm");
  std::uint64_t size = 0, resident = 0;
  if (!(statm >> size >> resident)) return 0;
  return resident * static_cast<std::uint64_t>(sysconf(_SC_PAGESIZE));
}

}  // namespace deform::server

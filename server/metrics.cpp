#include "server/metrics.h"

#include <prometheus/client_metric.h>
#include <prometheus/family.h>
#include <prometheus/histogram.h>
#include <prometheus/metric_family.h>
#include <prometheus/metric_type.h>
#include <prometheus/registry.h>
#include <prometheus/text_serializer.h>
#include <unistd.h>

#include <fstream>
#include <map>
#include <mutex>
#include <tuple>
#include <vector>

namespace deform::server {

namespace {

prometheus::Histogram::BucketBoundaries latencyBounds() {
  return {Metrics::kLatencyBounds.begin(), Metrics::kLatencyBounds.end()};
}

/// A family of samples read at scrape time: (labels, value) pairs.
prometheus::MetricFamily scraped(
    const std::string& name, prometheus::MetricType type, const std::string& help,
    const std::vector<std::pair<prometheus::ClientMetric::Label, double>>& samples) {
  prometheus::MetricFamily family;
  family.name = name;
  family.help = help;
  family.type = type;
  for (const auto& [label, value] : samples) {
    prometheus::ClientMetric metric;
    if (!label.name.empty()) metric.label.push_back(label);
    if (type == prometheus::MetricType::Counter)
      metric.counter.value = value;
    else
      metric.gauge.value = value;
    family.metric.push_back(std::move(metric));
  }
  return family;
}

/// A family of one unlabelled sample.
prometheus::MetricFamily single(const std::string& name, prometheus::MetricType type,
                                const std::string& help, double value) {
  return scraped(name, type, help, {{{}, value}});
}

}  // namespace

/// The registry and its two histogram families. Family::Add builds a label
/// map and a histogram before it looks the series up, so each series'
/// histogram is also kept here by its key: the request path then costs a map
/// look-up and the histogram's own lock. Families never drop a series, so the
/// pointers stay valid.
struct Metrics::State {
  prometheus::Registry registry;
  prometheus::Family<prometheus::Histogram>& requests =
      prometheus::BuildHistogram()
          .Name("deform_http_request_duration_seconds")
          .Help("Time to answer a request, by route pattern, method and status.")
          .Register(registry);
  prometheus::Family<prometheus::Histogram>& precompute =
      prometheus::BuildHistogram()
          .Name("deform_precompute_duration_seconds")
          .Help("Precomputations: pin factorizations, pin methods, weights, interpolators.")
          .Register(registry);
  std::mutex mutex;
  std::map<std::tuple<std::string, std::string, int>, prometheus::Histogram*> requestSeries;
  std::map<std::string, prometheus::Histogram*> precomputeSeries;
};

Metrics::Metrics() : state_(std::make_unique<State>()) {}

Metrics::~Metrics() = default;

void Metrics::observeRequest(const std::string& route, const std::string& method, int status,
                             double seconds) {
  prometheus::Histogram* histogram;
  {
    std::lock_guard lock(state_->mutex);
    auto [it, inserted] = state_->requestSeries.try_emplace({route, method, status}, nullptr);
    if (inserted)
      it->second = &state_->requests.Add(
          {{"route", route}, {"method", method}, {"status", std::to_string(status)}},
          latencyBounds());
    histogram = it->second;
  }
  histogram->Observe(seconds);
}

void Metrics::observePrecompute(const std::string& kind, double seconds) {
  prometheus::Histogram* histogram;
  {
    std::lock_guard lock(state_->mutex);
    auto [it, inserted] = state_->precomputeSeries.try_emplace(kind, nullptr);
    if (inserted) it->second = &state_->precompute.Add({{"kind", kind}}, latencyBounds());
    histogram = it->second;
  }
  histogram->Observe(seconds);
}

std::string Metrics::render(const Gauges& gauges) const {
  using prometheus::MetricType;
  // The scrape-time values are families of their own, made for this scrape
  // only: they are totals kept elsewhere, which a registered Counter (that
  // can only be incremented) could not take, and concurrent scrapes share
  // nothing but the registry.
  std::vector<prometheus::MetricFamily> families = state_->registry.Collect();
  families.push_back(single("deform_sessions", MetricType::Gauge, "Shape sessions held.",
                            static_cast<double>(gauges.sessions)));
  families.push_back(single("deform_resident_memory_bytes", MetricType::Gauge,
                            "Resident set size of the process.",
                            static_cast<double>(gauges.residentBytes)));
  families.push_back(scraped("deform_jobs", MetricType::Gauge, "Background jobs by state.",
                             {{{"state", "queued"}, static_cast<double>(gauges.jobsQueued)},
                              {{"state", "running"}, static_cast<double>(gauges.jobsRunning)}}));
  families.push_back(single("deform_jobs_submitted_total", MetricType::Counter,
                            "Background jobs submitted.",
                            static_cast<double>(gauges.jobsSubmitted)));
  families.push_back(single("deform_precompute_evictions_total", MetricType::Counter,
                            "Sessions whose precomputations were dropped for the memory budget.",
                            static_cast<double>(gauges.evictions)));
  families.push_back(single("deform_sessions_expired_total", MetricType::Counter,
                            "Sessions deleted after the idle expiry.",
                            static_cast<double>(gauges.expirations)));
  families.push_back(single("deform_http_queue_depth", MetricType::Gauge,
                            "Requests waiting for a worker thread.",
                            static_cast<double>(gauges.httpQueued)));
  families.push_back(
      single("deform_http_rejected_total", MetricType::Counter,
             "Requests answered 503 because the work queue was full or they waited in it too long.",
             static_cast<double>(gauges.httpRejected)));
  return prometheus::TextSerializer().Serialize(families);
}

std::uint64_t residentBytes() {
  std::ifstream statm("/proc/self/statm");
  std::uint64_t size = 0, resident = 0;
  if (!(statm >> size >> resident)) return 0;
  return resident * static_cast<std::uint64_t>(sysconf(_SC_PAGESIZE));
}

}  // namespace deform::server

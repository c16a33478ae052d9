#pragma once
/// What every resource's handlers share: the options (limits among them),
/// the session store, the jobs, the metrics and the weights service. Owned by
/// the App, which outlives the handlers.

#include <string>

#include "server/api/guard.h"
#include "server/app_options.h"
#include "server/http.h"
#include "server/jobs.h"
#include "server/metrics.h"
#include "server/session_store.h"
#include "server/weights_service.h"

namespace deform::server {

struct ApiContext {
  const AppOptions& options;
  const ApiLimits& limits;
  SessionStore& store;
  JobRegistry& jobs;
  Metrics& metrics;
  WeightsService& weights;
  const AccessGuard& guard;
  /// Id of the sample shape ("" when there is none); set at start-up.
  std::string sampleId;
  /// The HTTP server's queue counters for /metrics (null: none).
  const HttpQueueStats* httpStats = nullptr;
};

}  // namespace deform::server

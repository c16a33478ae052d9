#pragma once
/// The API: the resources' handlers (server/api/) over one shared context,
/// every route registered in one table, and the access guard around them.

#include <memory>
#include <string>

#include "server/api/context.h"
#include "server/api/deform.h"
#include "server/api/guard.h"
#include "server/api/meta.h"
#include "server/api/poses.h"
#include "server/api/render.h"
#include "server/api/shapes.h"
#include "server/api/skinning.h"
#include "server/app_options.h"
#include "server/http.h"
#include "server/jobs.h"
#include "server/metrics.h"
#include "server/session_store.h"
#include "server/static_files.h"
#include "server/weights_service.h"

namespace deform::server {

/// Name of the sample shape created at start-up.
inline constexpr const char* kSampleShapeName = "sample-bar";
/// The store setting that names the sample shape's id.
inline constexpr const char* kSampleKey = "sample-shape";

class App {
 public:
  /// Opens the store (reading no session but the sample) and creates the
  /// sample shape if the store has none.
  explicit App(AppOptions options);
  /// Stops the weight jobs: queued ones are dropped, running ones stop at
  /// their next cancellation check. Their handles are stored without
  /// weights, which are computed again when the session is next read
  /// (WeightsService::resume).
  ~App();
  App(const App&) = delete;
  App& operator=(const App&) = delete;

  /// Routes of the API, for an HttpServer or for calling directly in tests.
  const Router& router() const { return router_; }
  SessionStore& store() { return *store_; }
  /// Background jobs (weight computations).
  JobRegistry& jobs() { return *jobs_; }
  /// Id of the "sample-bar" session ("" when none was created or found).
  const std::string& sampleShapeId() const { return context_.sampleId; }
  /// The HTTP server's queue counters, reported by /metrics (none by default).
  void setHttpQueueStats(const HttpQueueStats* stats) { context_.httpStats = stats; }

 private:
  void registerRoutes();
  /// Times the request for /metrics and, after a change, trims the store
  /// to its memory budget.
  Response accounted(const Request& request, const Handler& next) const;
  SessionStoreOptions storeOptions() const;
  void ensureSample();

  AppOptions options_;
  std::unique_ptr<SessionStore> store_;
  // After store_, so that it goes first: running jobs use the store.
  std::unique_ptr<JobRegistry> jobs_;
  StaticFiles web_;
  /// Request and precomputation timings for GET /metrics.
  mutable Metrics metrics_;
  WeightsService weights_;
  AccessGuard guard_;
  ApiContext context_;
  MetaApi meta_;
  ShapesApi shapes_;
  DeformApi deform_;
  SkinningApi skinning_;
  PosesApi poses_;
  RenderApi render_;
  Router router_;
};

}  // namespace deform::server

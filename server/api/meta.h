#pragma once
/// /healthz, /metrics, /v1/openapi.json and /v1/schemas/{name}: what the
/// service says about itself.

#include "server/api/context.h"

namespace deform::server {

/// Version reported by /healthz.
extern const char* const kServiceVersion;

class MetaApi {
 public:
  explicit MetaApi(const ApiContext& context) : context_(context) {}

  /// GET /healthz
  Response health(const Request& request) const;
  /// GET /metrics: Prometheus text, with the store's, jobs' and HTTP
  /// queue's gauges.
  Response metrics(const Request& request) const;
  /// GET /v1/openapi.json
  Response openApi(const Request& request) const;
  /// GET /v1/schemas/{name}: "name" or "name.json".
  Response schema(const Request& request) const;

 private:
  const ApiContext& context_;
};

}  // namespace deform::server

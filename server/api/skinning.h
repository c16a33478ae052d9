#pragma once
/// /v1/shapes/{id}/handles, /weights, /weights/{j}.png and /v1/jobs/{id}:
/// skinning handles, their weights (computed now or by a job) and the jobs.

#include <cstdint>
#include <optional>

#include "server/api/context.h"

namespace deform::server {

class SkinningApi {
 public:
  explicit SkinningApi(const ApiContext& context) : context_(context) {}

  /// PUT /v1/shapes/{id}/handles: 200 with the weights when they are cheap
  /// (AppOptions::backgroundWeightsWork), 202 with a job otherwise, 429 when
  /// the job queue is full.
  Response setHandles(const Request& request) const;
  /// GET /v1/jobs/{id}
  Response getJob(const Request& request) const;
  /// GET /v1/shapes/{id}/weights: JSON or a binary #V×#H block.
  Response getWeights(const Request& request) const;
  /// GET /v1/shapes/{id}/weights/{j}.png: handle j's weights as a heat map.
  Response weightsImage(const Request& request) const;

 private:
  /// The 429 answer when a set needing a job would overfill the queue; none
  /// otherwise.
  std::optional<Response> queueFull(std::int64_t work) const;

  const ApiContext& context_;
};

}  // namespace deform::server

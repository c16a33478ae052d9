#pragma once
/// /v1/shapes/{id}/pins and /v1/shapes/{id}/deform: the pins a user holds and
/// deformations by ARAP, the pin methods (MLS, tps, ...) and linear blend
/// skinning.

#include <vector>

#include "proto/codec.h"
#include "server/api/context.h"
#include "server/http/replies.h"
#include "server/methods.h"

namespace deform::server {

class DeformApi {
 public:
  explicit DeformApi(const ApiContext& context) : context_(context) {}

  /// PUT /v1/shapes/{id}/pins: a new pin set (and its ARAP precomputation).
  Response setPins(const Request& request) const;
  /// POST /v1/shapes/{id}/deform: JSON or a binary vertex block in, either out.
  Response deform(const Request& request) const;

 private:
  Response deformArap(const Request& request, Session& session, const proto::DeformRequest& input,
                      Clock::time_point start) const;
  /// MLS, tps and the other methods driven by a PinDeformer of the pins.
  Response deformPinMethod(const Request& request, Session& session, const DeformMethod& method,
                           const proto::DeformRequest& input, Clock::time_point start) const;
  /// Linear blend skinning by the handles' transforms; the pose becomes the
  /// session's current one.
  Response deformLbs(const Request& request, Session& session, const DeformMethod& method,
                     const proto::DeformRequest& input, Clock::time_point start) const;

  const ApiContext& context_;
};

}  // namespace deform::server

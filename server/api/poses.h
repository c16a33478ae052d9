#pragma once
/// /v1/shapes/{id}/poses and /v1/shapes/{id}/interpolate: named poses of a
/// shape, and the frames between two poses (JSON, binary blocks, a PNG strip
/// or a GIF).

#include <Eigen/Core>
#include <string>
#include <vector>

#include "proto/pose_codec.h"
#include "server/api/context.h"
#include "server/http/replies.h"

namespace deform::server {

class PosesApi {
 public:
  explicit PosesApi(const ApiContext& context) : context_(context) {}

  /// POST /v1/shapes/{id}/poses: the given vertices, or the current pose.
  Response store(const Request& request) const;
  /// GET /v1/shapes/{id}/poses
  Response list(const Request& request) const;
  /// GET /v1/shapes/{id}/poses/{name}
  Response get(const Request& request) const;
  /// DELETE /v1/shapes/{id}/poses/{name}
  Response remove(const Request& request) const;
  /// POST /v1/shapes/{id}/interpolate
  Response interpolate(const Request& request) const;

 private:
  /// The frames of an interpolation and what they took.
  struct Frames {
    /// #T poses of #V×2, in the order of the request's t.
    std::vector<Eigen::MatrixX2d> poses;
    /// Building the ARAP interpolator; 0 when it was cached (or linear).
    double precomputeMs = 0;
    double framesMs = 0;
  };

  /// The frames from `from` to `to` at the request's times, all finite.
  /// @throws proto::ApiError 422 invalid_geometry (degenerate poses, overflow)
  Frames computeFrames(Session& session, const proto::InterpolateRequest& input,
                       const Eigen::MatrixX2d& from, const Eigen::MatrixX2d& to) const;
  /// The frames drawn as a PNG strip, or a GIF when that is what is accepted.
  Response framePictures(const Session& session, const proto::InterpolateRequest& input,
                         const std::vector<Eigen::MatrixX2d>& frames, bool gif,
                         Clock::time_point start) const;

  const ApiContext& context_;
};

}  // namespace deform::server

#pragma once
/// /v1/shapes/{id}/render, /v1/shapes/{id}/render.png and /v1/warp: pictures
/// of a shape's pose, and pictures warped by control points.

#include <optional>

#include "proto/image_codec.h"
#include "server/api/context.h"

namespace deform::server {

class RenderApi {
 public:
  explicit RenderApi(const ApiContext& context) : context_(context) {}

  /// POST /v1/shapes/{id}/render: options as JSON.
  Response render(const Request& request) const;
  /// GET /v1/shapes/{id}/render.png: options in the query string.
  Response renderCurrent(const Request& request) const;
  /// POST /v1/warp: an uploaded picture warped by moving least squares.
  Response warp(const Request& request) const;

 private:
  Response renderPng(Session& session, const proto::RenderRequest& input) const;
  /// The per-triangle depths a render asks for (given, or from the pins'),
  /// none when it asks for none.
  std::optional<Eigen::VectorXd> triangleDepthOf(const Mesh2& mesh, const Session::State& state,
                                                 const proto::RenderRequest& input) const;

  const ApiContext& context_;
};

}  // namespace deform::server

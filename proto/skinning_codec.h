#pragma once
/// JSON ↔ core types for skinning: handles, their weights, the jobs that
/// compute them, and the handle transforms of a linear-blend deform.
///
/// Wire forms:
///   handle     {"type": "point", "vertex": i} | {"type": "point", "point": [x, y]}
///              | {"type": "bone", "from": [x, y], "to": [x, y]}
///   resolved   {"type", "vertices": [i, ...], "rest_from": [x, y], "rest_to": [x, y]}
///   transform  [[a, b, tx], [c, d, ty]]                    any handle: x ↦ A x + t
///              | {"translate": [x, y], "rotate": degrees, "scale": s}
///                                                          any handle, about its rest point
///              | {"target": [x, y]}                        point handles: a translation
///              | {"from": [x, y], "to": [x, y], "stretch": false}
///                                                          bones: the dragged end points
/// As in codec.h, parsers name the offending value with a JSON pointer and
/// reject members the schema does not have.

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "core/render/heatmap.h"
#include "core/skinning/handles.h"
#include "core/skinning/lbs.h"
#include "proto/errors.h"
#include "proto/json_text.h"

namespace deform::proto {

// ---------------------------------------------------------------- handles

/// Most handles in one handle set.
inline constexpr int kMaxHandles = 256;

/// `PUT /v1/shapes/{id}/handles`.
/// @return #H handle specs, in request order (an empty list clears the handles)
/// @throws ApiError 400 invalid_field "/handles", "/handles/i" (not an object;
///         a point with neither or both of vertex and point),
///         "/handles/i/type" (missing, or not "point" or "bone"),
///         "/handles/i/vertex", "/handles/i/point", "/handles/i/from",
///         "/handles/i/to" (missing or of the wrong type); 413
///         payload_too_large "/handles" past kMaxHandles; 422
///         invalid_geometry for a vertex index outside the int range
std::vector<HandleSpec> parseHandlesRequest(const Json& body);

/// Figures of one weight computation (see BbwResult).
struct WeightsReport {
  /// Largest KKT violation of the QPs, in weight units.
  double kktResidual = 0;
  int iterations = 0;
  /// Whether the QPs met their tolerance within the iteration limit.
  bool converged = true;
  /// Wall time of the computation.
  double milliseconds = 0;
};

/// `[{"type", "vertices", "rest_from", "rest_to"}, ...]`.
Json handlesJson(const std::vector<Handle>& handles);

/// `{"kkt_residual", "iterations", "converged", "milliseconds"}`.
Json weightsReportJson(const WeightsReport& report);

/// The 200 answer of `PUT /v1/shapes/{id}/handles`, and a finished job's
/// result: {"handles": [resolved...], "weights": {report}}.
Json handlesResponse(const std::vector<Handle>& handles, const WeightsReport& report);

/// Adds the skinning members to a `GET /v1/shapes/{id}` body: "handles"
/// (resolved), and "weights" (the report) when they are ready or
/// "weights_job" (the job's id) while they are computed.
/// @param report  null while the weights are not ready
void addHandles(Json& shape, const std::vector<Handle>& handles, const WeightsReport* report,
                const std::string& job);

/// The 202 answer of `PUT /v1/shapes/{id}/handles`: {"job": id, "handles": [resolved...]}.
Json jobAcceptedResponse(const std::string& job, const std::vector<Handle>& handles);

// ------------------------------------------------------------------- jobs

enum class JobStatus { Running, Done, Failed };

/// "running", "done" or "failed".
const char* jobStatusName(JobStatus status);

/// `GET /v1/jobs/{id}`: {"id", "status", "progress", "result" (done),
/// "error": {"code", "message", "field"} (failed)}.
/// @param progress  fraction done, in [0, 1]
/// @param result    the result when done, else null
/// @param error     the error body ({"error": {...}}, as errorBody makes) when failed, else null
Json jobResponse(const std::string& id, JobStatus status, double progress, const Json* result,
                 const Json* error);

// ---------------------------------------------------------------- weights

/// `GET /v1/shapes/{id}/weights`: {"weights": [[w₁, …, w_H], ...]}, one row per vertex.
/// O(#V·#H).
Json weightsResponse(const Eigen::MatrixXd& weights);

/// Smallest and largest heat-map width, pixels.
inline constexpr int kMinHeatmapWidth = 16, kMaxHeatmapWidth = 4096;

/// Options of `GET /v1/shapes/{id}/weights/{j}.png` from its query
/// parameters (absent ones keep HeatmapOptions' defaults): `width`
/// (pixels, an integer in [kMinHeatmapWidth, kMaxHeatmapWidth]),
/// `wireframe` and `y_up` ("1", "true", "0" or "false").
/// @throws ApiError 400 invalid_field "/width", "/wireframe" or "/y_up"
HeatmapOptions parseHeatmapOptions(const std::optional<std::string>& width,
                                   const std::optional<std::string>& wireframe,
                                   const std::optional<std::string>& yUp);

// ------------------------------------------------------------- transforms

/// One handle transform as the client wrote it (core's HandleMotion).
using TransformSpec = HandleMotion;

/// Parses the `transforms` member of an lbs deform request.
/// @param pointer  its JSON pointer ("/transforms")
/// @throws ApiError 400 invalid_field `pointer` (not an array), "<pointer>/i"
///         (not a 2×3 matrix or an object, or members of several forms),
///         "<pointer>/i/<member>" (of the wrong type; a scale that is not
///         positive; a bone form without both ends); 422 invalid_geometry on
///         a non-finite number
std::vector<TransformSpec> parseTransforms(const Json& value, const std::string& pointer);

/// The affine map of each handle, in handle order.
/// @param specs    #H transforms, as parsed from "/transforms"
/// @param handles  the session's #H handles
/// @throws ApiError 422 invalid_geometry "/transforms" (not one per handle) or
///         "/transforms/i" (a target for a bone, or a bone's ends for a point)
std::vector<Affine2> handleTransforms(const std::vector<TransformSpec>& specs,
                                      const std::vector<Handle>& handles);

/// `POST /v1/shapes/{id}/deform` with method "lbs": {"method": "lbs",
/// "vertices", "timing_ms": {"blend", "total"}}.
/// @param method   the request's method, echoed
/// @param blendMs  the blend product alone; @param totalMs  the whole request
Json lbsDeformResponse(const std::string& method, const Eigen::MatrixX2d& vertices, double blendMs,
                       double totalMs);

}  // namespace deform::proto

#pragma once
/// Wire forms of stored poses, pose interpolation and the stateless image
/// warp:
///
///   POST /v1/shapes/{id}/poses        {"name", "vertices"?}
///   POST /v1/shapes/{id}/interpolate  {"from", "to", "t", "method", ...}
///   POST /v1/warp                     a picture, with "rest", "targets",
///                                     "variant", "alpha", "cell_size" as
///                                     query parameters or form fields

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "core/methods/mls.h"
#include "proto/json_text.h"

namespace deform::proto {

/// A pose a request names.
struct PoseRef {
  enum class Kind {
    /// The rest mesh: "rest".
    Rest,
    /// The session's current pose: "current".
    Current,
    /// A stored pose: {"pose": "<name>"}.
    Stored,
    /// Positions given in the request: {"vertices": [[x, y], ...]}.
    Vertices,
  };
  Kind kind = Kind::Rest;
  std::string name;
  /// For Vertices (its size is checked by the caller).
  Eigen::MatrixX2d vertices;
};

/// Whether `name` can name a stored pose: 1–64 characters of A–Z, a–z,
/// 0–9, '.', '_' and '-' (so that it is a path segment as it is).
bool isPoseName(const std::string& name);

/// @throws ApiError 400 invalid_field naming `pointer` (or below it)
PoseRef parsePoseRef(const Json& value, const std::string& pointer);

/// `POST /v1/shapes/{id}/poses`: a name and optionally the positions (by
/// default the current pose).
struct StorePoseRequest {
  std::string name;
  std::optional<Eigen::MatrixX2d> vertices;
};
/// @throws ApiError 400 ("/name": missing or not a pose name; "/vertices")
StorePoseRequest parseStorePoseRequest(const Json& body);

/// {"name", "vertices"} of a stored pose.
Json poseResponse(const std::string& name, const Eigen::MatrixX2d& vertices);
/// {"poses": [{"name"}, ...]}.
Json poseListResponse(const std::vector<std::string>& names);

/// Limits of interpolation requests.
struct InterpolationLimits {
  /// Accepted range of t (0 is the first pose, 1 the second; outside is
  /// extrapolation).
  double minT = -1, maxT = 2;
  /// Most frames per request.
  std::size_t maxFrames = 1000;
};

/// `POST /v1/shapes/{id}/interpolate`.
struct InterpolateRequest {
  PoseRef from, to;
  /// The times of the frames, in request order.
  std::vector<double> t;
  /// "arap" (Alexa et al. 2000) or "linear" (the vertex blend).
  std::string method = "arap";
  /// Vertex that moves on a straight line and carries its component
  /// (default: each component's area centroid does).
  std::optional<int> anchor;
  /// For a picture answer (Accept: image/png or image/gif): each frame's
  /// width in pixels (its height follows the frames' common box).
  int frameWidth = 256;
  /// For an animation: frames per second.
  double fps = 12;
};

/// @param limits  t range and frame count
/// @throws ApiError 400 ("/from", "/to", "/t", "/t/i": not finite or outside
///         [minT, maxT], more than maxFrames, "/method", "/anchor",
///         "/frame_width", "/fps")
InterpolateRequest parseInterpolateRequest(const Json& body, const InterpolationLimits& limits);

/// The core's locations in an interpolation ("from/3", "triangles/7",
/// "anchorVertex", "t") as pointers into the interpolate request.
std::string interpolationPointer(const std::string& location);

/// {"method", "frames": [{"t", "vertices"}, ...], "timing_ms": {"precompute",
/// "frames", "per_frame", "total"}}.
Json interpolateResponse(const std::string& method, const std::vector<double>& t,
                         const std::vector<Eigen::MatrixX2d>& frames, double precomputeMs,
                         double framesMs, double totalMs);

/// `POST /v1/warp`.
struct WarpRequest {
  /// #H×2 control points in the picture (pixels, y down) and where they go.
  Eigen::MatrixX2d rest, targets;
  MlsWarpOptions options;
};

/// Parses the parameters of a warp (query parameters or form fields, through
/// parametersObject): "rest" and "targets" ([[x, y], ...], required, of the
/// same length), "variant" ("rigid" default, "similarity", "affine"),
/// "alpha" ((0, 8], default 1), "cell_size" (pixels, 1–256, default 8),
/// "background" (as for renders).
/// @throws ApiError 400 naming the parameter; 422 "/targets" on a count
///         that differs from rest's
WarpRequest parseWarpParameters(const Json& params);

}  // namespace deform::proto

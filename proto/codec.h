#pragma once
/// JSON ↔ core types for every request and response of the API.
///
/// Parsers check types and shapes and name the offending value with a JSON
/// pointer ("/targets/3/1"); what is left to the core (index ranges, mesh
/// validity, pins inside the shape) comes back from it as InvalidInput with a
/// location that the caller puts under the right prefix with `locatedUnder`
/// (errors.h) or, for a request's mesh, `meshError`. A member that the
/// request's schema does not have is a 400 naming it (requireKnownMembers in
/// json_fields.h), so that a misspelt option is not taken for an absent one.
///
/// Wire forms:
///   vertices   [[x, y], ...]         numbers, finite
///   triangles  [[i, j, k], ...]      integers (ranges checked by the core)
///   pins       [{"vertex": i} | {"point": [x, y]}, ...]

#include <Eigen/Core>
#include <map>
#include <string>
#include <string_view>
#include <vector>

#include "core/mesh/mesh.h"
#include "core/mesh/mesh_io.h"
#include "core/mesh/pins.h"
#include "core/methods/arap.h"
#include "proto/binary.h"
#include "proto/errors.h"
#include "proto/json_text.h"
#include "proto/skinning_codec.h"

namespace deform::proto {

/// Query parameters as the HTTP layer passes them (name → value).
using QueryParams = std::multimap<std::string, std::string>;

// ---------------------------------------------------------------- parsing

/// Parses `[[x, y], ...]`.
/// @param value    the array
/// @param pointer  its JSON pointer, for errors ("/mesh/vertices")
/// @return #V×2 positions
/// @throws ApiError 400 invalid_field naming the element on a non-array, an
///         inner array not of length 2 or a non-number; 422 invalid_geometry on
///         a non-finite number
Eigen::MatrixX2d parseVertices(const Json& value, const std::string& pointer);

/// Deform targets: each `[x, y]`, or `{"position": [x, y], "angle": degrees}`
/// for a turning pin (counter-clockwise in a y-up frame, so clockwise on a
/// picture whose y axis points down).
/// @param angles  set to none when no target turns, else one per target in
///                radians, NaN for a target without an angle
/// @throws ApiError 400 invalid_field "<pointer>/i" (…"/position", …"/angle")
///         on a wrong shape or type; 422 on a non-finite number
void parseTargets(const Json& value, const std::string& pointer, Eigen::MatrixX2d& targets,
                  std::vector<double>& angles);

/// Parses `[[i, j, k], ...]`.
/// @return #F×3 indices (not range-checked, except that they must fit an int)
/// @throws ApiError 400 invalid_field naming the element on a non-integer or a
///         wrong length; 422 invalid_geometry "<pointer>/t" on an index
///         outside the int range
Eigen::MatrixX3i parseTriangles(const Json& value, const std::string& pointer);

/// Where a request's mesh came from.
enum class MeshSource { Json, Obj, Off };

/// `POST /v1/shapes`: exactly one of "mesh", "obj" or "off", and an optional "name".
struct CreateShapeRequest {
  std::string name;
  /// Not yet validated.
  Mesh2 mesh;
  MeshSource source = MeshSource::Json;
};

/// Name given to a shape created without one.
inline constexpr const char* kDefaultShapeName = "untitled";
/// Longest accepted shape name, in bytes.
inline constexpr std::size_t kMaxShapeNameBytes = 200;

/// @throws ApiError 400 (not an object, none or several of mesh/obj/off, wrong
///         types, a name that is not a string or longer than
///         kMaxShapeNameBytes); 422 invalid_geometry "/obj" or "/off" on
///         unreadable file text
/// @param limits  the largest mesh accepted: OBJ/OFF text is refused while
///                it is read (413 payload_too_large at /obj or /off), JSON
///                arrays by their length (at /mesh/vertices, /mesh/triangles)
CreateShapeRequest parseCreateShapeRequest(const Json& body, const MeshTextLimits& limits = {});

/// Puts an error from validating a request's mesh under the right pointer:
/// "/mesh/triangles/12" for a JSON mesh; for file text, "/obj" or "/off" with
/// the element named in the message (file text has no inner pointers).
ApiError meshError(const InvalidInput& error, MeshSource source);

/// `PUT /v1/shapes/{id}/pins`.
/// @return #P pins, in request order (an empty list clears the pins)
/// @throws ApiError 400 naming "/pins/i" for an entry with neither or both of
///         vertex and point, or "/pins/i/vertex" / "/pins/i/point/k" for a
///         wrong type; 422 invalid_geometry for a non-finite point or a
///         vertex index outside the int range
std::vector<PinSpec> parsePinsRequest(const Json& body);

/// A deformation method a deform request may name, as the parser needs to
/// know it. The server's table of methods (server/methods.h) supplies the
/// list: "lbs" blends one transform per skinning handle; every other method
/// moves the pins to targets:
///   arap            as-rigid-as-possible, iterative (Sorkine & Alexa 2007)
///   arap-two-step   the closed-form two-step variant (Igarashi et al. 2005)
///   mls-rigid, mls-similarity, mls-affine   moving least squares, mesh-free
///                   (Schaefer et al. 2006), weight exponent `alpha`
///   affine          the least-squares affine map through the pins (baseline)
///   tps             the thin-plate spline through the pins (baseline),
///                   smoothed by `regularization`
struct DeformMethodSyntax {
  std::string name;
  /// Whether its request carries "transforms" (JSON only) instead of "targets".
  bool takesTransforms = false;
};

/// `POST /v1/shapes/{id}/deform`.
struct DeformRequest {
  /// One of the names the parser was given.
  std::string method;
  /// Methods driven by pins: #P×2 target positions, in pin order.
  Eigen::MatrixX2d targets;
  ArapSolveOptions options;
  /// MLS weight exponent α (w = 1/|p − v|^2α), > 0.
  double alpha = 1;
  /// Thin-plate spline smoothing λ ≥ 0 (0 interpolates the pins exactly).
  double regularization = 0;
  /// Methods driven by transforms ("lbs"): #H handle transforms, in handle order.
  std::vector<TransformSpec> transforms;
  /// The vertices the answer carries, in this order (repeats allowed); empty
  /// for all of them in vertex order. The session's pose is the whole shape
  /// either way.
  std::vector<int> returnVertices;
};

/// Largest accepted `iterations`.
inline constexpr int kMaxIterations = 10000;
/// Largest accepted MLS `alpha`.
inline constexpr double kMaxAlpha = 8;

/// Parses the JSON form `{"method", "targets", "iterations", "tolerance",
/// "energy_type", "acceleration"}` (ARAP) or `{"method": "lbs",
/// "transforms"}`. The method is required, and so are "transforms"
/// (parseTransforms) for a method that takes them, "targets" for the others;
/// the rest default to 10
/// iterations, tolerance 1e-6, energy "elements" and the core's default
/// acceleration (ArapSolveOptions). Accelerations: "lbfgs", "anderson", "none".
/// "alpha" (MLS, a number in (0, 8], default 1) and "regularization" (tps,
/// a finite number ≥ 0, default 0) are read for every method, and so is
/// "return_vertices" (a non-empty array of integers ≥ 0; the binary form's
/// query parameter is a comma-separated list).
/// @param methods  the methods offered (server::deformMethodSyntax), in the
///                 order the unknown-method error lists them
/// @throws ApiError 400 invalid_field ("/method": missing or not one of
///         `methods`, the message listing them; "/targets";
///         "/transforms" and below (parseTransforms);
///         "/iterations": not an integer in [0, kMaxIterations];
///         "/tolerance": not a finite number ≥ 0; "/energy_type",
///         "/acceleration": not one of the names; "/return_vertices",
///         "/return_vertices/i": not an array, empty, or not an index)
DeformRequest parseDeformRequest(const Json& body, const std::vector<DeformMethodSyntax>& methods);

/// Runs `f` (a pin method's precomputation or solve), putting the core's
/// locations of its control points ("rest", "rest/i") and targets under
/// "/targets": the pins are the control points, and the targets are what the
/// request sent for them. An InvalidInput comes out as 422 invalid_geometry
/// naming the method.
template <class F>
decltype(auto) locatedAsPinMethod(const std::string& method, F&& f) {
  try {
    return f();
  } catch (const InvalidInput& e) {
    std::string location = e.location();
    if (location.rfind("rest", 0) == 0) location = "targets" + location.substr(4);
    if (location.rfind("targets", 0) != 0) location = "targets";
    throw invalidGeometry("/" + location,
                          method + ": " + e.what() + " (the pins are its control points)");
  }
}

/// Keeps the rows of `vertices` a deform answers with: `indices` in order
/// (DeformRequest::returnVertices, checked by checkReturnVertices), or all of
/// them, untouched, when it is empty. O(#indices).
void keepReturnedVertices(Eigen::MatrixX2d& vertices, const std::vector<int>& indices);
/// The rows `indices` of `vertices`, in that order (in range). O(#indices).
Eigen::MatrixX2d verticesAt(const Eigen::MatrixX2d& vertices, const std::vector<int>& indices);

/// @throws ApiError 422 invalid_geometry ("/return_vertices/i") for an index
///         ≥ vertexCount
void checkReturnVertices(const std::vector<int>& indices, int vertexCount);

/// Parses the binary form: targets as a vertex block (dtype from the `dtype`
/// parameter), the other parameters from the query string under the same
/// names as the JSON fields (and errors naming them the same way,
/// "/iterations").
/// @throws as parseDeformRequest and decodeVertices; ApiError 415
///         unsupported_media_type for a method that takes transforms ("lbs"),
///         which travel as JSON
DeformRequest parseBinaryDeformRequest(std::string_view body, const QueryParams& query,
                                       const std::vector<DeformMethodSyntax>& methods);

// ---------------------------------------------------------- serializing

/// `[[x, y], ...]`.
Json verticesJson(const Eigen::MatrixX2d& vertices);
/// `[[i, j, k], ...]`.
Json trianglesJson(const Eigen::MatrixX3i& triangles);
/// `{"vertices": ..., "triangles": ...}`.
Json meshJson(const Mesh2& mesh);

/// What the responses say about a shape; refers to the caller's data.
struct ShapeInfo {
  const std::string& id;
  const std::string& name;
  const Mesh2& mesh;
  const MeshReport& report;
};

/// `GET /healthz`: {"status": "ok", "sessions": n, "version": "..."}.
Json healthResponse(std::size_t sessions, const std::string& version);

/// `POST /v1/shapes` 201: {"id", "name", "vertex_count", "triangle_count",
/// "components", "flipped_components", "unreferenced_vertices"}.
Json createShapeResponse(const ShapeInfo& shape);

/// One entry of `GET /v1/shapes`: {"id", "name", "vertex_count", "triangle_count", "components"}.
Json shapeSummary(const ShapeInfo& shape);
Json shapeSummary(const std::string& id, const std::string& name, int vertexCount,
                  int triangleCount, int components);

/// Default and largest page of `GET /v1/shapes`.
inline constexpr int kDefaultShapePage = 100, kMaxShapePage = 1000;

/// Where a page of `GET /v1/shapes` starts and how long it is.
struct ShapePageQuery {
  int limit = kDefaultShapePage;
  /// The page holds the shapes whose ids sort after this one ("": from the first).
  std::string after;
};

/// The `limit` (an integer in [1, kMaxShapePage]) and `after` (a shape id)
/// query parameters of `GET /v1/shapes`.
/// @throws ApiError 400 invalid_field "/limit" or "/after"
ShapePageQuery parseShapePageQuery(const std::optional<std::string>& limit,
                                   const std::optional<std::string>& after);

/// `GET /v1/shapes`: {"shapes": [summaries], "next": id}, "next" (the
/// `after` of the next page) only when there are more.
Json shapeListResponse(std::vector<Json> summaries, const std::string& next = "");

/// `[{"vertex": i, "rest": [x, y]}, ...]`.
Json pinsJson(const Mesh2& mesh, const std::vector<MeshPin>& pins);

/// `GET /v1/shapes/{id}`: {"id", "name", "mesh", "components", "pins", "pose"}.
/// @param pose  #V×2 current pose
Json shapeResponse(const ShapeInfo& shape, const std::vector<MeshPin>& pins,
                   const Eigen::MatrixX2d& pose);

/// `PUT /v1/shapes/{id}/pins`: {"pins": [...], "solver": {"free_vertices",
/// "precompute_ms", "backend"}}.
/// @param deformer  the new deformer, or null when the pins were cleared
///                  (then free_vertices 0, precompute_ms 0, backend "none")
Json pinsResponse(const Mesh2& mesh, const std::vector<MeshPin>& pins, const ArapDeformer* deformer);

/// Final energy of a solve: the last iteration's, or the starting pose's when
/// no iteration ran.
double finalEnergy(const ArapResult& result);

/// `POST /v1/shapes/{id}/deform` with method "arap": {"method": "arap",
/// "vertices", "energy", "iterations", "converged",
/// "timing_ms": {"solve", "local", "global", "initial_guess", "total"}}.
/// "energy" holds the energy after each iteration, or, when none ran, the
/// one entry initialEnergy: its last entry is always finalEnergy, the
/// energy of the answered pose (the binary form's X-Energy).
/// "solve", "local", "global" and "initial_guess" are the core's timings
/// (ArapTiming; "solve" is its total).
/// @param method   the request's method, echoed
/// @param totalMs  wall time of the whole request up to serialization
Json deformResponse(const std::string& method, const ArapResult& result, double totalMs);

/// `POST /v1/shapes/{id}/deform` with a pin method other than "arap":
/// {"method", "vertices", "timing_ms": {"precompute", "solve", "total"}};
/// "precompute" is the time spent building the method's precomputation for
/// the current pins in this request (0 when it was already built).
Json pinMethodDeformResponse(const std::string& method, const Eigen::MatrixX2d& vertices,
                             double precomputeMs, double solveMs, double totalMs);

}  // namespace deform::proto

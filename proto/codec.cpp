#include "proto/codec.h"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <optional>

#include "core/base/errors.h"
#include "core/mesh/mesh_io.h"
#include "proto/errors.h"
#include "proto/json_fields.h"

namespace deform::proto {
namespace {

using namespace fields;

constexpr double kPi = 3.14159265358979323846;

/// The binary form's `angles` parameter: one entry per target, comma
/// separated, each degrees or empty (a pin that does not turn).
std::vector<double> parseAngleList(const std::string& text, Eigen::Index count) {
  std::vector<double> angles;
  std::size_t start = 0;
  for (;;) {
    const std::size_t comma = text.find(',', start);
    const std::string item = text.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
    double degrees = std::nan("");
    if (!item.empty()) {
      char* end = nullptr;
      degrees = std::strtod(item.c_str(), &end);
      if (end != item.c_str() + item.size() || !std::isfinite(degrees))
        throw invalidField("/angles", "entry " + std::to_string(angles.size()) +
                                          " must be a finite number of degrees, or empty");
    }
    angles.push_back(std::isnan(degrees) ? degrees : degrees * kPi / 180);
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  if (static_cast<Eigen::Index>(angles.size()) != count)
    throw invalidField("/angles", "expected " + std::to_string(count) + " comma-separated angles (one per target), got " +
                                      std::to_string(angles.size()));
  return angles;
}

/// `return_vertices` of the binary form: comma-separated vertex indices, "3,0,17".
std::vector<int> parseVertexIndexList(const std::string& text) {
  std::vector<int> indices;
  std::size_t start = 0;
  for (;;) {
    const std::size_t comma = text.find(',', start);
    const std::string item = text.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
    char* end = nullptr;
    errno = 0;
    const long index = std::strtol(item.c_str(), &end, 10);
    if (item.empty() || end != item.c_str() + item.size() || errno == ERANGE || index < 0 ||
        index > std::numeric_limits<int>::max())
      throw invalidField(at("/return_vertices", indices.size()),
                         "must be a vertex index, an integer >= 0");
    indices.push_back(static_cast<int>(index));
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  return indices;
}

/// `return_vertices` of the JSON form: a non-empty array of vertex indices.
std::vector<int> parseVertexIndices(const Json& value) {
  const Json& array = requireArray(value, "/return_vertices");
  if (array.empty())
    throw invalidField("/return_vertices",
                       "must name at least one vertex (leave it out for all of them)");
  std::vector<int> indices(array.size());
  for (std::size_t i = 0; i < array.size(); ++i) {
    const std::optional<int> index = array[i].is_number_integer() ? asInt(array[i]) : std::nullopt;
    if (!index || *index < 0)
      throw invalidField(at("/return_vertices", i), "must be a vertex index, an integer >= 0");
    indices[i] = *index;
  }
  return indices;
}

/// A finite coordinate. Pointers are only built on failure: this runs per vertex.
double coordinate(const Json& value, const std::string& pointer, std::size_t row, int column) {
  if (!value.is_number()) throw invalidField(at(at(pointer, row), column), "must be a number");
  const double number = value.get<double>();
  if (!std::isfinite(number))
    throw invalidGeometry(at(at(pointer, row), column), "coordinates must be finite");
  return number;
}

Mesh2 readMeshText(const Json& value, MeshSource source, const MeshTextLimits& limits) {
  const char* key = source == MeshSource::Obj ? "obj" : "off";
  const std::string pointer = std::string("/") + key;
  if (!value.is_string()) throw invalidField(pointer, "must be a string holding the file text");
  try {
    const auto& text = value.get_ref<const std::string&>();
    return source == MeshSource::Obj ? readObj(text, limits) : readOff(text, limits);
  } catch (const InvalidInput& e) {
    throw meshError(e, source);
  } catch (const TooLarge& e) {
    throw ApiError(413, "payload_too_large", e.what(), pointer);
  }
}

/// A JSON array of mesh rows longer than `limit`: 413 before it is read.
void requireAtMost(const Json& rows, long limit, const std::string& pointer, const char* what) {
  if (rows.is_array() && static_cast<long>(rows.size()) > limit)
    throw ApiError(413, "payload_too_large",
                   "the mesh has " + std::to_string(rows.size()) + " " + what + "; at most " +
                       std::to_string(limit) + " are accepted",
                   pointer);
}

/// Applies the optional deform parameters of `params` (a JSON body, or the
/// query string turned into an object) to `request`.
/// @return the entry of `methods` that the request names
const DeformMethodSyntax& applyDeformParameters(const Json& params,
                                                const std::vector<DeformMethodSyntax>& methods,
                                                DeformRequest& request) {
  const Json& method = require(params, "method", "");
  if (!method.is_string()) throw invalidField("/method", "must be a string");
  request.method = method.get<std::string>();
  const auto known = std::find_if(methods.begin(), methods.end(),
                                  [&](const auto& entry) { return entry.name == request.method; });
  if (known == methods.end()) {
    std::vector<std::string> names;
    for (const DeformMethodSyntax& entry : methods) names.push_back(entry.name);
    throw invalidField(
        "/method", "unknown method \"" + request.method + "\"; supported: " + quotedList(names));
  }
  if (const Json* iterations = find(params, "iterations")) {
    const std::optional<int> count =
        iterations->is_number_integer() ? asInt(*iterations) : std::nullopt;
    if (!count || *count < 0 || *count > kMaxIterations)
      throw invalidField("/iterations",
                         "must be an integer in [0, " + std::to_string(kMaxIterations) + "]");
    request.options.maxIterations = *count;
  }
  if (const Json* tolerance = find(params, "tolerance")) {
    if (!tolerance->is_number() || !std::isfinite(tolerance->get<double>()) ||
        tolerance->get<double>() < 0)
      throw invalidField("/tolerance", "must be a finite number >= 0");
    request.options.tolerance = tolerance->get<double>();
  }
  if (const Json* energy = find(params, "energy_type"))
    request.options.energy = choice(*energy, "/energy_type", {"elements", "spokes"}) == 0
                                 ? ArapEnergy::Elements
                                 : ArapEnergy::Spokes;
  if (const Json* acceleration = find(params, "acceleration")) {
    static const ArapAcceleration kinds[] = {ArapAcceleration::Lbfgs, ArapAcceleration::Anderson,
                                             ArapAcceleration::None};
    request.options.acceleration =
        kinds[choice(*acceleration, "/acceleration", {"lbfgs", "anderson", "none"})];
  }
  if (const Json* alpha = find(params, "alpha")) {
    if (!alpha->is_number() || !(alpha->get<double>() > 0 && alpha->get<double>() <= kMaxAlpha))
      throw invalidField("/alpha",
                         "must be a number in (0, " + std::to_string(int(kMaxAlpha)) + "]");
    request.alpha = alpha->get<double>();
  }
  if (const Json* regularization = find(params, "regularization")) {
    if (!regularization->is_number() || !std::isfinite(regularization->get<double>()) ||
        regularization->get<double>() < 0)
      throw invalidField("/regularization", "must be a finite number >= 0");
    request.regularization = regularization->get<double>();
  }
  return *known;
}

/// The query string as a JSON object: numbers where the text is a JSON
/// number, strings otherwise, so the JSON checks apply unchanged.
Json queryObject(const QueryParams& query) {
  Json object = Json::object();
  for (const auto& [key, text] : query) {
    if (object.contains(key)) continue;  // the first occurrence wins
    Json number = Json::parse(text, nullptr, /*allow_exceptions=*/false);
    object[key] = number.is_number() ? std::move(number) : Json(text);
  }
  return object;
}

}  // namespace

// ---------------------------------------------------------------- parsing

Eigen::MatrixX2d parseVertices(const Json& value, const std::string& pointer) {
  requireArray(value, pointer);
  Eigen::MatrixX2d vertices(static_cast<Eigen::Index>(value.size()), 2);
  for (std::size_t i = 0; i < value.size(); ++i) {
    const Json& row = value[i];
    if (!row.is_array() || row.size() != 2)
      throw invalidField(at(pointer, i), "must be an array [x, y]");
    vertices(static_cast<Eigen::Index>(i), 0) = coordinate(row[0], pointer, i, 0);
    vertices(static_cast<Eigen::Index>(i), 1) = coordinate(row[1], pointer, i, 1);
  }
  return vertices;
}

void parseTargets(const Json& value, const std::string& pointer, Eigen::MatrixX2d& targets,
                  std::vector<double>& angles) {
  requireArray(value, pointer);
  targets.resize(static_cast<Eigen::Index>(value.size()), 2);
  angles.clear();
  for (std::size_t i = 0; i < value.size(); ++i) {
    const Json& entry = value[i];
    const std::string here = at(pointer, i);
    if (!entry.is_object()) {
      targets.row(static_cast<Eigen::Index>(i)) = fields::point(entry, here).transpose();
      continue;
    }
    requireKnownMembers(entry, here, "a target", {"position", "angle"});
    targets.row(static_cast<Eigen::Index>(i)) =
        fields::point(require(entry, "position", here), member(here, "position")).transpose();
    if (const Json* angle = find(entry, "angle")) {
      if (angles.empty()) angles.assign(value.size(), std::nan(""));
      angles[i] = fields::number(*angle, member(here, "angle")) * kPi / 180;
    }
  }
}

Eigen::MatrixX3i parseTriangles(const Json& value, const std::string& pointer) {
  requireArray(value, pointer);
  Eigen::MatrixX3i triangles(static_cast<Eigen::Index>(value.size()), 3);
  for (std::size_t t = 0; t < value.size(); ++t) {
    const Json& row = value[t];
    if (!row.is_array() || row.size() != 3)
      throw invalidField(at(pointer, t), "must be an array [i, j, k]");
    for (int k = 0; k < 3; ++k) {
      const Json& index = row[static_cast<std::size_t>(k)];
      if (!index.is_number_integer())
        throw invalidField(at(at(pointer, t), k), "must be an integer");
      const std::optional<int> vertex = asInt(index);
      if (!vertex) throw invalidGeometry(at(pointer, t), "vertex index out of range");
      triangles(static_cast<Eigen::Index>(t), k) = *vertex;
    }
  }
  return triangles;
}

CreateShapeRequest parseCreateShapeRequest(const Json& body, const MeshTextLimits& limits) {
  requireObject(body, "", "the body");
  requireKnownMembers(body, "", "the body", {"mesh", "obj", "off", "name"});
  CreateShapeRequest request;

  int sources = 0;
  for (const char* key : {"mesh", "obj", "off"}) {
    if (!find(body, key)) continue;
    if (++sources > 1)
      throw invalidField(std::string("/") + key, "give only one of \"mesh\", \"obj\" or \"off\"");
  }
  if (sources == 0) throw invalidField("/mesh", "give one of \"mesh\", \"obj\" or \"off\"");

  if (const Json* mesh = find(body, "mesh")) {
    requireObject(*mesh, "/mesh", "\"mesh\"");
    requireKnownMembers(*mesh, "/mesh", "\"mesh\"", {"vertices", "triangles"});
    const Json& vertices = require(*mesh, "vertices", "/mesh");
    const Json& triangles = require(*mesh, "triangles", "/mesh");
    requireAtMost(vertices, limits.maxVertices, "/mesh/vertices", "vertices");
    requireAtMost(triangles, limits.maxTriangles, "/mesh/triangles", "triangles");
    request.mesh.vertices = parseVertices(vertices, "/mesh/vertices");
    request.mesh.triangles = parseTriangles(triangles, "/mesh/triangles");
    request.source = MeshSource::Json;
  } else if (const Json* obj = find(body, "obj")) {
    request.source = MeshSource::Obj;
    request.mesh = readMeshText(*obj, MeshSource::Obj, limits);
  } else {
    request.source = MeshSource::Off;
    request.mesh = readMeshText(body.at("off"), MeshSource::Off, limits);
  }

  request.name = kDefaultShapeName;
  if (const Json* name = find(body, "name")) {
    if (!name->is_string()) throw invalidField("/name", "must be a string");
    request.name = name->get<std::string>();
    if (request.name.size() > kMaxShapeNameBytes)
      throw invalidField("/name",
                         "must be at most " + std::to_string(kMaxShapeNameBytes) + " bytes long");
  }
  return request;
}

ApiError meshError(const InvalidInput& error, MeshSource source) {
  switch (source) {
    case MeshSource::Json:
      return invalidGeometry(pointerUnder("/mesh", error.location()), error.what());
    case MeshSource::Obj:
    case MeshSource::Off: {
      const std::string message = error.location().empty()
                                      ? error.what()
                                      : error.location() + ": " + std::string(error.what());
      return invalidGeometry(source == MeshSource::Obj ? "/obj" : "/off", message);
    }
  }
  return invalidGeometry("/mesh", error.what());
}

std::vector<PinSpec> parsePinsRequest(const Json& body) {
  requireObject(body, "", "the body");
  requireKnownMembers(body, "", "the body", {"pins"});
  const Json& pins = requireArray(require(body, "pins", ""), "/pins");
  std::vector<PinSpec> specs(pins.size());
  for (std::size_t i = 0; i < pins.size(); ++i) {
    const std::string pointer = at("/pins", i);
    const Json& entry = pins[i];
    requireObject(entry, pointer, "a pin");
    requireKnownMembers(entry, pointer, "a pin", {"vertex", "point"});
    const Json* vertex = find(entry, "vertex");
    const Json* point = find(entry, "point");
    if ((vertex == nullptr) == (point == nullptr))
      throw invalidField(pointer, "a pin has exactly one of \"vertex\" or \"point\"");
    if (vertex) {
      if (!vertex->is_number_integer())
        throw invalidField(member(pointer, "vertex"), "must be an integer");
      specs[i].vertex = asInt(*vertex);
      if (!specs[i].vertex)
        throw invalidGeometry(member(pointer, "vertex"), "vertex index out of range");
    } else {
      specs[i].point = fields::point(*point, member(pointer, "point"));
    }
  }
  return specs;
}

DeformRequest parseDeformRequest(const Json& body, const std::vector<DeformMethodSyntax>& methods) {
  requireObject(body, "", "the body");
  requireKnownMembers(body, "", "the body",
                      {"method", "targets", "transforms", "iterations", "tolerance", "energy_type",
                       "acceleration", "alpha", "regularization", "return_vertices"});
  DeformRequest request;
  if (const Json* subset = find(body, "return_vertices"))
    request.returnVertices = parseVertexIndices(*subset);
  if (applyDeformParameters(body, methods, request).takesTransforms)
    request.transforms = parseTransforms(require(body, "transforms", ""), "/transforms");
  else
    parseTargets(require(body, "targets", ""), "/targets", request.targets,
                 request.options.pinAngles);
  return request;
}

DeformRequest parseBinaryDeformRequest(std::string_view body, const QueryParams& query,
                                       const std::vector<DeformMethodSyntax>& methods) {
  DeformRequest request;
  const Json params = queryObject(query);
  // The targets are the body; the other members are query parameters.
  requireKnownMembers(params, "", "the query parameters",
                      {"method", "dtype", "iterations", "tolerance", "energy_type", "acceleration",
                       "alpha", "regularization", "angles", "return_vertices"});
  if (applyDeformParameters(params, methods, request).takesTransforms)
    throw ApiError(415, "unsupported_media_type",
                   "method \"" + request.method +
                       "\" takes its transforms as JSON (Content-Type application/json)");
  std::optional<std::string> dtype;
  if (const auto it = query.find("dtype"); it != query.end()) dtype = it->second;
  request.targets = decodeVertices(body, parseDtype(dtype), "/targets");
  if (const auto it = query.find("angles"); it != query.end())
    request.options.pinAngles = parseAngleList(it->second, request.targets.rows());
  if (const auto it = query.find("return_vertices"); it != query.end())
    request.returnVertices = parseVertexIndexList(it->second);
  return request;
}

Eigen::MatrixX2d verticesAt(const Eigen::MatrixX2d& vertices, const std::vector<int>& indices) {
  Eigen::MatrixX2d rows(static_cast<Eigen::Index>(indices.size()), 2);
  for (std::size_t i = 0; i < indices.size(); ++i) rows.row(static_cast<Eigen::Index>(i)) = vertices.row(indices[i]);
  return rows;
}

void keepReturnedVertices(Eigen::MatrixX2d& vertices, const std::vector<int>& indices) {
  if (!indices.empty()) vertices = verticesAt(vertices, indices);
}

void checkReturnVertices(const std::vector<int>& indices, int vertexCount) {
  for (std::size_t i = 0; i < indices.size(); ++i)
    if (indices[i] >= vertexCount)
      throw invalidGeometry(at("/return_vertices", i),
                            "vertex index " + std::to_string(indices[i]) + " out of range (the shape has " +
                                std::to_string(vertexCount) + " vertices)");
}

// ---------------------------------------------------------- serializing

Json pinMethodDeformResponse(const std::string& method, const Eigen::MatrixX2d& vertices,
                             double precomputeMs, double solveMs, double totalMs) {
  return {{"method", method},
          {"vertices", verticesJson(vertices)},
          {"timing_ms", {{"precompute", precomputeMs}, {"solve", solveMs}, {"total", totalMs}}}};
}

Json verticesJson(const Eigen::MatrixX2d& vertices) {
  Json array = Json::array();
  auto& rows = array.get_ref<Json::array_t&>();
  rows.reserve(static_cast<std::size_t>(vertices.rows()));
  for (Eigen::Index i = 0; i < vertices.rows(); ++i)
    rows.push_back(Json::array({vertices(i, 0), vertices(i, 1)}));
  return array;
}

Json trianglesJson(const Eigen::MatrixX3i& triangles) {
  Json array = Json::array();
  auto& rows = array.get_ref<Json::array_t&>();
  rows.reserve(static_cast<std::size_t>(triangles.rows()));
  for (Eigen::Index t = 0; t < triangles.rows(); ++t)
    rows.push_back(Json::array({triangles(t, 0), triangles(t, 1), triangles(t, 2)}));
  return array;
}

Json meshJson(const Mesh2& mesh) {
  return {{"vertices", verticesJson(mesh.vertices)}, {"triangles", trianglesJson(mesh.triangles)}};
}

Json healthResponse(std::size_t sessions, const std::string& version) {
  return {{"status", "ok"}, {"sessions", sessions}, {"version", version}};
}

Json shapeSummary(const std::string& id, const std::string& name, int vertexCount,
                  int triangleCount, int components) {
  return {{"id", id},
          {"name", name},
          {"vertex_count", vertexCount},
          {"triangle_count", triangleCount},
          {"components", components}};
}

Json shapeSummary(const ShapeInfo& shape) {
  return shapeSummary(shape.id, shape.name, shape.mesh.vertexCount(), shape.mesh.triangleCount(),
                      shape.report.componentCount);
}

ShapePageQuery parseShapePageQuery(const std::optional<std::string>& limit,
                                   const std::optional<std::string>& after) {
  ShapePageQuery query;
  if (limit) {
    const Json value = Json::parse(*limit, nullptr, /*allow_exceptions=*/false);
    const std::optional<int> count =
        value.is_number_integer() ? asInt(value) : std::optional<int>();
    if (!count || *count < 1 || *count > kMaxShapePage)
      throw invalidField("/limit",
                         "must be an integer in [1, " + std::to_string(kMaxShapePage) + "]");
    query.limit = *count;
  }
  if (after) {
    const bool isId = after->size() == 32 && std::all_of(after->begin(), after->end(), [](char c) {
                        return (c >= '0' && c <= '9') || (c >= 'a' && c <= 'f');
                      });
    if (!isId)
      throw invalidField("/after", "must be a shape id (32 lowercase hex digits), the \"next\" "
                                   "of the previous page");
    query.after = *after;
  }
  return query;
}

Json createShapeResponse(const ShapeInfo& shape) {
  Json response = shapeSummary(shape);
  response["flipped_components"] = shape.report.flippedComponents;
  response["unreferenced_vertices"] = shape.report.unreferencedVertices;
  return response;
}

Json shapeListResponse(std::vector<Json> summaries, const std::string& next) {
  Json body = {{"shapes", Json(std::move(summaries))}};
  if (!next.empty()) body["next"] = next;
  return body;
}

Json pinsJson(const Mesh2& mesh, const std::vector<MeshPin>& pins) {
  Json array = Json::array();
  for (const MeshPin& pin : pins) {
    const Eigen::Vector2d rest = pin.rest(mesh);
    if (pin.isVertex()) {
      array.push_back({{"vertex", pin.vertex}, {"rest", {rest.x(), rest.y()}}});
    } else {
      const Eigen::Vector3d& w = pin.barycentric;
      array.push_back({{"point", {rest.x(), rest.y()}},
                       {"rest", {rest.x(), rest.y()}},
                       {"triangle", pin.triangle},
                       {"barycentric", {w[0], w[1], w[2]}}});
    }
  }
  return array;
}

Json shapeResponse(const ShapeInfo& shape, const std::vector<MeshPin>& pins,
                   const Eigen::MatrixX2d& pose) {
  return {{"id", shape.id},
          {"name", shape.name},
          {"mesh", meshJson(shape.mesh)},
          {"components", shape.report.componentCount},
          {"pins", pinsJson(shape.mesh, pins)},
          {"pose", verticesJson(pose)}};
}

Json pinsResponse(const Mesh2& mesh, const std::vector<MeshPin>& pins, const ArapDeformer* deformer) {
  Json solver = {{"free_vertices", deformer ? deformer->freeCount() : 0},
                 {"precompute_ms", deformer ? deformer->precomputeMs() : 0.0},
                 {"backend", deformer ? deformer->solverName() : std::string("none")},
                 {"coarse_levels", deformer ? deformer->coarseLevels() : 0}};
  return {{"pins", pinsJson(mesh, pins)}, {"solver", std::move(solver)}};
}

double finalEnergy(const ArapResult& result) {
  return result.energy.empty() ? result.initialEnergy : result.energy.back();
}

Json deformResponse(const std::string& method, const ArapResult& result, double totalMs) {
  // A solve that ran no iteration (the pose was already converged, or
  // "iterations" was 0) still says what its pose's energy is.
  const std::vector<double> energy =
      result.energy.empty() ? std::vector<double>{result.initialEnergy} : result.energy;
  return {{"method", method},
          {"vertices", verticesJson(result.vertices)},
          {"energy", energy},
          {"iterations", result.iterations},
          {"converged", result.converged},
          {"relative_change",
           std::isfinite(result.relativeChange) ? Json(result.relativeChange) : Json(nullptr)},
          {"timing_ms",
           {{"solve", result.timing.total},
            {"local", result.timing.local},
            {"global", result.timing.global},
            {"initial_guess", result.timing.initialGuess},
            {"total", totalMs}}}};
}

}  // namespace deform::proto

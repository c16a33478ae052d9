#include "proto/pose_codec.h"

#include <cmath>
#include <cstdio>

#include "proto/codec.h"
#include "proto/errors.h"
#include "proto/image_codec.h"
#include "proto/json_fields.h"

namespace deform::proto {

using fields::asInt;
using fields::at;
using fields::find;
using fields::formatNumber;
using fields::require;
using fields::requireArray;
using fields::requireObject;

bool isPoseName(const std::string& name) {
  if (name.empty() || name.size() > 64) return false;
  for (const char c : name)
    if (!((c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '.' ||
          c == '_' || c == '-'))
      return false;
  return name != "." && name != "..";
}

PoseRef parsePoseRef(const Json& value, const std::string& pointer) {
  const char* expected =
      "must be \"rest\", \"current\", {\"pose\": \"<name>\"} or {\"vertices\": [[x, y], ...]}";
  PoseRef ref;
  if (value.is_string()) {
    const std::string& text = value.get_ref<const std::string&>();
    if (text == "rest") return ref;
    if (text == "current") {
      ref.kind = PoseRef::Kind::Current;
      return ref;
    }
    throw invalidField(pointer, expected);
  }
  if (!value.is_object()) throw invalidField(pointer, expected);
  fields::requireKnownMembers(value, pointer, "a pose", {"pose", "vertices"});
  const Json* pose = find(value, "pose");
  const Json* vertices = find(value, "vertices");
  if ((pose != nullptr) == (vertices != nullptr)) throw invalidField(pointer, expected);
  if (pose) {
    if (!pose->is_string() || !isPoseName(pose->get<std::string>()))
      throw invalidField(pointer + "/pose", "must be the name of a stored pose");
    ref.kind = PoseRef::Kind::Stored;
    ref.name = pose->get<std::string>();
    return ref;
  }
  ref.kind = PoseRef::Kind::Vertices;
  ref.vertices = parseVertices(*vertices, pointer + "/vertices");
  return ref;
}

StorePoseRequest parseStorePoseRequest(const Json& body) {
  requireObject(body, "", "the body");
  fields::requireKnownMembers(body, "", "the body", {"name", "vertices"});
  StorePoseRequest request;
  const Json& name = require(body, "name", "");
  if (!name.is_string() || !isPoseName(name.get<std::string>()))
    throw invalidField("/name", "must be 1–64 characters of letters, digits, '.', '_' and '-'");
  request.name = name.get<std::string>();
  if (const Json* vertices = find(body, "vertices"))
    request.vertices = parseVertices(*vertices, "/vertices");
  return request;
}

Json poseResponse(const std::string& name, const Eigen::MatrixX2d& vertices) {
  return {{"name", name}, {"vertices", verticesJson(vertices)}};
}

Json poseListResponse(const std::vector<std::string>& names) {
  Json poses = Json::array();
  for (const std::string& name : names) poses.push_back({{"name", name}});
  return {{"poses", std::move(poses)}};
}

InterpolateRequest parseInterpolateRequest(const Json& body, const InterpolationLimits& limits) {
  requireObject(body, "", "the body");
  fields::requireKnownMembers(body, "", "the body",
                              {"from", "to", "t", "method", "anchor", "frame_width", "fps"});
  InterpolateRequest request;
  request.from = parsePoseRef(require(body, "from", ""), "/from");
  request.to = parsePoseRef(require(body, "to", ""), "/to");
  const Json& t = require(body, "t", "");
  const auto checked = [&](const Json& value, const std::string& pointer) {
    if (!value.is_number()) throw invalidField(pointer, "must be a number");
    const double x = value.get<double>();
    if (!std::isfinite(x) || x < limits.minT || x > limits.maxT)
      throw invalidField(pointer, "must be a number in [" + formatNumber(limits.minT) + ", " +
                                      formatNumber(limits.maxT) + "]");
    return x;
  };
  if (t.is_array()) {
    if (t.empty()) throw invalidField("/t", "needs at least one time");
    if (t.size() > limits.maxFrames)
      throw invalidField("/t", "at most " + std::to_string(limits.maxFrames) + " frames, got " +
                                   std::to_string(t.size()));
    for (std::size_t i = 0; i < t.size(); ++i) request.t.push_back(checked(t[i], at("/t", i)));
  } else {
    request.t.push_back(checked(t, "/t"));
  }
  if (const Json* method = find(body, "method"))
    request.method =
        fields::choice(*method, "/method", {"arap", "linear"}) == 0 ? "arap" : "linear";
  if (const Json* anchor = find(body, "anchor")) {
    const std::optional<int> v = anchor->is_number_integer() ? asInt(*anchor) : std::nullopt;
    if (!v || *v < 0) throw invalidField("/anchor", "must be a vertex index (an integer ≥ 0)");
    request.anchor = *v;
  }
  if (const Json* width = find(body, "frame_width")) {
    const std::optional<int> v = width->is_number_integer() ? asInt(*width) : std::nullopt;
    if (!v || *v < 16 || *v > 2048)
      throw invalidField("/frame_width", "must be an integer in [16, 2048]");
    request.frameWidth = *v;
  }
  if (const Json* fps = find(body, "fps")) {
    if (!fps->is_number() || !(fps->get<double>() >= 1 && fps->get<double>() <= 60))
      throw invalidField("/fps", "must be a number in [1, 60]");
    request.fps = fps->get<double>();
  }
  return request;
}

Json interpolateResponse(const std::string& method, const std::vector<double>& t,
                         const std::vector<Eigen::MatrixX2d>& frames, double precomputeMs,
                         double framesMs, double totalMs) {
  Json list = Json::array();
  for (std::size_t i = 0; i < frames.size(); ++i)
    list.push_back({{"t", t[i]}, {"vertices", verticesJson(frames[i])}});
  return {{"method", method},
          {"frames", std::move(list)},
          {"timing_ms",
           {{"precompute", precomputeMs},
            {"frames", framesMs},
            {"per_frame", frames.empty() ? 0.0 : framesMs / double(frames.size())},
            {"total", totalMs}}}};
}

WarpRequest parseWarpParameters(const Json& params) {
  requireObject(params, "", "the parameters");
  fields::requireKnownMembers(params, "", "the parameters",
                              {"rest", "targets", "variant", "alpha", "cell_size", "background"});
  WarpRequest request;
  request.rest = parseVertices(require(params, "rest", ""), "/rest");
  request.targets = parseVertices(require(params, "targets", ""), "/targets");
  if (request.targets.rows() != request.rest.rows())
    throw invalidGeometry("/targets", "expected " + std::to_string(request.rest.rows()) +
                                          " targets (one per rest point), got " +
                                          std::to_string(request.targets.rows()));
  MlsOptions& mls = request.options.mls;
  if (const Json* variant = find(params, "variant")) {
    static const MlsVariant variants[] = {MlsVariant::Rigid, MlsVariant::Similarity,
                                          MlsVariant::Affine};
    mls.variant = variants[fields::choice(*variant, "/variant", {"rigid", "similarity", "affine"})];
  }
  if (const Json* alpha = find(params, "alpha")) {
    if (!alpha->is_number() || !(alpha->get<double>() > 0 && alpha->get<double>() <= kMaxAlpha))
      throw invalidField("/alpha", "must be a number in (0, 8]");
    mls.alpha = alpha->get<double>();
  }
  if (const Json* cell = find(params, "cell_size")) {
    const std::optional<int> v = cell->is_number_integer() ? asInt(*cell) : std::nullopt;
    if (!v || *v < 1 || *v > 256)
      throw invalidField("/cell_size", "must be an integer in [1, 256]");
    request.options.cellSize = *v;
  }
  if (const Json* background = find(params, "background"))
    request.options.background = parseColour(*background, "/background");
  return request;
}

std::string interpolationPointer(const std::string& location) {
  if (location.rfind("from", 0) == 0)
    return location.size() > 4 ? "/from/vertices" + location.substr(4) : "/from";
  if (location.rfind("to", 0) == 0)
    return location.size() > 2 ? "/to/vertices" + location.substr(2) : "/to";
  if (location == "anchorVertex") return "/anchor";
  if (location == "t") return "/t";
  return "/from";  // a triangle degenerate in the first pose
}

}  // namespace deform::proto

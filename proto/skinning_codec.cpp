#include "proto/skinning_codec.h"

#include <cmath>

#include "proto/codec.h"
#include "proto/json_fields.h"

namespace deform::proto {
namespace {

using namespace fields;

Json pointJson(const Eigen::Vector2d& p) { return Json::array({p.x(), p.y()}); }

const char* handleTypeName(HandleType type) { return type == HandleType::Point ? "point" : "bone"; }

HandleSpec parseHandle(const Json& entry, const std::string& pointer) {
  requireObject(entry, pointer, "a handle");
  // First against every handle's members, so that a misspelt "type" is named
  // as such; then against those of the handle's type.
  requireKnownMembers(entry, pointer, "a handle", {"type", "vertex", "point", "from", "to"});
  HandleSpec spec;
  const std::size_t type =
      choice(require(entry, "type", pointer), member(pointer, "type"), {"point", "bone"});
  if (type == 0)
    requireKnownMembers(entry, pointer, "a point handle", {"type", "vertex", "point"});
  else
    requireKnownMembers(entry, pointer, "a bone", {"type", "from", "to"});
  if (type == 0) {
    spec.type = HandleType::Point;
    const Json* vertex = find(entry, "vertex");
    const Json* position = find(entry, "point");
    if ((vertex == nullptr) == (position == nullptr))
      throw invalidField(pointer, "a point handle has exactly one of \"vertex\" or \"point\"");
    if (vertex) {
      if (!vertex->is_number_integer())
        throw invalidField(member(pointer, "vertex"), "must be an integer");
      spec.vertex = asInt(*vertex);
      if (!spec.vertex)
        throw invalidGeometry(member(pointer, "vertex"), "vertex index out of range");
    } else {
      spec.point = point(*position, member(pointer, "point"));
    }
  } else {
    spec.type = HandleType::Bone;
    spec.from = point(require(entry, "from", pointer), member(pointer, "from"));
    spec.to = point(require(entry, "to", pointer), member(pointer, "to"));
  }
  return spec;
}

Affine2 parseMatrix(const Json& value, const std::string& pointer) {
  const auto wrongShape = [&] {
    return invalidField(pointer, "a matrix transform is 2×3: [[a, b, tx], [c, d, ty]]");
  };
  if (value.size() != 2) throw wrongShape();
  Affine2 matrix;
  for (std::size_t r = 0; r < 2; ++r) {
    const Json& row = value[r];
    if (!row.is_array() || row.size() != 3) throw wrongShape();
    for (std::size_t c = 0; c < 3; ++c)
      matrix(static_cast<Eigen::Index>(r), static_cast<Eigen::Index>(c)) =
          number(row[c], at(at(pointer, r), c));
  }
  return matrix;
}

TransformSpec parseTransform(const Json& value, const std::string& pointer) {
  TransformSpec spec;
  if (value.is_array()) {
    spec.form = TransformSpec::Form::Matrix;
    spec.matrix = parseMatrix(value, pointer);
    return spec;
  }
  if (!value.is_object())
    throw invalidField(pointer,
                       "a transform is a 2×3 matrix or an object with \"translate\"/\"rotate\"/"
                       "\"scale\", \"target\", or \"from\"/\"to\"");
  requireKnownMembers(value, pointer, "a transform",
                      {"translate", "rotate", "scale", "target", "from", "to", "stretch"});
  const bool similarity = find(value, "translate") || find(value, "rotate") || find(value, "scale");
  const bool target = find(value, "target") != nullptr;
  const bool bone = find(value, "from") || find(value, "to") || find(value, "stretch");
  if (int(similarity) + int(target) + int(bone) > 1)
    throw invalidField(pointer,
                       "give one form: \"translate\"/\"rotate\"/\"scale\", \"target\", or "
                       "\"from\"/\"to\"/\"stretch\"");
  if (target) {
    spec.form = TransformSpec::Form::Target;
    spec.target = point(value.at("target"), member(pointer, "target"));
  } else if (bone) {
    spec.form = TransformSpec::Form::Bone;
    spec.from = point(require(value, "from", pointer), member(pointer, "from"));
    spec.to = point(require(value, "to", pointer), member(pointer, "to"));
    if (const Json* stretch = find(value, "stretch")) {
      if (!stretch->is_boolean())
        throw invalidField(member(pointer, "stretch"), "must be a boolean");
      spec.stretch = stretch->get<bool>();
    }
  } else {
    spec.form = TransformSpec::Form::Similarity;
    if (const Json* translate = find(value, "translate"))
      spec.translate = point(*translate, member(pointer, "translate"));
    if (const Json* rotate = find(value, "rotate"))
      spec.degrees = number(*rotate, member(pointer, "rotate"));
    if (const Json* scale = find(value, "scale")) {
      spec.scale = number(*scale, member(pointer, "scale"));
      if (!(spec.scale > 0)) throw invalidField(member(pointer, "scale"), "must be positive");
    }
  }
  return spec;
}

bool parseFlag(const std::optional<std::string>& text, const char* pointer, bool fallback) {
  if (!text) return fallback;
  if (*text == "1" || *text == "true") return true;
  if (*text == "0" || *text == "false") return false;
  throw invalidField(pointer, "must be 1, true, 0 or false");
}

}  // namespace

std::vector<HandleSpec> parseHandlesRequest(const Json& body) {
  requireObject(body, "", "the body");
  requireKnownMembers(body, "", "the body", {"handles"});
  const Json& handles = requireArray(require(body, "handles", ""), "/handles");
  if (handles.size() > static_cast<std::size_t>(kMaxHandles))
    throw ApiError(413, "payload_too_large",
                   "at most " + std::to_string(kMaxHandles) + " handles, got " +
                       std::to_string(handles.size()),
                   "/handles");
  std::vector<HandleSpec> specs;
  specs.reserve(handles.size());
  for (std::size_t i = 0; i < handles.size(); ++i)
    specs.push_back(parseHandle(handles[i], at("/handles", i)));
  return specs;
}

Json handlesJson(const std::vector<Handle>& handles) {
  Json array = Json::array();
  for (const Handle& handle : handles)
    array.push_back({{"type", handleTypeName(handle.type)},
                     {"vertices", handle.vertices},
                     {"rest_from", pointJson(handle.restFrom)},
                     {"rest_to", pointJson(handle.restTo)}});
  return array;
}

Json weightsReportJson(const WeightsReport& report) {
  return {{"kkt_residual", report.kktResidual},
          {"iterations", report.iterations},
          {"converged", report.converged},
          {"milliseconds", report.milliseconds}};
}

Json handlesResponse(const std::vector<Handle>& handles, const WeightsReport& report) {
  return {{"handles", handlesJson(handles)}, {"weights", weightsReportJson(report)}};
}

void addHandles(Json& shape, const std::vector<Handle>& handles, const WeightsReport* report,
                const std::string& job) {
  shape["handles"] = handlesJson(handles);
  if (report) shape["weights"] = weightsReportJson(*report);
  if (!report && !job.empty()) shape["weights_job"] = job;
}

Json jobAcceptedResponse(const std::string& job, const std::vector<Handle>& handles) {
  return {{"job", job}, {"handles", handlesJson(handles)}};
}

const char* jobStatusName(JobStatus status) {
  switch (status) {
    case JobStatus::Running:
      return "running";
    case JobStatus::Done:
      return "done";
    case JobStatus::Failed:
      return "failed";
  }
  return "failed";
}

Json jobResponse(const std::string& id, JobStatus status, double progress, const Json* result,
                 const Json* error) {
  Json response = {{"id", id}, {"status", jobStatusName(status)}, {"progress", progress}};
  if (result) response["result"] = *result;
  if (error && error->contains("error")) response["error"] = error->at("error");
  return response;
}

Json weightsResponse(const Eigen::MatrixXd& weights) {
  Json rows = Json::array();
  auto& array = rows.get_ref<Json::array_t&>();
  array.reserve(static_cast<std::size_t>(weights.rows()));
  std::vector<double> row(static_cast<std::size_t>(weights.cols()));
  for (Eigen::Index i = 0; i < weights.rows(); ++i) {
    for (Eigen::Index j = 0; j < weights.cols(); ++j)
      row[static_cast<std::size_t>(j)] = weights(i, j);
    array.emplace_back(row);
  }
  return {{"weights", std::move(rows)}};
}

HeatmapOptions parseHeatmapOptions(const std::optional<std::string>& width,
                                   const std::optional<std::string>& wireframe,
                                   const std::optional<std::string>& yUp) {
  HeatmapOptions options;
  if (width) {
    const Json value = Json::parse(*width, nullptr, /*allow_exceptions=*/false);
    const std::optional<int> pixels =
        value.is_number_integer() ? asInt(value) : std::optional<int>();
    if (!pixels || *pixels < kMinHeatmapWidth || *pixels > kMaxHeatmapWidth)
      throw invalidField("/width", "must be an integer in [" + std::to_string(kMinHeatmapWidth) +
                                       ", " + std::to_string(kMaxHeatmapWidth) + "]");
    options.width = *pixels;
  }
  options.wireframe = parseFlag(wireframe, "/wireframe", options.wireframe);
  options.yUp = parseFlag(yUp, "/y_up", options.yUp);
  return options;
}

std::vector<TransformSpec> parseTransforms(const Json& value, const std::string& pointer) {
  requireArray(value, pointer);
  std::vector<TransformSpec> specs;
  specs.reserve(value.size());
  for (std::size_t i = 0; i < value.size(); ++i)
    specs.push_back(parseTransform(value[i], at(pointer, i)));
  return specs;
}

std::vector<Affine2> handleTransforms(const std::vector<TransformSpec>& specs,
                                      const std::vector<Handle>& handles) {
  return locatedUnder("/transforms", [&] { return transformsOf(specs, handles); });
}

Json lbsDeformResponse(const std::string& method, const Eigen::MatrixX2d& vertices, double blendMs,
                       double totalMs) {
  return {{"method", method},
          {"vertices", verticesJson(vertices)},
          {"timing_ms", {{"blend", blendMs}, {"total", totalMs}}}};
}

}  // namespace deform::proto

#include "server/store/part_text.h"

#include <limits>
#include <stdexcept>

namespace deform::server {
namespace {

int indexOf(const proto::Json& value) {
  if (!value.is_number_integer()) throw std::runtime_error("an index is not an integer");
  const auto index = value.get<std::int64_t>();
  if (index < std::numeric_limits<int>::min() || index > std::numeric_limits<int>::max())
    throw std::runtime_error("an index is out of the int range");
  return static_cast<int>(index);
}

Eigen::Vector2d pointOf(const proto::Json& value) {
  const auto xy = value.get<std::vector<double>>();
  if (xy.size() != 2) throw std::runtime_error("a handle's rest point is not [x, y]");
  return {xy[0], xy[1]};
}

std::vector<int> indicesOf(const proto::Json& value) {
  if (!value.is_array()) throw std::runtime_error("not an array of indices");
  std::vector<int> indices;
  indices.reserve(value.size());
  for (const proto::Json& index : value) indices.push_back(indexOf(index));
  return indices;
}

MeshPin pinOf(const proto::Json& value) {
  if (!value.is_object()) return MeshPin::atVertex(indexOf(value));
  const auto weights = value.at("barycentric").get<std::vector<double>>();
  if (weights.size() != 3) throw std::runtime_error("a point pin's weights are not [a, b, c]");
  return MeshPin::inTriangle(indexOf(value.at("triangle")), {weights[0], weights[1], weights[2]});
}

Handle handleOf(const proto::Json& value) {
  Handle handle;
  const std::string type = value.at("type").get<std::string>();
  if (type != "point" && type != "bone") throw std::runtime_error("unknown handle type " + type);
  handle.type = type == "point" ? HandleType::Point : HandleType::Bone;
  handle.vertices = indicesOf(value.at("vertices"));
  handle.restFrom = pointOf(value.at("rest_from"));
  handle.restTo = pointOf(value.at("rest_to"));
  return handle;
}

}  // namespace

std::vector<MeshPin> pinsOf(const proto::Json& value) {
  if (!value.is_array()) throw std::runtime_error("the pins are not an array");
  std::vector<MeshPin> pins;
  pins.reserve(value.size());
  for (const proto::Json& pin : value) pins.push_back(pinOf(pin));
  return pins;
}

proto::Json pinsText(const std::vector<MeshPin>& pins) {
  proto::Json array = proto::Json::array();
  for (const MeshPin& pin : pins)
    if (pin.isVertex())
      array.push_back(pin.vertex);
    else
      array.push_back({{"triangle", pin.triangle},
                       {"barycentric", {pin.barycentric[0], pin.barycentric[1], pin.barycentric[2]}}});
  return array;
}

std::vector<Handle> handlesOf(const proto::Json& value) {
  if (!value.is_array()) throw std::runtime_error("the handles are not an array");
  std::vector<Handle> handles;
  handles.reserve(value.size());
  for (const proto::Json& handle : value) handles.push_back(handleOf(handle));
  return handles;
}

proto::WeightsReport weightsReportOf(const proto::Json& value) {
  proto::WeightsReport report;
  report.kktResidual = value.at("kkt_residual").get<double>();
  report.iterations = value.at("iterations").get<int>();
  // Files written before the report had it were of converged computations.
  report.converged = value.value("converged", true);
  report.milliseconds = value.at("milliseconds").get<double>();
  return report;
}

std::string encodePinsText(const std::vector<MeshPin>& pins) { return proto::dumpJson(pinsText(pins)); }

std::vector<MeshPin> decodePinsText(std::string_view text) { return pinsOf(proto::parseJson(text)); }

std::string encodeHandlesText(const std::vector<Handle>& handles) {
  return proto::dumpJson(proto::handlesJson(handles));
}

std::vector<Handle> decodeHandlesText(std::string_view text) {
  return handlesOf(proto::parseJson(text));
}

std::string encodeWeightsReportText(const proto::WeightsReport& report) {
  return proto::dumpJson(proto::weightsReportJson(report));
}

proto::WeightsReport decodeWeightsReportText(std::string_view text) {
  return weightsReportOf(proto::parseJson(text));
}

}  // namespace deform::server

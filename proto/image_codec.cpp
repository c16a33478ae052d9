#include "proto/image_codec.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>

#include "proto/errors.h"
#include "proto/json_fields.h"

namespace deform::proto {

using fields::asInt;
using fields::at;
using fields::find;
using fields::formatNumber;
using fields::requireArray;
using fields::requireObject;

namespace {

/// A finite number in [low, high] (an open end when `openLow`).
double boundedNumber(const Json& params, const char* key, double fallback, double low, double high,
                     bool openLow = false) {
  const Json* value = find(params, key);
  if (!value) return fallback;
  const std::string pointer = std::string("/") + key;
  if (!value->is_number()) throw invalidField(pointer, "must be a number");
  const double x = value->get<double>();
  const bool aboveLow = openLow ? x > low : x >= low;
  if (!std::isfinite(x) || !aboveLow || x > high) {
    const std::string range = (openLow ? "(" : "[") + formatNumber(low) + ", " +
                              (std::isinf(high) ? std::string("∞)") : formatNumber(high) + "]");
    throw invalidField(pointer, "must be a number in " + range);
  }
  return x;
}

bool flag(const Json& params, const char* key) {
  const Json* value = find(params, key);
  if (!value) return false;
  if (value->is_boolean()) return value->get<bool>();
  if (value->is_number_integer() &&
      (value->get<std::int64_t>() == 0 || value->get<std::int64_t>() == 1))
    return value->get<std::int64_t>() == 1;
  throw invalidField(std::string("/") + key, "must be true or false");
}

int renderSide(const Json& params, const char* key) {
  const Json* value = find(params, key);
  if (!value) return 0;
  const std::optional<int> side = value->is_number_integer() ? asInt(*value) : std::nullopt;
  if (!side || *side < 0 || *side > kMaxRenderSide)
    throw invalidField(std::string("/") + key,
                       "must be an integer in [0, " + std::to_string(kMaxRenderSide) + "]");
  return *side;
}

Viewport parseBox(const Json& value, const std::string& pointer) {
  if (!value.is_array() || value.size() != 4)
    throw invalidField(pointer, "must be an array [x0, y0, x1, y1]");
  double c[4];
  for (std::size_t k = 0; k < 4; ++k) c[k] = fields::number(value[k], at(pointer, k));
  if (!(c[2] > c[0] && c[3] > c[1])) throw invalidField(pointer, "needs x0 < x1 and y0 < y1");
  return Viewport::box(c[0], c[1], c[2], c[3]);
}

int hexDigit(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  return -1;
}

Eigen::VectorXd parseNumbers(const Json& value, const std::string& pointer) {
  requireArray(value, pointer);
  Eigen::VectorXd numbers(static_cast<Eigen::Index>(value.size()));
  for (std::size_t k = 0; k < value.size(); ++k)
    numbers[static_cast<Eigen::Index>(k)] = fields::number(value[k], at(pointer, k));
  return numbers;
}

}  // namespace

std::array<std::uint8_t, 4> parseColour(const Json& value, const std::string& pointer) {
  const char* expected =
      "must be \"transparent\", \"#rrggbb\", \"#rrggbbaa\" or [r, g, b(, a)] with 0–255 channels";
  if (value.is_string()) {
    std::string text = value.get<std::string>();
    if (text == "transparent") return {0, 0, 0, 0};
    if (!text.empty() && text.front() == '#') text.erase(0, 1);
    if (text.size() != 6 && text.size() != 8) throw invalidField(pointer, expected);
    std::array<std::uint8_t, 4> colour = {0, 0, 0, 255};
    for (std::size_t k = 0; k < text.size() / 2; ++k) {
      const int high = hexDigit(text[2 * k]), low = hexDigit(text[2 * k + 1]);
      if (high < 0 || low < 0) throw invalidField(pointer, expected);
      colour[k] = static_cast<std::uint8_t>(high * 16 + low);
    }
    return colour;
  }
  if (value.is_array() && (value.size() == 3 || value.size() == 4)) {
    std::array<std::uint8_t, 4> colour = {0, 0, 0, 255};
    for (std::size_t k = 0; k < value.size(); ++k) {
      const Json& c = value[k];
      const std::optional<int> channel = c.is_number_integer() ? asInt(c) : std::nullopt;
      if (!channel || *channel < 0 || *channel > 255) throw invalidField(at(pointer, k), expected);
      colour[k] = static_cast<std::uint8_t>(*channel);
    }
    return colour;
  }
  throw invalidField(pointer, expected);
}

Json parametersObject(const QueryParams& query, const std::vector<std::string>& textKeys) {
  Json object = Json::object();
  for (const auto& [key, text] : query) {
    if (object.contains(key)) continue;
    // An array is read as one even for a text key ("background=[255,255,255]").
    const bool keepText = std::find(textKeys.begin(), textKeys.end(), key) != textKeys.end() &&
                          (text.empty() || text.front() != '[');
    Json value = keepText ? Json() : Json::parse(text, nullptr, /*allow_exceptions=*/false);
    object[key] = keepText || value.is_discarded() || value.is_object() || value.is_string()
                      ? Json(text)
                      : std::move(value);
  }
  return object;
}

CutoutRequest parseCutoutParameters(const Json& params) {
  requireObject(params, "", "the parameters");
  fields::requireKnownMembers(params, "", "the parameters",
                              {"name", "alpha_threshold", "color_tolerance", "min_speck_area",
                               "simplify", "expand", "density", "max_area", "min_angle"});
  CutoutRequest request;
  if (const Json* name = find(params, "name")) {
    if (!name->is_string()) throw invalidField("/name", "must be a string");
    request.name = name->get<std::string>();
    if (request.name.size() > kMaxShapeNameBytes)
      throw invalidField("/name",
                         "must be at most " + std::to_string(kMaxShapeNameBytes) + " bytes long");
  }
  CutoutOptions& cutout = request.cutout;
  cutout.alphaThreshold =
      boundedNumber(params, "alpha_threshold", cutout.alphaThreshold, 0, 1, /*openLow=*/true);
  cutout.colorTolerance =
      boundedNumber(params, "color_tolerance", cutout.colorTolerance, 0, std::nextafter(1.0, 0.0));
  cutout.minSpeckArea = boundedNumber(params, "min_speck_area", cutout.minSpeckArea, 0,
                                      std::numeric_limits<double>::infinity());
  cutout.simplifyTolerance = boundedNumber(params, "simplify", cutout.simplifyTolerance, 0, 16);
  cutout.expand = boundedNumber(params, "expand", cutout.expand, 0, 64);

  MeshingOptions& meshing = request.meshing;
  if (const Json* density = find(params, "density")) {
    std::vector<std::string> names;
    for (const DensityPreset& preset : kDensityPresets) names.emplace_back(preset.name);
    meshing.maxArea = kDensityPresets[fields::choice(*density, "/density", names)].maxArea;
  }
  meshing.maxArea = boundedNumber(params, "max_area", meshing.maxArea, 0,
                                  std::numeric_limits<double>::infinity(), /*openLow=*/true);
  meshing.minAngleDegrees = boundedNumber(params, "min_angle", meshing.minAngleDegrees, 1, 30);
  return request;
}

Json cutoutParametersJson(const CutoutRequest& request) {
  return {{"alpha_threshold", request.cutout.alphaThreshold},
          {"color_tolerance", request.cutout.colorTolerance},
          {"min_speck_area", request.cutout.minSpeckArea},
          {"simplify", request.cutout.simplifyTolerance},
          {"expand", request.cutout.expand},
          {"max_area", request.meshing.maxArea},
          {"min_angle", request.meshing.minAngleDegrees}};
}

RenderRequest parseRenderRequest(const Json& body) {
  requireObject(body, "", "the body");
  fields::requireKnownMembers(body, "", "the render request",
                              {"width", "height", "viewport", "box", "background", "wireframe",
                               "pins", "handles", "heatmap", "heatmap_opacity", "vertices",
                               "triangle_depth", "pin_depth"});
  RenderRequest request;
  RenderOptions& options = request.options;
  options.width = renderSide(body, "width");
  options.height = renderSide(body, "height");
  if (const Json* viewport = find(body, "viewport")) {
    if (viewport->is_object()) {
      fields::requireKnownMembers(*viewport, "/viewport", "an object viewport", {"box"});
      const Json* box = find(*viewport, "box");
      if (!box)
        throw invalidField("/viewport", "an object viewport must be {\"box\": [x0, y0, x1, y1]}");
      options.viewport = parseBox(*box, "/viewport/box");
    } else {
      const std::size_t kind = fields::choice(*viewport, "/viewport", {"fit", "source"});
      options.viewport = kind == 0 ? Viewport::fit() : Viewport::source();
    }
  }
  if (const Json* box = find(body, "box")) {
    if (find(body, "viewport")) throw invalidField("/box", "give either viewport or box, not both");
    options.viewport = parseBox(*box, "/box");
  }
  if (const Json* background = find(body, "background"))
    options.background = parseColour(*background, "/background");
  options.wireframe = flag(body, "wireframe");
  request.pins = flag(body, "pins");
  request.handles = flag(body, "handles");
  if (const Json* heatmap = find(body, "heatmap")) {
    const std::optional<int> j = heatmap->is_number_integer() ? asInt(*heatmap) : std::nullopt;
    if (!j || *j < 0) throw invalidField("/heatmap", "must be a handle index (an integer ≥ 0)");
    request.heatmap = *j;
  }
  options.valueOpacity = boundedNumber(body, "heatmap_opacity", options.valueOpacity, 0, 1);
  if (const Json* vertices = find(body, "vertices"))
    request.vertices = parseVertices(*vertices, "/vertices");
  if (const Json* depth = find(body, "triangle_depth"))
    request.triangleDepth = parseNumbers(*depth, "/triangle_depth");
  if (const Json* depth = find(body, "pin_depth")) {
    if (request.triangleDepth)
      throw invalidField("/pin_depth", "give either triangle_depth or pin_depth, not both");
    request.pinDepth = parseNumbers(*depth, "/pin_depth");
  }
  return request;
}

}  // namespace deform::proto

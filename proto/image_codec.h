#pragma once
/// Wire forms of the picture side of the API: the parameters of a shape made
/// from an image (`POST /v1/shapes` with an image body), and render requests
/// (`POST /v1/shapes/{id}/render` as JSON, `GET .../render.png` as query
/// parameters under the same names).
///
/// Query parameters and multipart form fields are read through
/// parametersObject, so each has one parser and one set of error pointers
/// ("/max_area", "/viewport").

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "core/cutout/cgal_mesher.h"
#include "core/cutout/cutout.h"
#include "core/render/raster.h"
#include "proto/codec.h"
#include "proto/json_text.h"

namespace deform::proto {

/// Query parameters (or form fields) as a JSON object: a value that reads as
/// JSON (a number, true, false, an array) is taken as such, any other as a
/// string; the names in `textKeys` stay strings (a colour "000000" is not
/// the number 0) unless they are written as an array ("[255, 255, 255]"). The first of repeated
/// names wins.
Json parametersObject(const QueryParams& query, const std::vector<std::string>& textKeys = {});

/// A colour: "transparent", "#rrggbb", "#rrggbbaa" (the "#" may be left
/// out), or [r, g, b] / [r, g, b, a] with channels 0–255; straight alpha.
/// @throws ApiError 400 invalid_field `pointer` (or an element below it)
std::array<std::uint8_t, 4> parseColour(const Json& value, const std::string& pointer);

/// Named mesh densities: largest triangle area in square pixels.
struct DensityPreset {
  const char* name;
  double maxArea;
};
inline constexpr DensityPreset kDensityPresets[] = {{"coarse", 256}, {"normal", 64}, {"fine", 16}};

/// Name given to a shape made from an image without one.
inline constexpr const char* kDefaultCutoutName = "cut-out";

/// `POST /v1/shapes` with an image.
struct CutoutRequest {
  std::string name = kDefaultCutoutName;
  CutoutOptions cutout;
  MeshingOptions meshing;
};

/// Parses the mesher's parameters, all optional:
///   name             string, at most kMaxShapeNameBytes
///   alpha_threshold  (0, 1]     the region is alpha ≥ this (default 0.5)
///   color_tolerance  [0, 1)     for images with no transparency (0.1)
///   min_speck_area   ≥ 0 px²    smaller pieces and holes are dropped (16)
///   simplify         [0, 16] px outline simplification tolerance (0.5)
///   expand           [0, 64] px outline growth (2)
///   density          "coarse" | "normal" | "fine" (256, 64, 16 px² triangles)
///   max_area         > 0 px²    largest triangle area; overrides density
///   min_angle        [1, 30]°   smallest triangle angle (25)
/// @throws ApiError 400 invalid_field naming the parameter ("/expand")
CutoutRequest parseCutoutParameters(const Json& params);

/// The parameters the shape was meshed with, as the response reports them.
Json cutoutParametersJson(const CutoutRequest& request);

/// A render request, before the session fills in what depends on it.
struct RenderRequest {
  /// Size, viewport, background and wireframe; markers, depth and values
  /// are left to the caller.
  RenderOptions options;
  /// Mark the pins (at their positions in the drawn pose).
  bool pins = false;
  /// Mark the skinning handles (point handles at their vertex, bones by
  /// their end points, in the drawn pose).
  bool handles = false;
  /// Show handle j's weight over the shape.
  std::optional<int> heatmap;
  /// #V×2 pose to draw instead of the current one.
  std::optional<Eigen::MatrixX2d> vertices;
  /// #F depths, one per triangle: larger is drawn on top.
  std::optional<Eigen::VectorXd> triangleDepth;
  /// #P depths, one per pin: each triangle takes the depth of the pin
  /// nearest its rest centroid (the puppet tools' pin depth).
  std::optional<Eigen::VectorXd> pinDepth;
};

/// Parses `{"width", "height", "viewport", "box", "background", "wireframe",
/// "pins", "handles", "heatmap", "heatmap_opacity", "vertices",
/// "triangle_depth", "pin_depth"}`, all optional:
///   width, height    integers in [0, kMaxRenderSide]; 0 or absent follows
///                    the viewport (see RenderOptions)
///   viewport         "fit" (default) | "source" | {"box": [x0, y0, x1, y1]}
///   box              [x0, y0, x1, y1], the same as viewport {"box": ...}
///   background       "transparent" (default), "#rrggbb", "#rrggbbaa" (the
///                    "#" may be left out), or [r, g, b] / [r, g, b, a] in 0–255
///   wireframe, pins, handles   booleans (default false)
///   heatmap          handle index ≥ 0; heatmap_opacity in [0, 1] (0.75)
///   vertices         [[x, y], ...] pose to draw
///   triangle_depth   [d, ...] one finite number per triangle
///   pin_depth        [d, ...] one finite number per pin (not with triangle_depth)
/// Sizes of vertices and depths are checked by the caller against the session.
/// @throws ApiError 400 invalid_field / 422 invalid_geometry naming the member
RenderRequest parseRenderRequest(const Json& body);

}  // namespace deform::proto

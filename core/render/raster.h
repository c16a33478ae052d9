#pragma once
/// Rendering a deformed, textured shape to an 8-bit RGBA image.

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <utility>
#include <vector>

#include "core/base/image_rgba8.h"
#include "core/mesh/mesh.h"

namespace deform {

/// The rectangle of the pose plane that the picture shows.
struct Viewport {
  enum class Kind {
    /// The bounding box of the deformed shape plus a margin of 3% of its
    /// larger side (and room for the markers).
    Fit,
    /// The texture's frame (0,0)–(texture width, height); by default also
    /// its size in pixels.
    Source,
    /// The rectangle (x0,y0)–(x1,y1) below.
    Box,
  };
  Kind kind = Kind::Fit;
  /// For Box: the rectangle shown, in pose units (pixels, y down), x0 < x1
  /// and y0 < y1.
  double x0 = 0, y0 = 0, x1 = 0, y1 = 0;

  static Viewport fit() { return {}; }
  static Viewport source() { return {Kind::Source}; }
  static Viewport box(double x0, double y0, double x1, double y1) {
    return {Kind::Box, x0, y0, x1, y1};
  }
};

/// Largest width or height renderTextured produces, in pixels.
constexpr int kMaxRenderSide = 8192;

struct RenderOptions {
  /// Output size in pixels, each in [0, kMaxRenderSide]. When both are 0 the
  /// size is the viewport's extent at one pixel per pose unit (Source: the
  /// texture's size); when one is 0 it follows the viewport's aspect ratio.
  /// With both given, Fit widens its rectangle to the output's aspect ratio
  /// (the shape is centred, never distorted), while Source and Box map their
  /// rectangle onto the whole output (possibly stretched).
  int width = 0, height = 0;
  Viewport viewport;
  /// Colour under the shape, straight-alpha RGBA (default transparent).
  std::array<std::uint8_t, 4> background = {0, 0, 0, 0};
  /// Draw the deformed mesh's edges as thin dark lines over everything.
  bool wireframe = false;
  /// Points to mark (e.g. pins), in pose units: dark dots in a white ring,
  /// drawn last.
  std::vector<Eigen::Vector2d> markers;
  /// Segments to mark (e.g. bones), in pose units: dark lines in a white
  /// casing, drawn last but under the markers.
  std::vector<std::pair<Eigen::Vector2d, Eigen::Vector2d>> segments;
  /// Optional #F per-triangle depth (finite): a triangle of larger depth is
  /// drawn over one of smaller depth; at equal depth the larger triangle
  /// index is on top. Null: all depths 0, so overlap follows triangle order.
  /// Not owned; must outlive the call.
  const Eigen::VectorXd* triangleDepth = nullptr;
  /// Optional #V per-vertex values (e.g. one handle's weights) shown over the
  /// shape with the viridis colour map, 0 at its dark end and 1 at its
  /// bright end (values are clamped to [0, 1]), interpolated linearly across
  /// each triangle. Not owned; must outlive the call.
  const Eigen::VectorXd* vertexValues = nullptr;
  /// How much of the colour map shows over the texture or flat colour, in
  /// [0, 1]; the shape's own alpha is kept, so transparent texels stay clear.
  double valueOpacity = 0.75;
  /// Colour of the shape when there is no texture, straight-alpha RGBA.
  std::array<std::uint8_t, 4> flatColor = {118, 146, 186, 255};
};

/// Draws the triangles of `rest` at the positions `pose`, textured by
/// `texture` through the rest positions, onto the background.
///
/// Each output pixel takes 4×4 coverage samples. A triangle covering some of
/// them is sampled once per pixel, at the centroid of its covered samples:
/// the texture coordinate is the barycentric interpolation of the rest
/// positions there, and the texture is read bilinearly (texel centres at
/// half-integers, clamped at the border) in premultiplied space, so that
/// transparent texels lend no colour. Triangles are composited per sample
/// ("over", premultiplied) in depth order onto the background; a sample on an
/// edge shared by two triangles belongs to exactly one of them, so seams do
/// not show. The result is converted back to straight alpha. Rows are drawn
/// in parallel (OpenMP); each row composites its triangles in the same
/// sorted order, so the picture does not depend on thread scheduling.
/// Cost O(#F log #F + pixels covered + 16·pixels on triangle edges).
///
/// @param rest     #V×2 rest positions = texture coordinates in texture
///                 pixels (y down), and #F×3 triangles
/// @param pose     #V×2 deformed positions, same units as the viewport
/// @param texture  RGBA texture (straight alpha), or null for flat shading
/// @param options  size, viewport, background, overlays, depth
/// @return width×height RGBA image, straight alpha
/// @throws InvalidInput if pose is not #V×2 ("pose") or not finite
///         ("pose/i"); a triangle indexes a missing vertex
///         ("mesh/triangles/t/k") or a rest position is not finite
///         ("mesh/vertices/i"); the mesh has no triangles ("mesh"); the
///         texture is empty or its pixels do not match its size ("texture");
///         the viewport is Source without a texture, a Box that is empty or
///         not finite, or Fit over a shape of zero width or height
///         ("viewport"); a size is negative, over kMaxRenderSide, or the
///         derived size is ("width"/"height"); triangleDepth is not #F long
///         or not finite ("triangleDepth[/t]"); vertexValues is not #V long
///         or not finite ("vertexValues[/i]"), valueOpacity is outside
///         [0, 1] ("valueOpacity"); a marker or a segment's end is not finite
///         ("markers/i", "segments/i")
ImageRgba8 renderTextured(const Mesh2& rest, const Eigen::MatrixX2d& pose,
                          const ImageRgba8* texture, const RenderOptions& options = {});

}  // namespace deform

#pragma once
/// Pictures of scalar fields on a mesh: a heat map with a perceptual colour
/// map and a legend, as an 8-bit RGBA image.

#include <Eigen/Core>
#include <utility>
#include <vector>

#include "core/base/image_rgba8.h"
#include "core/mesh/mesh.h"

namespace deform {

struct HeatmapOptions {
  /// Output width in pixels, in [64, 4096]. The shape fills it less a margin
  /// of about 3% on each side; the height follows the shape's aspect ratio
  /// (a shape is drawn at most 3 times as tall as wide) plus the legend.
  int width = 640;
  /// Value range mapped onto the colour map (low < high, both finite);
  /// values outside it take the end colours.
  double low = 0, high = 1;
  /// Draw the mesh edges as thin dark lines over the field, fainter on dense
  /// meshes (mean edge under 8 pixels).
  bool wireframe = false;
  /// Points to mark (e.g. handle vertices), in mesh coordinates: dark dots
  /// in a white ring.
  std::vector<Eigen::Vector2d> markers;
  /// Segments to mark (e.g. bones), in mesh coordinates: dark lines in a
  /// white casing, drawn under the markers.
  std::vector<std::pair<Eigen::Vector2d, Eigen::Vector2d>> segments;
  /// Flip y so that mesh y grows upward in the picture (false: y down, as
  /// for image-pixel coordinates).
  bool yUp = true;
};

/// Draws `values` (one per vertex, interpolated linearly across triangles,
/// edges anti-aliased by 4×4 coverage samples per pixel) with the viridis
/// colour map on a transparent background, and under it an opaque white
/// legend: a colour bar from low to high with the values of its ends and
/// middle (3 significant digits). Rows are drawn in parallel (OpenMP).
/// Cost O(#F + #E + pixels).
/// @param mesh    #V×2 positions and #F×3 triangles; unreferenced vertices
///                neither drawn nor framed
/// @param values  #V values, one per vertex
/// @throws InvalidInput if values.size() != #V ("values"); a value is not
///         finite ("values/i"); there are no triangles or their bounding box
///         has zero width or height ("mesh"); a triangle indexes a missing
///         vertex ("mesh/triangles/t/k") or one that is not finite
///         ("mesh/vertices/i"); the width is out of range ("width"); low and
///         high are not finite with low < high ("high"); a marker or a
///         segment's end is not finite ("markers/i", "segments/i")
ImageRgba8 renderHeatmap(const Mesh2& mesh, const Eigen::VectorXd& values,
                         const HeatmapOptions& options = {});

}  // namespace deform

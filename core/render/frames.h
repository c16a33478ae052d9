#pragma once
/// Sequences of renders: the frames of an animation drawn in one common box,
/// and strips that lay such frames side by side.

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <vector>

#include "core/base/image_rgba8.h"
#include "core/mesh/mesh.h"

namespace deform {

/// Draws every pose of `frames` in the same viewport: the poses' common
/// bounding box plus a margin of 3% of its larger side, widened (centred) to
/// be at most 8 times as tall as it is wide, so that a caller can bound the
/// pictures' height by 8 × frameWidth. Cost: one renderTextured per frame.
///
/// @param mesh        #V×2 rest positions (texture coordinates) and #F×3 triangles
/// @param texture     RGBA texture, or null for flat shading
/// @param frames      #T poses, each #V×2 (pose units, y down)
/// @param frameWidth  width of every picture in pixels (renderTextured's range)
/// @param background  straight-alpha RGBA under the shape
/// @return #T pictures of equal size, in the order of `frames`
/// @throws InvalidInput ("i") if frame i is not #V×2, checked before any is
///         read; else as renderTextured (a pose that is not finite, a mesh
///         without triangles, a zero-size box)
std::vector<ImageRgba8> renderFrames(const Mesh2& mesh, const ImageRgba8* texture,
                                     const std::vector<Eigen::MatrixX2d>& frames, int frameWidth,
                                     std::array<std::uint8_t, 4> background);

/// Lays pictures of equal size side by side, left to right: a strip
/// #pictures × width wide and as tall as one picture. O(pixels).
/// @throws InvalidInput ("pictures") when there are none or their sizes differ
ImageRgba8 composeStrip(const std::vector<ImageRgba8>& pictures);

}  // namespace deform

#pragma once
/// Outlines of the opaque region of a picture: the first half of turning a
/// cut-out into a mesh (the second is meshPolygons in core/cutout/cgal_mesher.h).

#include <Eigen/Core>
#include <vector>

#include "core/base/image_rgba8.h"

namespace deform {

/// A closed polyline; the last vertex connects back to the first (it is not
/// repeated).
using Ring = std::vector<Eigen::Vector2d>;

/// A region bounded by one outer ring, less its holes. Coordinates are image
/// pixels (x right, y down, pixel (i, j) covering [i, i+1]×[j, j+1]).
/// Orientation is by the sign of the shoelace area Σ (x_k y_{k+1} − x_{k+1} y_k) / 2,
/// the same convention as signedArea in core/mesh/mesh.h: `outer` has positive
/// area ("counter-clockwise"), every hole negative, so the region is always
/// on the left-hand side of a ring in that convention.
struct Polygon {
  Ring outer;
  std::vector<Ring> holes;
};

struct CutoutOptions {
  /// The region is where alpha/255 ≥ alphaThreshold, in (0, 1].
  double alphaThreshold = 0.5;
  /// For an image with no transparent pixel at all (every alpha 255): the
  /// region is where the largest channel difference from the border colour
  /// (per-channel median of the outermost pixels), divided by 255, exceeds
  /// this; in [0, 1). That mask is hard (no sub-pixel interpolation): the
  /// outline runs midway between pixel centres.
  double colorTolerance = 0.1;
  /// Rings (outer or hole) enclosing less than this many square pixels are
  /// dropped: specks vanish, pinholes are filled. ≥ 0.
  double minSpeckArea = 16;
  /// Largest distance (pixels) between the traced outline and its
  /// simplification (Douglas–Peucker). ≥ 0; 0 keeps every traced vertex.
  double simplifyTolerance = 0.5;
  /// The outline is grown outward by this many pixels so that anti-aliased
  /// edges are kept, in [0, 64]. It is done by dilating the coverage field
  /// (a max filter over a disk of this radius, its rim sampled bilinearly)
  /// before tracing, which cannot self-intersect: pieces closer than
  /// 2·expand merge and holes narrower than that close.
  double expand = 2;
};

/// Traces the region of `image` selected by `options` (see CutoutOptions).
///
/// Marching squares over the pixel centres, the iso level interpolated
/// linearly along each cell edge in the coverage field (alpha, or colour
/// distance), saddles resolved by the cell's mean; the image is framed by
/// empty pixels so every ring closes. Then specks are dropped, each ring is
/// simplified within simplifyTolerance, and convex corners sharper than 60°
/// are cut by a short chord (at most simplifyTolerance from the corner) so
/// that a quality mesher can respect its angle bound; simplification and cuts
/// are undone locally wherever they would make rings cross, so rings stay
/// simple and disjoint. Each hole goes to the innermost outer ring containing
/// it; every outer ring is a separate Polygon (several pieces → several
/// polygons, an island inside a hole is a polygon of its own).
/// Cost O(pixels · expand² + outline vertices · log).
///
/// @param image    RGBA8 picture, straight alpha
/// @param options  see CutoutOptions
/// @return polygons, largest area first
/// @throws InvalidInput if the image is empty or pixels.size() != 4·width·height
///         ("image"); an option is out of range (its name); no pixel is in the
///         region, or every ring is a speck ("image")
std::vector<Polygon> traceOutlines(const ImageRgba8& image, const CutoutOptions& options = {});

/// Shoelace signed area of a ring (positive when counter-clockwise in the
/// convention of Polygon).
double ringArea(const Ring& ring);

/// Area of a polygon: its outer ring's less its holes'.
double polygonArea(const Polygon& polygon);

}  // namespace deform

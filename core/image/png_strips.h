#pragma once
/// PNG encoding in parallel strips (zlib), for the "up" row filter: what
/// encodePng uses for PngFilter::Up. Internal to the deform_image library.

#include <cstdint>
#include <vector>

#include "core/image/image.h"

namespace deform::detail {

/// The PNG of a checked RGBA8 image (8 bits per channel, colour type 6,
/// straight alpha), every row filtered with "up" (the first with "none", as
/// it has no row above). The rows are split into one strip per thread;
/// each strip is filtered and deflated on its own, ending on a byte boundary
/// (Z_FULL_FLUSH, so no strip refers back into another), and the pieces are
/// joined into one zlib stream whose Adler-32 is combined from theirs. The
/// file decodes with any PNG reader; it is a little larger than one deflate
/// stream of the whole image (each strip starts with an empty window).
/// O(pixels / threads).
/// @param level  zlib level 0–9 (checked by the caller)
std::vector<std::uint8_t> encodePngStrips(const ImageRgba8& image, int level);

}  // namespace deform::detail

#pragma once
/// The picture type every library shares: renders are drawn into it,
/// warps and cut-outs read it, deform_image encodes and decodes it.

#include <cstdint>
#include <vector>

namespace deform {

/// An 8-bit RGBA image, rows top to bottom, 4 bytes per pixel, straight
/// (not premultiplied) alpha.
struct ImageRgba8 {
  int width = 0, height = 0;
  std::vector<std::uint8_t> pixels;
};

}  // namespace deform

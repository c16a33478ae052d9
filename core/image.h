#pragma once
/// 8-bit RGBA images and their PNG encoding (OpenImageIO, kept to image.cpp
/// and the deform_image library so that other targets do not load it).

#include <cstdint>
#include <string>
#include <vector>

namespace deform {

/// An 8-bit RGBA image, rows top to bottom, 4 bytes per pixel, straight
/// (not premultiplied) alpha.
struct ImageRgba8 {
  int width = 0, height = 0;
  std::vector<std::uint8_t> pixels;
};

/// Largest image decodeImage accepts, in pixels (64 Mpx: 256 MB as RGBA), so
/// that a small file declaring a huge size cannot exhaust memory.
constexpr unsigned long long kMaxImagePixels = 1ull << 26;

/// PNG bytes of an image, written with straight alpha (no premultiplication
/// round trip) at zlib level 6; decodeImage gives the same pixels back.
/// @throws InvalidInput if the size is not positive or pixels.size() != 4·width·height
/// @throws NumericalFailure if encoding fails
std::vector<std::uint8_t> encodePng(const ImageRgba8& image);

/// Decodes PNG (or any format OpenImageIO reads) bytes to RGBA: the first
/// subimage, converted to 8 bits; gray becomes RGB, no alpha means opaque;
/// straight alpha is kept as stored (not premultiplied).
/// @throws InvalidInput if the bytes are empty, not an image in a readable
///         format, truncated or corrupt, 0×0, or over kMaxImagePixels
ImageRgba8 decodeImage(const std::string& bytes);

}  // namespace deform

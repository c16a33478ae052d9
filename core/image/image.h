#pragma once
/// The encoding and decoding of 8-bit RGBA images: PNG, GIF, and the
/// formats uploads may use (OpenImageIO, kept to image.cpp and the
/// deform_image library so that other targets do not load it).

#include <cstdint>
#include <string>
#include <vector>

#include "core/base/image_rgba8.h"

namespace deform {

/// Largest image decodeImage accepts, in pixels (64 Mpx: 256 MB as RGBA), so
/// that a small file declaring a huge size cannot exhaust memory.
constexpr unsigned long long kMaxImagePixels = 1ull << 26;

/// Row filters of a PNG.
enum class PngFilter {
  /// libpng's choice per row among all five filters (the smallest files).
  Adaptive,
  /// The "up" filter on every row (difference from the row above): skips the
  /// per-row trial of all five, several times faster for files somewhat
  /// larger; encoded in parallel strips on all cores.
  Up,
};

/// How encodePng compresses.
struct PngOptions {
  /// zlib level, 0 (stored) … 9 (smallest).
  int level = 6;
  PngFilter filter = PngFilter::Adaptive;
};

/// For pictures answered on the drag path (renders): zlib level 1 and the up
/// filter in parallel strips, about 8 times faster than the default on a
/// 1024×1024 render (deform-cutout-bench measures both).
constexpr PngOptions kFastPng{1, PngFilter::Up};

/// PNG bytes of an image, written with straight alpha (no premultiplication
/// round trip); decodeImage gives the same pixels back.
/// @throws InvalidInput if the size is not positive, pixels.size() != 4·width·height
///         or the level is outside [0, 9] ("level")
/// @throws NumericalFailure if encoding fails
std::vector<std::uint8_t> encodePng(const ImageRgba8& image, const PngOptions& options = {});

/// An animated GIF of equally sized frames, looping forever (OpenImageIO's
/// GIF writer, which reduces each frame to a 256-colour palette and keeps no
/// transparency: give frames an opaque background).
/// @param framesPerSecond  in [1, 60]
/// @throws InvalidInput if there is no frame, the frames differ in size or
///         one is inconsistent ("frames/i"), or the rate is out of range
/// @throws NumericalFailure if encoding fails
std::vector<std::uint8_t> encodeGif(const std::vector<ImageRgba8>& frames, double framesPerSecond);

/// Decodes PNG (or any format OpenImageIO reads) bytes to RGBA: the first
/// subimage, converted to 8 bits; gray becomes RGB, no alpha means opaque;
/// straight alpha is kept as stored (not premultiplied).
/// @param maxPixels  largest width·height accepted, at most kMaxImagePixels;
///                   checked on the header, before any pixel is decoded
/// @throws InvalidInput if the bytes are empty, not an image in a readable
///         format, truncated or corrupt, 0×0 (no location), or over
///         maxPixels (location "pixels")
ImageRgba8 decodeImage(const std::string& bytes, unsigned long long maxPixels = kMaxImagePixels);

}  // namespace deform

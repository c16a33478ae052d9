#include "core/render/frames.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "core/base/errors.h"
#include "core/render/raster.h"

namespace deform {

std::vector<ImageRgba8> renderFrames(const Mesh2& mesh, const ImageRgba8* texture,
                                     const std::vector<Eigen::MatrixX2d>& frames, int frameWidth,
                                     std::array<std::uint8_t, 4> background) {
  for (std::size_t f = 0; f < frames.size(); ++f)
    if (frames[f].rows() != mesh.vertexCount())
      throw InvalidInput("frame " + std::to_string(f) + " has " +
                             std::to_string(frames[f].rows()) + " vertices, but the mesh has " +
                             std::to_string(mesh.vertexCount()),
                         std::to_string(f));
  Eigen::Vector2d low = Eigen::Vector2d::Constant(INFINITY), high = -low;
  for (const Eigen::MatrixX2d& frame : frames)
    for (int t = 0; t < mesh.triangleCount(); ++t)
      for (int k = 0; k < 3; ++k) {
        const Eigen::Vector2d p = frame.row(mesh.triangles(t, k)).transpose();
        low = low.cwiseMin(p);
        high = high.cwiseMax(p);
      }
  const double margin = 0.03 * (high - low).maxCoeff();
  // At most 8 times as tall as wide (so the callers can bound the pixels).
  const double tooTall = ((high.y() - low.y()) / 8 - (high.x() - low.x())) / 2;
  if (tooTall > 0) low.x() -= tooTall, high.x() += tooTall;
  RenderOptions options;
  options.viewport =
      Viewport::box(low.x() - margin, low.y() - margin, high.x() + margin, high.y() + margin);
  options.width = frameWidth;
  options.background = background;
  std::vector<ImageRgba8> pictures;
  pictures.reserve(frames.size());
  for (const Eigen::MatrixX2d& frame : frames)
    pictures.push_back(renderTextured(mesh, frame, texture, options));
  return pictures;
}

ImageRgba8 composeStrip(const std::vector<ImageRgba8>& pictures) {
  if (pictures.empty()) throw InvalidInput("a strip needs at least one picture", "pictures");
  const ImageRgba8& first = pictures.front();
  for (const ImageRgba8& picture : pictures)
    if (picture.width != first.width || picture.height != first.height ||
        picture.pixels.size() != std::size_t(first.width) * first.height * 4)
      throw InvalidInput("the pictures of a strip must all have the same size", "pictures");
  ImageRgba8 strip;
  strip.width = first.width * static_cast<int>(pictures.size());
  strip.height = first.height;
  strip.pixels.resize(std::size_t(strip.width) * strip.height * 4);
  const std::size_t row = std::size_t(first.width) * 4;
  for (std::size_t f = 0; f < pictures.size(); ++f)
    for (int y = 0; y < strip.height; ++y)
      std::copy_n(&pictures[f].pixels[y * row], row,
                  &strip.pixels[(std::size_t(y) * strip.width) * 4 + f * row]);
  return strip;
}

}  // namespace deform

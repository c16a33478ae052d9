#include "core/render/frames.h"

#include <catch2/catch.hpp>

#include "core/base/errors.h"
#include "core/mesh/shapes.h"
#include "core/render/raster.h"

using namespace deform;

namespace {

/// A picture of one colour.
ImageRgba8 filled(int width, int height, std::uint8_t value) {
  ImageRgba8 image;
  image.width = width;
  image.height = height;
  image.pixels.assign(std::size_t(width) * height * 4, value);
  return image;
}

/// Pixels whose alpha is not 0.
int opaquePixels(const ImageRgba8& image) {
  int count = 0;
  for (std::size_t i = 3; i < image.pixels.size(); i += 4) count += image.pixels[i] != 0;
  return count;
}

}  // namespace

TEST_CASE("renderFrames draws every frame at the same size in a common box", "[frames]") {
  const Mesh2 bar = makeGrid(5, 3, 0, 0, 40, 10);
  Eigen::MatrixX2d moved = bar.vertices;
  moved.col(0).array() += 60;  // the second frame is 60 units to the right
  const std::vector<ImageRgba8> frames =
      renderFrames(bar, nullptr, {bar.vertices, moved}, 200, {0, 0, 0, 0});
  REQUIRE(frames.size() == 2);
  CHECK(frames[0].width == 200);
  CHECK(frames[1].width == 200);
  CHECK(frames[0].height == frames[1].height);
  // Same shape, same box: as many covered pixels, but in different places.
  const int covered = opaquePixels(frames[0]);
  CHECK(covered > 0);
  CHECK(std::abs(covered - opaquePixels(frames[1])) <= covered / 50);
  CHECK(frames[0].pixels != frames[1].pixels);
  // The box spans both frames: the bar covers well under half of each.
  CHECK(covered < frames[0].width * frames[0].height / 2);
}

TEST_CASE("renderFrames bounds the height by eight times the width", "[frames]") {
  // A bar 1 unit wide and 100 tall would be 100 times as tall as wide.
  const Mesh2 tall = makeGrid(2, 11, 0, 0, 1, 100);
  const std::vector<ImageRgba8> frames =
      renderFrames(tall, nullptr, {tall.vertices}, 50, {255, 255, 255, 255});
  REQUIRE(frames.size() == 1);
  CHECK(frames[0].width == 50);
  // Widened to 8:1 before the margin is added: a little under 8 × 50.
  CHECK(frames[0].height <= 8 * 50);
  CHECK(frames[0].height > 4 * 50);
  // The background is where the shape is not: the top-left corner is white.
  CHECK(frames[0].pixels[0] == 255);
  CHECK(frames[0].pixels[3] == 255);
}

TEST_CASE("renderFrames reports a pose of the wrong size", "[frames]") {
  const Mesh2 bar = makeGrid(3, 3, 0, 0, 10, 10);
  const Eigen::MatrixX2d wrong = Eigen::MatrixX2d::Zero(2, 2);
  CHECK_THROWS_AS(renderFrames(bar, nullptr, {bar.vertices, wrong}, 20, {0, 0, 0, 0}),
                  InvalidInput);
}

TEST_CASE("composeStrip lays pictures side by side, left to right", "[frames]") {
  const ImageRgba8 strip = composeStrip({filled(3, 2, 10), filled(3, 2, 20), filled(3, 2, 30)});
  CHECK(strip.width == 9);
  CHECK(strip.height == 2);
  REQUIRE(strip.pixels.size() == std::size_t(9) * 2 * 4);
  for (int y = 0; y < 2; ++y)
    for (int x = 0; x < 9; ++x)
      for (int c = 0; c < 4; ++c)
        CHECK(strip.pixels[(std::size_t(y) * 9 + x) * 4 + c] == 10 * (x / 3 + 1));
}

TEST_CASE("composeStrip keeps each picture's rows in place", "[frames]") {
  ImageRgba8 picture = filled(2, 3, 0);
  for (int y = 0; y < 3; ++y)
    for (int x = 0; x < 2; ++x)
      picture.pixels[(std::size_t(y) * 2 + x) * 4] = std::uint8_t(10 * y + x);
  const ImageRgba8 strip = composeStrip({picture, picture});
  for (int y = 0; y < 3; ++y)
    for (int x = 0; x < 4; ++x) CHECK(strip.pixels[(std::size_t(y) * 4 + x) * 4] == 10 * y + x % 2);
}

TEST_CASE("composeStrip refuses no pictures or pictures of different sizes", "[frames]") {
  CHECK_THROWS_AS(composeStrip({}), InvalidInput);
  CHECK_THROWS_AS(composeStrip({filled(2, 2, 0), filled(3, 2, 0)}), InvalidInput);
  CHECK_THROWS_AS(composeStrip({filled(2, 2, 0), filled(2, 3, 0)}), InvalidInput);
}

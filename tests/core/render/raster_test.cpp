#include "core/render/raster.h"

#include <array>
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <string>

#include "core/base/errors.h"
#include "core/image/image.h"
#include "core/mesh/shapes.h"
#include "core/render/colormap.h"
#include "tests/data_files.h"

using namespace deform;

namespace {

/// Rendering reproduces the texture (rest pose or a rigid motion) at least
/// this well over the opaque region.
constexpr double kMinPsnr = 35.0;
/// Pixels whose reference alpha is at least this are the opaque region.
constexpr int kOpaqueAlpha = 128;

/// The decoded picture of a file of data/ (fails the test case when it is
/// missing).
ImageRgba8 dataImage(const std::string& name) { return decodeImage(test::dataFile(name)); }

/// Writes `image` as a PNG into the working directory (the build folder
/// under ctest), for looking at.
void savePng(const ImageRgba8& image, const std::string& name) {
  const std::vector<std::uint8_t> png = encodePng(image);
  std::ofstream(name, std::ios::binary)
      .write(reinterpret_cast<const char*>(png.data()), static_cast<std::streamsize>(png.size()));
}

/// A W×H picture: a soft-edged opaque ellipse well inside the frame, filled
/// with gradients and ripples of a few pixels' wavelength, on transparent
/// pixels that carry a strong colour (which must not bleed in).
ImageRgba8 syntheticImage(int width, int height) {
  ImageRgba8 image{width, height, std::vector<std::uint8_t>(4ull * width * height)};
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      const double u = (x + 0.5) / width, v = (y + 0.5) / height;
      const double r = std::hypot((u - 0.5) / 0.36, (v - 0.5) / 0.33);
      const double alpha = std::clamp((1.0 - r) * 12.0, 0.0, 1.0);
      std::uint8_t* p = &image.pixels[4ull * (y * width + x)];
      if (alpha == 0) {
        p[0] = 255, p[1] = 0, p[2] = 255, p[3] = 0;
        continue;
      }
      p[0] = static_cast<std::uint8_t>(std::lround(40 + 180 * u));
      p[1] = static_cast<std::uint8_t>(std::lround(127 + 100 * std::sin(0.9 * x + 0.4 * y)));
      p[2] = static_cast<std::uint8_t>(std::lround(200 - 150 * v));
      p[3] = static_cast<std::uint8_t>(std::lround(255 * alpha));
    }
  return image;
}

/// A grid mesh over the whole image rectangle, about `cell` pixels a cell.
Mesh2 imageGrid(const ImageRgba8& image, double cell = 9.0) {
  const int nx = std::max(2, static_cast<int>(std::lround(image.width / cell)) + 1);
  const int ny = std::max(2, static_cast<int>(std::lround(image.height / cell)) + 1);
  return makeGrid(nx, ny, 0, 0, image.width, image.height);
}

/// Premultiplied channel c (0..3) of pixel (x, y), in [0,255].
double premultipliedAt(const ImageRgba8& image, int x, int y, int c) {
  const std::uint8_t* p = &image.pixels[4ull * (static_cast<std::size_t>(y) * image.width + x)];
  return c == 3 ? p[3] : p[c] * p[3] / 255.0;
}

/// PSNR (dB, peak 255) of `actual` against `reference` over the pixels where
/// the reference is opaque, on premultiplied RGBA (so colour under
/// transparency does not count).
double opaquePsnr(const ImageRgba8& actual, const ImageRgba8& reference) {
  REQUIRE(actual.width == reference.width);
  REQUIRE(actual.height == reference.height);
  double squared = 0;
  long count = 0;
  for (int y = 0; y < reference.height; ++y)
    for (int x = 0; x < reference.width; ++x) {
      if (reference.pixels[4ull * (y * reference.width + x) + 3] < kOpaqueAlpha) continue;
      for (int c = 0; c < 4; ++c) {
        const double d = premultipliedAt(actual, x, y, c) - premultipliedAt(reference, x, y, c);
        squared += d * d;
      }
      count += 4;
    }
  REQUIRE(count > 0);
  const double mse = squared / count;
  return mse == 0 ? 99.0 : 10 * std::log10(255.0 * 255.0 / mse);
}

/// The reference for a rotated render: `image` rotated by `angle` (radians,
/// y down) about `centre`, seen through the box (x0,y0)–(x0+W, y0+H) at one
/// pixel per unit; each output pixel centre is mapped back and the image is
/// read bilinearly in premultiplied space, transparent outside.
ImageRgba8 rotatedReference(const ImageRgba8& image, double angle, const Eigen::Vector2d& centre,
                            double x0, double y0, int width, int height) {
  ImageRgba8 out{width, height, std::vector<std::uint8_t>(4ull * width * height, 0)};
  const double c = std::cos(angle), s = std::sin(angle);
  const auto texel = [&](int x, int y, int k) -> double {
    if (x < 0 || y < 0 || x >= image.width || y >= image.height) return 0;
    return premultipliedAt(image, x, y, k);
  };
  for (int j = 0; j < height; ++j)
    for (int i = 0; i < width; ++i) {
      const double dx = x0 + i + 0.5 - centre.x(), dy = y0 + j + 0.5 - centre.y();
      const double u = centre.x() + c * dx + s * dy - 0.5;  // inverse rotation
      const double v = centre.y() - s * dx + c * dy - 0.5;
      const int ua = static_cast<int>(std::floor(u)), va = static_cast<int>(std::floor(v));
      const double fu = u - ua, fv = v - va;
      double value[4];
      for (int k = 0; k < 4; ++k)
        value[k] = (1 - fu) * (1 - fv) * texel(ua, va, k) + fu * (1 - fv) * texel(ua + 1, va, k) +
                   (1 - fu) * fv * texel(ua, va + 1, k) + fu * fv * texel(ua + 1, va + 1, k);
      std::uint8_t* p = &out.pixels[4ull * (j * width + i)];
      p[3] = static_cast<std::uint8_t>(std::lround(value[3]));
      for (int k = 0; k < 3 && value[3] > 0; ++k)
        p[k] = static_cast<std::uint8_t>(
            std::lround(std::clamp(value[k] * 255 / value[3], 0.0, 255.0)));
    }
  return out;
}

/// `pose` rotated by `angle` about `centre`.
Eigen::MatrixX2d rotated(const Eigen::MatrixX2d& pose, double angle,
                         const Eigen::Vector2d& centre) {
  Eigen::Matrix2d r;
  r << std::cos(angle), -std::sin(angle), std::sin(angle), std::cos(angle);
  return ((pose.rowwise() - centre.transpose()) * r.transpose()).rowwise() + centre.transpose();
}

const std::uint8_t* pixelAt(const ImageRgba8& image, int x, int y) {
  return &image.pixels[4ull * (static_cast<std::size_t>(y) * image.width + x)];
}

}  // namespace

TEST_CASE("Rendering the rest pose in the source frame reproduces the texture", "[raster]") {
  const ImageRgba8 synthetic = syntheticImage(96, 80);
  const ImageRgba8 puffin = dataImage("puffin.png");
  for (const ImageRgba8* texture : {&synthetic, &puffin}) {
    const Mesh2 mesh = imageGrid(*texture);
    RenderOptions options;
    options.viewport = Viewport::source();
    const ImageRgba8 picture = renderTextured(mesh, mesh.vertices, texture, options);
    REQUIRE(picture.width == texture->width);
    REQUIRE(picture.height == texture->height);
    const double psnr = opaquePsnr(picture, *texture);
    INFO("PSNR " << psnr << " dB, " << texture->width << "x" << texture->height);
    CHECK(psnr >= kMinPsnr);
    if (texture == &puffin) {
      savePng(picture, "raster_puffin_rest.png");
      options.wireframe = true;
      options.markers = {{60, 60}, {120, 150}};
      options.background = {255, 255, 255, 255};
      options.width = 2 * texture->width;
      savePng(renderTextured(mesh, mesh.vertices, texture, options), "raster_puffin_wireframe.png");
    }
  }
}

TEST_CASE("Rendering after a rigid rotation matches the rotated texture", "[raster]") {
  const ImageRgba8 synthetic = syntheticImage(96, 80);
  const ImageRgba8 puffin = dataImage("puffin.png");
  for (const ImageRgba8* texture : {&synthetic, &puffin}) {
    const Mesh2 mesh = imageGrid(*texture);
    const Eigen::Vector2d centre(texture->width / 2.0, texture->height / 2.0);
    for (const double degrees : {90.0, 30.0}) {
      const double angle = degrees * M_PI / 180;
      // The box of the rotated frame, at one pixel per unit, its corner on
      // the same half-integer grid as the texture's (so that 90° is a pure
      // permutation of pixels).
      const double c = std::abs(std::cos(angle)), s = std::abs(std::sin(angle));
      const int width = static_cast<int>(std::ceil(c * texture->width + s * texture->height));
      const int height = static_cast<int>(std::ceil(s * texture->width + c * texture->height));
      const double x0 = centre.x() - width / 2.0, y0 = centre.y() - height / 2.0;
      RenderOptions options;
      options.viewport = Viewport::box(x0, y0, x0 + width, y0 + height);
      options.width = width;
      options.height = height;
      const ImageRgba8 picture =
          renderTextured(mesh, rotated(mesh.vertices, angle, centre), texture, options);
      const ImageRgba8 reference = rotatedReference(*texture, angle, centre, x0, y0, width, height);
      const double psnr = opaquePsnr(picture, reference);
      INFO(degrees << "°: PSNR " << psnr << " dB, " << texture->width << "x" << texture->height);
      CHECK(psnr >= kMinPsnr);
      if (texture == &puffin && degrees == 30.0) savePng(picture, "raster_puffin_30.png");
    }
  }
}

TEST_CASE("Flat shading fills the shape and the background stays outside", "[raster]") {
  // A 40×30 rectangle, drawn at one pixel per unit in a box around it.
  const Mesh2 mesh = makeGrid(5, 4, 10, 20, 50, 50);
  RenderOptions options;
  options.viewport = Viewport::box(0, 0, 64, 64);
  options.flatColor = {200, 60, 20, 255};
  const ImageRgba8 transparent = renderTextured(mesh, mesh.vertices, nullptr, options);
  REQUIRE(transparent.width == 64);
  REQUIRE(transparent.height == 64);
  double coverage = 0;
  for (std::size_t k = 3; k < transparent.pixels.size(); k += 4) coverage += transparent.pixels[k];
  CHECK(coverage / 255 == Approx(40.0 * 30.0).epsilon(1e-3));
  for (int y = 20; y < 50; ++y)
    for (int x = 10; x < 50; ++x) {
      const std::uint8_t* p = pixelAt(transparent, x, y);
      REQUIRE((p[0] == 200 && p[1] == 60 && p[2] == 20 && p[3] == 255));
    }

  options.background = {10, 200, 30, 255};
  const ImageRgba8 filled = renderTextured(mesh, mesh.vertices, nullptr, options);
  for (const auto& [x, y] :
       {std::pair{0, 0}, std::pair{63, 63}, std::pair{5, 30}, std::pair{30, 55}}) {
    const std::uint8_t* p = pixelAt(filled, x, y);
    CHECK((p[0] == 10 && p[1] == 200 && p[2] == 30 && p[3] == 255));
  }
  CHECK(pixelAt(filled, 30, 35)[0] == 200);

  // A segment (a bone) along y = 35: a dark line in a light casing, the
  // whole way between its ends, and nothing beyond them.
  RenderOptions marked = options;
  marked.segments = {{{15, 35}, {45, 35}}};
  const ImageRgba8 bone = renderTextured(mesh, mesh.vertices, nullptr, marked);
  const auto lightest = [](const std::uint8_t* p) { return std::min({p[0], p[1], p[2]}); };
  for (int x = 15; x < 45; ++x) {
    INFO("x = " << x);
    CHECK(pixelAt(bone, x, 35)[0] + pixelAt(bone, x, 35)[1] + pixelAt(bone, x, 35)[2] < 3 * 50);
    CHECK(lightest(pixelAt(bone, x, 33)) > 150);
    CHECK(lightest(pixelAt(bone, x, 36)) > 150);
  }
  CHECK(pixelAt(bone, 49, 35)[0] == 200);
  CHECK(pixelAt(bone, 11, 35)[0] == 200);

  SECTION("bad input is rejected with its location") {
    Eigen::MatrixX2d shortPose = mesh.vertices.topRows(3);
    CHECK_THROWS_AS(renderTextured(mesh, shortPose, nullptr, options), InvalidInput);
    options.viewport = Viewport::source();
    CHECK_THROWS_AS(renderTextured(mesh, mesh.vertices, nullptr, options), InvalidInput);
    options.viewport = Viewport::box(0, 0, 0, 10);
    CHECK_THROWS_AS(renderTextured(mesh, mesh.vertices, nullptr, options), InvalidInput);
    options.viewport = Viewport::fit();
    options.width = kMaxRenderSide + 1;
    CHECK_THROWS_AS(renderTextured(mesh, mesh.vertices, nullptr, options), InvalidInput);
    options.width = 0;
    const Eigen::VectorXd depth = Eigen::VectorXd::Zero(mesh.triangleCount() - 1);
    options.triangleDepth = &depth;
    CHECK_THROWS_AS(renderTextured(mesh, mesh.vertices, nullptr, options), InvalidInput);
    options.triangleDepth = nullptr;
    options.segments = {{{10, 10}, {std::nan(""), 10}}};
    try {
      renderTextured(mesh, mesh.vertices, nullptr, options);
      FAIL("a segment with a NaN end was drawn");
    } catch (const InvalidInput& e) {
      CHECK(e.location() == "segments/0");
    }
  }
}

TEST_CASE("Overlapping parts are drawn in depth order, the same on every render", "[raster]") {
  // Texture: left half red, right half blue. Two fine grids, one over each
  // half, moved so that they overlap in the middle of the picture.
  ImageRgba8 texture{64, 32, std::vector<std::uint8_t>(64 * 32 * 4, 255)};
  for (int y = 0; y < 32; ++y)
    for (int x = 0; x < 64; ++x) {
      std::uint8_t* p = &texture.pixels[4ull * (y * 64 + x)];
      p[0] = x < 32 ? 255 : 0;
      p[1] = 0;
      p[2] = x < 32 ? 0 : 255;
    }
  const Mesh2 red = makeGrid(17, 17, 0, 0, 32, 32), blue = makeGrid(17, 17, 32, 0, 64, 32);
  Mesh2 both;
  both.vertices.resize(red.vertexCount() + blue.vertexCount(), 2);
  both.vertices << red.vertices, blue.vertices;
  both.triangles.resize(red.triangleCount() + blue.triangleCount(), 3);
  both.triangles << red.triangles, (blue.triangles.array() + red.vertexCount()).matrix();
  Eigen::MatrixX2d pose = both.vertices;
  pose.topRows(red.vertexCount()).rowwise() += Eigen::RowVector2d(10, 5);
  pose.bottomRows(blue.vertexCount()).rowwise() += Eigen::RowVector2d(-12, -3);  // overlap 10..52

  Eigen::VectorXd depth(both.triangleCount());
  depth.head(red.triangleCount()).setConstant(1.0);
  depth.tail(blue.triangleCount()).setConstant(0.0);
  RenderOptions options;
  options.viewport = Viewport::box(0, 0, 64, 40);
  options.width = 256;
  options.triangleDepth = &depth;
  const ImageRgba8 redOnTop = renderTextured(both, pose, &texture, options);
  const std::uint8_t* p = pixelAt(redOnTop, 31 * 4, 20 * 4);  // in the overlap
  CHECK((p[0] == 255 && p[2] == 0));
  for (int repeat = 0; repeat < 5; ++repeat)
    REQUIRE(renderTextured(both, pose, &texture, options).pixels == redOnTop.pixels);

  depth = 1.0 - depth.array();
  const ImageRgba8 blueOnTop = renderTextured(both, pose, &texture, options);
  p = pixelAt(blueOnTop, 31 * 4, 20 * 4);
  CHECK((p[0] == 0 && p[2] == 255));
  for (int repeat = 0; repeat < 5; ++repeat)
    REQUIRE(renderTextured(both, pose, &texture, options).pixels == blueOnTop.pixels);

  // Equal depths: the later triangle (the blue part) is on top.
  options.triangleDepth = nullptr;
  const ImageRgba8 laterOnTop = renderTextured(both, pose, &texture, options);
  p = pixelAt(laterOnTop, 31 * 4, 20 * 4);
  CHECK((p[0] == 0 && p[2] == 255));
  savePng(redOnTop, "raster_depth_red_on_top.png");
}

TEST_CASE("A value overlay colours the shape by the colour map and keeps its alpha", "[raster]") {
  // A 40×30 rectangle whose value runs from 0 at x = 10 to 1 at x = 50.
  const Mesh2 mesh = makeGrid(5, 4, 10, 20, 50, 50);
  const Eigen::VectorXd values = (mesh.vertices.col(0).array() - 10) / 40;
  RenderOptions options;
  options.viewport = Viewport::box(0, 0, 64, 64);
  options.flatColor = {200, 60, 20, 255};
  options.vertexValues = &values;
  options.valueOpacity = 1;
  const ImageRgba8 picture = renderTextured(mesh, mesh.vertices, nullptr, options);
  for (int x : {12, 30, 48}) {
    const std::uint8_t* p = pixelAt(picture, x, 35);
    const std::array<float, 3> expected = viridis((x + 0.5 - 10) / 40);
    INFO("x = " << x);
    CHECK(std::abs(p[0] - 255 * expected[0]) <= 1.5);
    CHECK(std::abs(p[1] - 255 * expected[1]) <= 1.5);
    CHECK(std::abs(p[2] - 255 * expected[2]) <= 1.5);
    CHECK(p[3] == 255);
  }
  CHECK(pixelAt(picture, 5, 5)[3] == 0);

  // Half opacity over a half-transparent texture: the colour is mixed, the
  // alpha is the texture's.
  ImageRgba8 texture{64, 64, std::vector<std::uint8_t>(64 * 64 * 4)};
  for (std::size_t k = 0; k < texture.pixels.size(); k += 4)
    texture.pixels[k] = 255, texture.pixels[k + 3] = 128;
  options.valueOpacity = 0.5;
  const ImageRgba8 mixed = renderTextured(mesh, mesh.vertices, &texture, options);
  const std::uint8_t* p = pixelAt(mixed, 30, 35);
  const std::array<float, 3> expected = viridis(20.5 / 40);
  CHECK(p[3] == 128);
  CHECK(std::abs(p[0] - (0.5 * 255 + 0.5 * 255 * expected[0])) <= 2);
  CHECK(std::abs(p[2] - 0.5 * 255 * expected[2]) <= 2);

  const Eigen::VectorXd shortValues = values.head(3);
  options.vertexValues = &shortValues;
  CHECK_THROWS_AS(renderTextured(mesh, mesh.vertices, nullptr, options), InvalidInput);
  options.vertexValues = &values;
  options.valueOpacity = 1.5;
  CHECK_THROWS_AS(renderTextured(mesh, mesh.vertices, nullptr, options), InvalidInput);
}

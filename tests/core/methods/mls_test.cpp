#include "core/methods/mls.h"

#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <random>
#include <string>
#include <utility>

#include "core/base/errors.h"
#include "tests/core/test_support.h"

using namespace deform;

namespace {

constexpr double kExact = 1e-9;
// Precomputed and one-off paths run the same arithmetic; allow rounding only.
constexpr double kSame = 1e-12;

const MlsVariant kVariants[] = {MlsVariant::Affine, MlsVariant::Similarity, MlsVariant::Rigid};

const char* name(MlsVariant v) {
  switch (v) {
    case MlsVariant::Affine:
      return "affine";
    case MlsVariant::Similarity:
      return "similarity";
    case MlsVariant::Rigid:
      return "rigid";
  }
  return "";
}

/// n points uniform in [lo, hi]², from a seeded generator.
Eigen::MatrixX2d randomPoints(std::mt19937& rng, int n, double lo, double hi) {
  std::uniform_real_distribution<double> u(lo, hi);
  Eigen::MatrixX2d p(n, 2);
  for (int i = 0; i < n; ++i) p.row(i) << u(rng), u(rng);
  return p;
}

/// Eight control points spread over a 100×80 region (not collinear).
Eigen::MatrixX2d restHandles() {
  Eigen::MatrixX2d p(8, 2);
  p << 10, 10, 90, 12, 50, 5, 12, 70, 88, 75, 50, 40, 30, 55, 70, 25;
  return p;
}

/// p mapped by x ↦ A x + t.
Eigen::MatrixX2d affineMap(const Eigen::MatrixX2d& p, const Eigen::Matrix2d& A,
                           const Eigen::Vector2d& t) {
  Eigen::MatrixX2d out = p * A.transpose();
  out.rowwise() += t.transpose();
  return out;
}

double maxDifference(const Eigen::MatrixX2d& a, const Eigen::MatrixX2d& b) {
  return (a - b).cwiseAbs().maxCoeff();
}

/// Location of the InvalidInput thrown by f, or "no throw".
template <class F>
std::string locationOf(F&& f) {
  try {
    f();
  } catch (const InvalidInput& e) {
    return e.location();
  }
  return "no throw";
}

/// A 64×48 RGBA gradient, opaque in the middle, fading to transparent in the
/// corners; the transparent texels carry colour so that exact copies are seen.
ImageRgba8 gradientImage(int width = 64, int height = 48) {
  ImageRgba8 image{width, height, std::vector<std::uint8_t>(4 * width * height)};
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      std::uint8_t* p = image.pixels.data() + 4 * (y * width + x);
      p[0] = static_cast<std::uint8_t>(x * 255 / std::max(width - 1, 1));
      p[1] = static_cast<std::uint8_t>(y * 255 / std::max(height - 1, 1));
      p[2] = static_cast<std::uint8_t>((x * 7 + y * 13) % 256);
      const int corner =
          std::min(std::min(x, width - 1 - x), 12) + std::min(std::min(y, height - 1 - y), 12);
      p[3] = static_cast<std::uint8_t>(corner >= 12 ? 255 : corner * 20);
    }
  return image;
}

const std::uint8_t* pixel(const ImageRgba8& image, int x, int y) {
  return image.pixels.data() + 4 * (static_cast<size_t>(y) * image.width + x);
}

/// Control points on a 64×48 image.
Eigen::MatrixX2d imageHandles() {
  Eigen::MatrixX2d p(5, 2);
  p << 8, 8, 56, 6, 32, 24, 10, 40, 54, 42;
  return p;
}

}  // namespace

TEST_CASE("minimumHandles is 3 for affine MLS and 2 for similarity and rigid", "[mls]") {
  CHECK(minimumHandles(MlsVariant::Affine) == 3);
  CHECK(minimumHandles(MlsVariant::Similarity) == 2);
  CHECK(minimumHandles(MlsVariant::Rigid) == 2);
}

TEST_CASE("MLS with unmoved handles is the identity", "[mls]") {
  std::mt19937 rng(7);
  const Eigen::MatrixX2d rest = restHandles();
  const Eigen::MatrixX2d points = randomPoints(rng, 500, -50, 150);
  for (MlsVariant variant : kVariants)
    for (double alpha : {0.5, 1.0, 2.0}) {
      INFO(name(variant) << ", alpha " << alpha);
      const MlsOptions options{variant, alpha};
      CHECK(maxDifference(MlsDeformer(rest, points, options).solve(rest), points) <= kExact);
      CHECK(maxDifference(mlsDeform(rest, rest, points, options), points) <= kExact);
    }
}

TEST_CASE("Rigid MLS reproduces a rigid motion of all handles exactly", "[mls]") {
  std::mt19937 rng(11);
  const Eigen::MatrixX2d rest = restHandles();
  const Eigen::MatrixX2d points = randomPoints(rng, 500, -20, 120);
  const Eigen::MatrixX2d targets = test::rigidMotion(rest, 2.3, {40, 30}, {-15, 60});
  const Eigen::MatrixX2d expected = test::rigidMotion(points, 2.3, {40, 30}, {-15, 60});
  // Every variant contains the rigid motions.
  for (MlsVariant variant : kVariants) {
    INFO(name(variant));
    CHECK(maxDifference(MlsDeformer(rest, points, {variant}).solve(targets), expected) <= kExact);
  }
}

TEST_CASE("Similarity MLS reproduces a similarity of all handles exactly", "[mls]") {
  std::mt19937 rng(12);
  const Eigen::MatrixX2d rest = restHandles();
  const Eigen::MatrixX2d points = randomPoints(rng, 500, -20, 120);
  const double angle = -0.7, scale = 1.8;
  Eigen::Matrix2d A;
  A << std::cos(angle), -std::sin(angle), std::sin(angle), std::cos(angle);
  A *= scale;
  const Eigen::Vector2d t(3, -9);
  const Eigen::MatrixX2d targets = affineMap(rest, A, t), expected = affineMap(points, A, t);
  CHECK(maxDifference(MlsDeformer(rest, points, {MlsVariant::Similarity}).solve(targets),
                      expected) <= kExact);
  CHECK(maxDifference(MlsDeformer(rest, points, {MlsVariant::Affine}).solve(targets), expected) <=
        kExact);
  // Rigid keeps lengths, so it cannot: far from the handles it is off by much.
  CHECK(maxDifference(MlsDeformer(rest, points, {MlsVariant::Rigid}).solve(targets), expected) > 1);
}

TEST_CASE("Affine MLS reproduces an affine map of all handles exactly", "[mls]") {
  std::mt19937 rng(13);
  const Eigen::MatrixX2d rest = restHandles();
  const Eigen::MatrixX2d points = randomPoints(rng, 500, -20, 120);
  Eigen::Matrix2d A;
  A << 1.3, 0.6, -0.2, 0.7;
  const Eigen::Vector2d t(-4, 11);
  const Eigen::MatrixX2d targets = affineMap(rest, A, t);
  for (double alpha : {0.75, 1.0, 1.5}) {
    INFO("alpha " << alpha);
    CHECK(maxDifference(MlsDeformer(rest, points, {MlsVariant::Affine, alpha}).solve(targets),
                        affineMap(points, A, t)) <= kExact);
  }
}

TEST_CASE("Under a shear of the handles rigid MLS keeps local lengths better than affine",
          "[mls]") {
  std::mt19937 rng(14);
  const Eigen::MatrixX2d rest = restHandles();
  Eigen::Matrix2d shearY;
  shearY << 1, 0, 0.8, 1;  // y += 0.8 x
  const Eigen::MatrixX2d targets = affineMap(rest, shearY, {0, 0});
  // Short segments inside the handles' hull, in random directions.
  const Eigen::MatrixX2d a = randomPoints(rng, 400, 25, 75);
  std::uniform_real_distribution<double> turn(0, 2 * M_PI);
  Eigen::MatrixX2d b(a.rows(), 2);
  for (Eigen::Index i = 0; i < a.rows(); ++i) {
    const double t = turn(rng);
    b.row(i) = a.row(i) + 0.1 * Eigen::RowVector2d(std::cos(t), std::sin(t));
  }
  const auto meanLogStretch = [&](MlsVariant variant) {
    const Eigen::MatrixX2d fa = mlsDeform(rest, targets, a, {variant});
    const Eigen::MatrixX2d fb = mlsDeform(rest, targets, b, {variant});
    return ((fb - fa).rowwise().norm().array() / (b - a).rowwise().norm().array())
        .log()
        .abs()
        .mean();
  };
  const double rigid = meanLogStretch(MlsVariant::Rigid),
               affine = meanLogStretch(MlsVariant::Affine);
  INFO("mean |log stretch|: rigid " << rigid << ", affine " << affine);
  CHECK(rigid < 0.8 * affine);  // measured 0.70: q* still follows the shear
}

TEST_CASE("Precomputed MLS deform equals the one-off mlsDeform", "[mls]") {
  std::mt19937 rng(15);
  const Eigen::MatrixX2d rest = restHandles();
  Eigen::MatrixX2d points = randomPoints(rng, 5000, -30, 130);  // enough to run in parallel
  points.row(17) = rest.row(3);
  const Eigen::MatrixX2d targets = rest + randomPoints(rng, 8, -15, 15);
  for (MlsVariant variant : kVariants)
    for (double alpha : {1.0, 1.7}) {
      INFO(name(variant) << ", alpha " << alpha);
      const MlsOptions options{variant, alpha};
      const MlsDeformer deformer(rest, points, options);
      CHECK(deformer.handleCount() == 8);
      CHECK(deformer.pointCount() == 5000);
      const Eigen::MatrixX2d once = mlsDeform(rest, targets, points, options);
      CHECK(maxDifference(deformer.solve(targets), once) <= kSame);
      // A second drag of the same object: nothing is left over from the first.
      const Eigen::MatrixX2d other = rest + randomPoints(rng, 8, -15, 15);
      CHECK(maxDifference(deformer.solve(other), mlsDeform(rest, other, points, options)) <= kSame);
    }
}

TEST_CASE("A point on a rest handle maps exactly to its target", "[mls]") {
  std::mt19937 rng(16);
  const Eigen::MatrixX2d rest = restHandles();
  const Eigen::MatrixX2d targets = rest + randomPoints(rng, 8, -20, 20);
  for (MlsVariant variant : kVariants)
    for (double alpha : {0.5, 1.0, 3.0}) {
      INFO(name(variant) << ", alpha " << alpha);
      const MlsOptions options{variant, alpha};
      const Eigen::MatrixX2d out = MlsDeformer(rest, rest, options).solve(targets);
      CHECK(out == targets);
      CHECK(mlsDeform(rest, targets, rest, options) == targets);
      // Very close to a handle the map is continuous: it tends to the target.
      Eigen::MatrixX2d near = rest;
      near.col(0).array() += 1e-7;
      CHECK(maxDifference(mlsDeform(rest, targets, near, options), targets) <= 1e-4);
    }
}

TEST_CASE("Rigid MLS with all targets on one point keeps the rest offsets", "[mls]") {
  const Eigen::MatrixX2d rest = restHandles();
  const Eigen::MatrixX2d targets = Eigen::MatrixX2d::Constant(8, 2, 5.0);
  Eigen::MatrixX2d points(2, 2);
  points << 40, 40, 200, -100;
  const Eigen::MatrixX2d out = mlsDeform(rest, targets, points, {MlsVariant::Rigid});
  // q* = (5, 5) and no rotation: v − p* + q*, p* the weighted rest centroid.
  for (Eigen::Index i = 0; i < points.rows(); ++i) {
    const Eigen::ArrayXd w = 1.0 / (rest.rowwise() - points.row(i)).rowwise().squaredNorm().array();
    const Eigen::RowVector2d centroid = (rest.array().colwise() * w).colwise().sum() / w.sum();
    const Eigen::RowVector2d expected = points.row(i) - centroid + Eigen::RowVector2d(5, 5);
    CHECK((out.row(i) - expected).norm() <= kExact);
  }
  const Eigen::MatrixX2d sim = mlsDeform(rest, targets, points, {MlsVariant::Similarity});
  CHECK(maxDifference(sim, targets.topRows(2)) <= kExact);  // similarity collapses everything
}

TEST_CASE("A large alpha makes MLS follow the nearest handle's translation", "[mls]") {
  const Eigen::MatrixX2d rest = restHandles();
  Eigen::MatrixX2d targets = rest;
  targets.row(5) += Eigen::RowVector2d(10, -4);  // the handle at (50, 40)
  Eigen::MatrixX2d points(1, 2);
  points << 51, 41;
  for (MlsVariant variant : kVariants) {
    INFO(name(variant));
    const Eigen::MatrixX2d out = mlsDeform(rest, targets, points, {variant, 400.0});
    CHECK(out.allFinite());
    CHECK(maxDifference(out, points.rowwise() + Eigen::RowVector2d(10, -4)) <= 1e-6);
  }
}

TEST_CASE("MLS rejects bad control points, targets, points and alpha with their location",
          "[mls]") {
  const Eigen::MatrixX2d rest = restHandles(), points = rest * 0.5;
  const auto make = [](const Eigen::MatrixX2d& r, const Eigen::MatrixX2d& v, MlsOptions o = {}) {
    return [=] { MlsDeformer(r, v, o); };
  };
  CHECK(locationOf(make(rest.topRows(1), points)) == "rest");
  CHECK(locationOf(make(rest.topRows(2), points, {MlsVariant::Affine})) == "rest");
  CHECK(locationOf(make(rest.topRows(2), points, {MlsVariant::Similarity})) == "no throw");
  Eigen::MatrixX2d collinear(4, 2);
  collinear << 0, 0, 1, 1, 3, 3, -2, -2;
  CHECK(locationOf(make(collinear, points, {MlsVariant::Affine})) == "rest");
  CHECK(locationOf(make(collinear, points, {MlsVariant::Rigid})) == "no throw");
  Eigen::MatrixX2d coincident = rest;
  coincident.row(6) = rest.row(2);
  coincident.row(7) = rest.row(2);
  CHECK(locationOf(make(coincident, points)) == "rest/6");
  Eigen::MatrixX2d nan = rest;
  nan(4, 1) = std::nan("");
  CHECK(locationOf(make(nan, points)) == "rest/4");
  Eigen::MatrixX2d badPoints = points;
  badPoints(3, 0) = HUGE_VAL;
  CHECK(locationOf(make(rest, badPoints)) == "points/3");
  for (double alpha : {0.0, -1.0, std::nan(""), HUGE_VAL}) {
    INFO("alpha " << alpha);
    CHECK(locationOf(make(rest, points, {MlsVariant::Rigid, alpha})) == "alpha");
  }

  const MlsDeformer deformer(rest, points);
  CHECK(locationOf([&] { deformer.solve(rest.topRows(7)); }) == "targets");
  Eigen::MatrixX2d badTargets = rest;
  badTargets(5, 0) = std::nan("");
  CHECK(locationOf([&] { deformer.solve(badTargets); }) == "targets/5");
  CHECK(locationOf([&] { mlsDeform(rest, badTargets, points); }) == "targets/5");
  CHECK(locationOf([&] { mlsDeform(rest, rest, badPoints); }) == "points/3");
  CHECK(locationOf([&] { mlsDeform(coincident, coincident, points); }) == "rest/6");
}

TEST_CASE("Warping an image with unmoved handles returns it byte for byte", "[mls]") {
  const ImageRgba8 image = gradientImage();
  const Eigen::MatrixX2d rest = imageHandles();
  for (MlsVariant variant : kVariants)
    for (int cellSize : {1, 7, 8, 100}) {
      INFO(name(variant) << ", cell " << cellSize);
      MlsWarpOptions options;
      options.mls.variant = variant;
      options.cellSize = cellSize;
      const ImageRgba8 out = warpImage(image, rest, rest, options);
      CHECK(out.width == image.width);
      CHECK(out.height == image.height);
      CHECK(out.pixels == image.pixels);
    }
  // Images one pixel wide or high have a single grid line along that axis.
  for (const auto& [w, h] : {std::pair{1, 5}, std::pair{6, 1}, std::pair{1, 1}}) {
    const ImageRgba8 thin = gradientImage(w, h);
    CHECK(warpImage(thin, rest, rest).pixels == thin.pixels);
  }
}

TEST_CASE("Warping with handles translated by whole pixels shifts the image", "[mls]") {
  const ImageRgba8 image = gradientImage();
  const Eigen::MatrixX2d rest = imageHandles();
  const int dx = 5, dy = -3;
  const Eigen::MatrixX2d targets = rest.rowwise() + Eigen::RowVector2d(dx, dy);
  for (MlsVariant variant : kVariants) {
    INFO(name(variant));
    MlsWarpOptions options;
    options.mls.variant = variant;
    options.background = {1, 2, 3, 4};
    const ImageRgba8 out = warpImage(image, rest, targets, options);
    int mismatches = 0;
    for (int y = 0; y < image.height; ++y)
      for (int x = 0; x < image.width; ++x) {
        const int sx = x - dx, sy = y - dy;
        const bool inside = sx >= 0 && sx < image.width && sy >= 0 && sy < image.height;
        const std::uint8_t* got = pixel(out, x, y);
        const std::uint8_t* want = inside ? pixel(image, sx, sy) : options.background.data();
        mismatches += !std::equal(got, got + 4, want);
      }
    CHECK(mismatches == 0);
  }
}

TEST_CASE("Warping with handles turned a quarter about the centre rotates a square image",
          "[mls]") {
  const ImageRgba8 image = gradientImage(40, 40);
  Eigen::MatrixX2d rest(4, 2);
  rest << 5, 7, 33, 4, 20, 22, 9, 35;
  // A quarter turn about (20, 20): (x, y) ↦ (20 − (y − 20), 20 + (x − 20)).
  const Eigen::MatrixX2d targets = test::rigidMotion(rest, M_PI / 2, {20, 20}, {0, 0});
  const ImageRgba8 out = warpImage(image, rest, targets);  // rigid, cells of 8 px
  int mismatches = 0;
  for (int y = 0; y < 40; ++y)
    for (int x = 0; x < 40; ++x) {
      // Output pixel centre c = (x + ½, y + ½) reads the input at the inverse turn of c.
      const int sx = y, sy = 39 - x;
      const std::uint8_t* got = pixel(out, x, y);
      mismatches += !std::equal(got, got + 4, pixel(image, sx, sy));
    }
  CHECK(mismatches == 0);
}

TEST_CASE("Image warping interpolates in premultiplied alpha", "[mls]") {
  // Opaque red on the left half, transparent green on the right.
  ImageRgba8 image{16, 8, std::vector<std::uint8_t>(4 * 16 * 8)};
  for (int y = 0; y < 8; ++y)
    for (int x = 0; x < 16; ++x) {
      std::uint8_t* p = image.pixels.data() + 4 * (y * 16 + x);
      if (x < 8)
        p[0] = 255, p[3] = 255;
      else
        p[1] = 255;
    }
  Eigen::MatrixX2d rest(3, 2);
  rest << 2, 2, 14, 3, 8, 7;
  // Half a pixel to the right: output pixel 8 reads halfway between texels 7 and 8.
  const Eigen::MatrixX2d targets = rest.rowwise() + Eigen::RowVector2d(0.5, 0);
  for (MlsVariant variant : kVariants) {
    INFO(name(variant));
    MlsWarpOptions options;
    options.mls.variant = variant;
    const ImageRgba8 out = warpImage(image, rest, targets, options);
    for (int y = 0; y < 8; ++y) {
      const std::uint8_t* edge = pixel(out, 8, y);
      CHECK(int(edge[0]) == 255);  // red, no green from the transparent texel
      CHECK(int(edge[1]) == 0);
      CHECK(std::abs(int(edge[3]) - 128) <= 1);
      CHECK(int(pixel(out, 4, y)[0]) == 255);
      CHECK(int(pixel(out, 4, y)[3]) == 255);
    }
  }
}

TEST_CASE("Image warping of a drag keeps a uniform opaque image uniform inside", "[mls]") {
  ImageRgba8 image{64, 48, std::vector<std::uint8_t>(4 * 64 * 48)};
  for (size_t i = 0; i < image.pixels.size(); i += 4)
    image.pixels[i] = 30, image.pixels[i + 1] = 140, image.pixels[i + 2] = 220,
    image.pixels[i + 3] = 255;
  const Eigen::MatrixX2d rest = imageHandles();
  Eigen::MatrixX2d targets = rest;
  targets.row(2) += Eigen::RowVector2d(6.3, -4.1);
  MlsWarpOptions options;
  options.background = {0, 0, 0, 0};
  const ImageRgba8 out = warpImage(image, rest, targets, options);
  int uniform = 0, background = 0;
  for (int y = 0; y < 48; ++y)
    for (int x = 0; x < 64; ++x) {
      const std::uint8_t* p = pixel(out, x, y);
      if (p[0] == 30 && p[1] == 140 && p[2] == 220 && p[3] == 255)
        ++uniform;
      else if (p[3] == 0)
        ++background;
    }
  CHECK(uniform + background == 64 * 48);
  CHECK(uniform > 64 * 48 * 9 / 10);
}

TEST_CASE("Image warping rejects bad images, cell sizes and control points with their location",
          "[mls]") {
  const ImageRgba8 image = gradientImage();
  const Eigen::MatrixX2d rest = imageHandles();
  const auto warp = [&](const ImageRgba8& im, const Eigen::MatrixX2d& r, const Eigen::MatrixX2d& t,
                        MlsWarpOptions o = {}) { return [=] { warpImage(im, r, t, o); }; };
  CHECK(locationOf(warp(ImageRgba8{}, rest, rest)) == "image");
  ImageRgba8 shortImage = image;
  shortImage.pixels.pop_back();
  CHECK(locationOf(warp(shortImage, rest, rest)) == "image");
  MlsWarpOptions zeroCell;
  zeroCell.cellSize = 0;
  CHECK(locationOf(warp(image, rest, rest, zeroCell)) == "cellSize");
  MlsWarpOptions badAlpha;
  badAlpha.mls.alpha = -2;
  CHECK(locationOf(warp(image, rest, rest, badAlpha)) == "alpha");
  CHECK(locationOf(warp(image, rest.topRows(1), rest.topRows(1))) == "rest");
  Eigen::MatrixX2d coincident = rest;
  coincident.row(4) = rest.row(0);
  CHECK(locationOf(warp(image, coincident, rest)) == "rest/4");
  CHECK(locationOf(warp(image, rest, rest.topRows(4))) == "targets");
  CHECK(locationOf(warp(image, rest, coincident)) == "targets/4");
  Eigen::MatrixX2d nan = rest;
  nan(1, 0) = std::nan("");
  CHECK(locationOf(warp(image, rest, nan)) == "targets/1");
  Eigen::MatrixX2d line(3, 2);
  line << 1, 1, 2, 2, 3, 3;
  MlsWarpOptions affine;
  affine.mls.variant = MlsVariant::Affine;
  CHECK(locationOf(warp(image, rest.topRows(3), line, affine)) == "targets");
}

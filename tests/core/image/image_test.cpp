#include "core/image/image.h"

#include <catch2/catch.hpp>
#include <cstdint>
#include <random>
#include <string>

#include "core/base/errors.h"
#include "tests/data_files.h"

using namespace deform;

namespace {

std::string asString(const std::vector<std::uint8_t>& bytes) {
  return std::string(bytes.begin(), bytes.end());
}

/// A 3×2 8-bit grayscale PNG without alpha; pixels 0, 128, 255 / 10, 20, 30.
const unsigned char kGrayPng[] = {
    0x89, 0x50, 0x4e, 0x47, 0x0d, 0x0a, 0x1a, 0x0a, 0x00, 0x00, 0x00, 0x0d, 0x49, 0x48, 0x44, 0x52,
    0x00, 0x00, 0x00, 0x03, 0x00, 0x00, 0x00, 0x02, 0x08, 0x00, 0x00, 0x00, 0x00, 0xb8, 0x1f, 0x39,
    0xc6, 0x00, 0x00, 0x00, 0x09, 0x6f, 0x46, 0x46, 0x73, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,
    0x00, 0x00, 0xda, 0x2a, 0xb6, 0xce, 0x00, 0x00, 0x00, 0x10, 0x49, 0x44, 0x41, 0x54, 0x08, 0xd7,
    0x63, 0x60, 0x68, 0xf8, 0xcf, 0xc8, 0xc5, 0xc5, 0x05, 0x00, 0x08, 0x43, 0x01, 0x9f, 0x79, 0xea,
    0x7a, 0x9f, 0x00, 0x00, 0x00, 0x00, 0x49, 0x45, 0x4e, 0x44, 0xae, 0x42, 0x60, 0x82,
};

/// A GIF of one 1×1 image on a `width`×`height` logical screen.
std::string gifOnScreen(unsigned width, unsigned height) {
  std::string gif = "GIF89a";
  for (const unsigned side : {width, height}) {
    gif += static_cast<char>(side & 0xff);
    gif += static_cast<char>(side >> 8);
  }
  // Global colour table of 2 (black, white); graphic control; image 1×1 at
  // 0, 0; LZW minimum code size 2, one data block; trailer.
  const unsigned char rest[] = {0x80, 0x00, 0x00, 0x00, 0x00, 0x00, 0xff, 0xff, 0xff, 0x21, 0xf9,
                                0x04, 0x01, 0x00, 0x00, 0x00, 0x00, 0x2c, 0x00, 0x00, 0x00, 0x00,
                                0x01, 0x00, 0x01, 0x00, 0x00, 0x02, 0x02, 0x44, 0x01, 0x00, 0x3b};
  gif.append(std::begin(rest), std::end(rest));
  return gif;
}

}  // namespace

TEST_CASE("PNG encoding round-trips RGBA bytes exactly, semi-transparent pixels included",
          "[image]") {
  // Random colours under every alpha, including 0 and faint values where a
  // premultiplied round trip would lose the colour.
  ImageRgba8 image;
  image.width = 37;
  image.height = 23;
  image.pixels.resize(std::size_t(image.width) * image.height * 4);
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> byte(0, 255);
  for (std::size_t p = 0; p < image.pixels.size() / 4; ++p) {
    for (int c = 0; c < 3; ++c) image.pixels[4 * p + c] = static_cast<std::uint8_t>(byte(rng));
    image.pixels[4 * p + 3] = static_cast<std::uint8_t>(p % 5 == 0   ? 0
                                                        : p % 5 == 1 ? 255
                                                                     : byte(rng));
  }

  const std::vector<std::uint8_t> png = encodePng(image);
  REQUIRE(png.size() > 8);
  CHECK(std::string(png.begin(), png.begin() + 8) == "\x89PNG\r\n\x1a\n");

  const ImageRgba8 decoded = decodeImage(asString(png));
  CHECK(decoded.width == image.width);
  CHECK(decoded.height == image.height);
  CHECK(decoded.pixels == image.pixels);

  ImageRgba8 wrongSize = image;
  wrongSize.pixels.pop_back();
  CHECK_THROWS_AS(encodePng(wrongSize), InvalidInput);
}

TEST_CASE("Decoding gives RGBA: the cut-outs of data/ at their sizes, gray as opaque RGB",
          "[image]") {
  struct Sample {
    const char* file;
    int width, height;
  };
  for (const Sample& sample : {Sample{"puffin.png", 182, 217}, Sample{"caterpillar.png", 125, 160},
                               Sample{"ballerina.png", 132, 272}}) {
    INFO(sample.file);
    const std::string bytes = test::dataFile(sample.file);
    const ImageRgba8 image = decodeImage(bytes);
    CHECK(image.width == sample.width);
    CHECK(image.height == sample.height);
    REQUIRE(image.pixels.size() == std::size_t(image.width) * image.height * 4);
    int transparent = 0, opaque = 0;
    for (std::size_t p = 3; p < image.pixels.size(); p += 4) {
      transparent += image.pixels[p] == 0;
      opaque += image.pixels[p] == 255;
    }
    CHECK(transparent > 0);
    CHECK(opaque > 0);
  }

  const ImageRgba8 gray = decodeImage(std::string(std::begin(kGrayPng), std::end(kGrayPng)));
  REQUIRE(gray.width == 3);
  REQUIRE(gray.height == 2);
  const std::vector<std::uint8_t> expected = {0,   0,   0,   255, 128, 128, 128, 255,
                                              255, 255, 255, 255, 10,  10,  10,  255,
                                              20,  20,  20,  255, 30,  30,  30,  255};
  CHECK(gray.pixels == expected);
}

TEST_CASE("Decoding rejects bytes that are not a whole image", "[image]") {
  // A PNG of our own, so this test does not depend on the shared data.
  ImageRgba8 picture{64, 48, std::vector<std::uint8_t>(64 * 48 * 4)};
  std::mt19937 noiseRng(5);
  for (auto& value : picture.pixels) value = static_cast<std::uint8_t>(noiseRng());
  const std::string puffin = asString(encodePng(picture));
  SECTION("empty") { CHECK_THROWS_AS(decodeImage(""), InvalidInput); }
  SECTION("random bytes") {
    std::mt19937 rng(11);
    std::uniform_int_distribution<int> byte(0, 255);
    std::string noise(4096, '\0');
    for (char& c : noise) c = static_cast<char>(byte(rng));
    CHECK_THROWS_AS(decodeImage(noise), InvalidInput);
  }
  SECTION("a PNG cut in half") {
    CHECK_THROWS_AS(decodeImage(puffin.substr(0, puffin.size() / 2)), InvalidInput);
  }
  SECTION("a PNG signature and header only") {
    CHECK_THROWS_AS(decodeImage(puffin.substr(0, 33)), InvalidInput);
  }
}

TEST_CASE("Decoding refuses a PNG whose chunks stop before IEND, and ignores bytes after it",
          "[image]") {
  const ImageRgba8 picture{8, 6, std::vector<std::uint8_t>(8 * 6 * 4, 100)};
  const std::string png = asString(encodePng(picture));
  const std::size_t iend = 12;  // the last chunk: length, "IEND", no data, CRC
  CHECK_THROWS_AS(decodeImage(png.substr(0, png.size() - iend)), InvalidInput);
  CHECK_THROWS_AS(decodeImage(png.substr(0, png.size() - 1)), InvalidInput);
  CHECK(decodeImage(png + "bytes after the end").pixels == picture.pixels);
}

TEST_CASE("Decoding refuses a GIF whose screen is over the pixel limit before opening it",
          "[image]") {
  // The GIF reader allocates the whole screen when it opens the file: 1.6 GB
  // for 20000×20000, and std::length_error for 65535×65535.
  CHECK(decodeImage(gifOnScreen(1, 1)).width == 1);
  for (const unsigned side : {20000u, 65535u}) {
    INFO("screen " << side << "×" << side);
    try {
      decodeImage(gifOnScreen(side, side));
      FAIL("a GIF over the limit was decoded");
    } catch (const InvalidInput& e) {
      CHECK(e.location() == "pixels");
    }
  }
  try {
    decodeImage(gifOnScreen(100, 100), 99 * 100);
    FAIL("a GIF over the caller's limit was decoded");
  } catch (const InvalidInput& e) {
    CHECK(e.location() == "pixels");
  }
}

TEST_CASE("Decoding refuses BMP and WebP headers over the pixel limit before opening them",
          "[image]") {
  // An RLE BMP of 26370×29184, which the BMP reader decodes into 770 MB when
  // it opens the file, and a bare lossless WebP bitstream of 6913×11373.
  const unsigned char bmp[] = {0x42, 0x4d, 0x46, 0x00, 0x00, 0xff, 0xff, 0xff, 0xff, 0xff, 0x35,
                               0x00, 0x00, 0x00, 0x28, 0x00, 0x00, 0x00, 0x02, 0x67, 0x00, 0x00,
                               0x00, 0x72, 0x00, 0x00, 0x01, 0x00, 0x18, 0x00, 0x01, 0x00, 0x00,
                               0x00, 0xf0, 0xff, 0xff, 0xff, 0x62, 0x13, 0x0b, 0x42, 0x4d, 0x46,
                               0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x37, 0x00, 0x00};
  const unsigned char webp[] = {0x2f, 0x00, 0x1b, 0x1b, 0x1b, 0x1b, 0x1b, 0x1b, 0x1b, 0x1b, 0x1b,
                                0x1b, 0x1b, 0x1b, 0x1b, 0x00, 0x00, 0x00, 0x36, 0x00, 0x00, 0x00,
                                0x00, 0x28, 0x02, 0x09, 0x00, 0x36, 0x00, 0x00, 0x13, 0x23, 0x50};
  for (const std::string& bytes : {std::string(std::begin(bmp), std::end(bmp)),
                                   std::string(std::begin(webp), std::end(webp))}) {
    try {
      decodeImage(bytes, 1 << 20);
      FAIL("an image over the limit was decoded");
    } catch (const InvalidInput& e) {
      CHECK(e.location() == "pixels");
    }
  }
}

TEST_CASE("Every PNG compression level gives the same pixels back", "[image]") {
  ImageRgba8 picture{40, 30, std::vector<std::uint8_t>(40 * 30 * 4)};
  for (std::size_t i = 0; i < picture.pixels.size(); ++i)
    picture.pixels[i] = static_cast<std::uint8_t>((i * 7) % 251);
  for (const PngFilter filter : {PngFilter::Adaptive, PngFilter::Up})
    for (int level : {0, 1, 6, 9}) {
      INFO("level " << level << (filter == PngFilter::Up ? ", up filter" : ""));
      const std::vector<std::uint8_t> png = encodePng(picture, {level, filter});
      CHECK(decodeImage(asString(png)).pixels == picture.pixels);
    }
  CHECK(decodeImage(asString(encodePng(picture, kFastPng))).pixels == picture.pixels);
  CHECK_THROWS_AS(encodePng(picture, {-1}), InvalidInput);
  CHECK_THROWS_AS(encodePng(picture, {10}), InvalidInput);
}

TEST_CASE("Decoding refuses images over the caller's pixel limit before reading them", "[image]") {
  const ImageRgba8 picture{64, 48, std::vector<std::uint8_t>(64 * 48 * 4, 200)};
  const std::string png = asString(encodePng(picture));
  CHECK(decodeImage(png, 64 * 48).width == 64);
  try {
    decodeImage(png, 64 * 48 - 1);
    FAIL("an image over the limit was decoded");
  } catch (const InvalidInput& e) {
    CHECK(std::string(e.what()).find("at most 3071") != std::string::npos);
  }
}

TEST_CASE("An animation of frames is a looping GIF that decodes to its first frame", "[image]") {
  std::vector<ImageRgba8> frames;
  for (int f = 0; f < 4; ++f) {
    ImageRgba8 frame{32, 24, std::vector<std::uint8_t>(32 * 24 * 4, 0)};
    for (int y = 0; y < 24; ++y)
      for (int x = 8 * f; x < 8 * f + 8; ++x) {
        std::uint8_t* p = &frame.pixels[4 * (y * 32 + x)];
        p[0] = 220, p[1] = 40, p[2] = 20, p[3] = 255;
      }
    frames.push_back(frame);
  }
  const std::vector<std::uint8_t> gif = encodeGif(frames, 10);
  REQUIRE(gif.size() > 6);
  CHECK(std::string(gif.begin(), gif.begin() + 6).rfind("GIF8", 0) == 0);
  const ImageRgba8 first = decodeImage(asString(gif));
  CHECK(first.width == 32);
  CHECK(first.height == 24);
  CHECK(first.pixels[4 * (5 * 32 + 3) + 0] > 150);   // red stripe in frame 0
  CHECK(first.pixels[4 * (5 * 32 + 20) + 0] < 100);  // not red elsewhere
  frames[2].width = 31;
  CHECK_THROWS_AS(encodeGif(frames, 10), InvalidInput);
  CHECK_THROWS_AS(encodeGif({}, 10), InvalidInput);
  CHECK_THROWS_AS(encodeGif({frames[0]}, 0), InvalidInput);
}

TEST_CASE("The fast PNG, encoded in strips on several threads, decodes to the same pixels",
          "[image]") {
  // Tall enough for one strip per thread; rows that differ, so that the up
  // filter and the joins between strips matter.
  ImageRgba8 picture{300, 517, std::vector<std::uint8_t>(300 * 517 * 4)};
  std::mt19937 rng(3);
  for (int y = 0; y < picture.height; ++y)
    for (int x = 0; x < picture.width; ++x) {
      std::uint8_t* p = &picture.pixels[4 * (std::size_t(y) * picture.width + x)];
      p[0] = static_cast<std::uint8_t>(x + y);
      p[1] = static_cast<std::uint8_t>(rng() % 7 + y / 3);
      p[2] = static_cast<std::uint8_t>(x * y);
      p[3] = static_cast<std::uint8_t>((x / 10 + y / 10) % 2 ? 255 : rng() % 256);
    }
  for (int level : {0, 1, 9}) {
    INFO("level " << level);
    const std::vector<std::uint8_t> png = encodePng(picture, {level, PngFilter::Up});
    const ImageRgba8 decoded = decodeImage(asString(png));
    REQUIRE(decoded.width == picture.width);
    REQUIRE(decoded.height == picture.height);
    CHECK(decoded.pixels == picture.pixels);
  }
}

namespace {

/// An uncompressed little-endian TIFF of `width`×`height` with `samples`
/// 8-bit samples per pixel (RGB, the rest extra samples), one strip whose
/// byte count says it is whole; `data` are the strip's bytes (may be short).
std::string tiff(unsigned width, unsigned height, unsigned samples, const std::string& data) {
  std::string out = std::string("II*\0", 4);
  const auto put16 = [&](unsigned v) {
    out += static_cast<char>(v & 0xff);
    out += static_cast<char>((v >> 8) & 0xff);
  };
  const auto put32 = [&](unsigned long v) {
    for (int k = 0; k < 4; ++k) out += static_cast<char>((v >> (8 * k)) & 0xff);
  };
  constexpr unsigned kEntries = 10;
  const unsigned ifd = 8, ifdBytes = 2 + kEntries * 12 + 4;
  const unsigned bitsAt = ifd + ifdBytes;                   // samples SHORTs of 8
  const unsigned extraAt = bitsAt + 2 * samples;            // (samples − 3) SHORTs
  const unsigned dataAt = extraAt + 2 * (samples > 3 ? samples - 3 : 1);
  put32(ifd);
  put16(kEntries);
  const auto entry = [&](unsigned tag, unsigned type, unsigned long count, unsigned long value) {
    put16(tag);
    put16(type);
    put32(count);
    if (type == 3 && count == 1) {
      put16(static_cast<unsigned>(value));
      put16(0);
    } else {
      put32(value);
    }
  };
  entry(256, 4, 1, width);                                   // ImageWidth
  entry(257, 4, 1, height);                                  // ImageLength
  if (samples == 1)
    entry(258, 3, 1, 8);                                     // BitsPerSample
  else
    entry(258, 3, samples, bitsAt);
  entry(259, 3, 1, 1);                                       // no compression
  entry(262, 3, 1, samples >= 3 ? 2 : 1);                    // RGB or gray
  entry(273, 4, 1, dataAt);                                  // StripOffsets
  entry(277, 3, 1, samples);                                 // SamplesPerPixel
  entry(278, 4, 1, height);                                  // RowsPerStrip
  entry(279, 4, 1, static_cast<unsigned long>(width) * height * samples);  // StripByteCounts
  if (samples > 3)
    entry(338, 3, samples - 3, samples - 3 == 1 ? 2 : extraAt);  // ExtraSamples
  else
    entry(284, 3, 1, 1);                                     // PlanarConfiguration
  put32(0);                                                  // no next IFD
  for (unsigned s = 0; s < samples; ++s) put16(8);
  if (samples > 3)
    for (unsigned s = 3; s < samples; ++s) put16(s == 3 ? 2 : 0);
  else
    put16(0);
  while (out.size() < dataAt) out += '\0';
  return out + data;
}

}  // namespace

TEST_CASE("A small TIFF decodes, and a TIFF declaring many samples per pixel is refused before decoding",
          "[image][tiff]") {
  std::string pixels;
  for (int p = 0; p < 4 * 3; ++p) pixels += std::string{char(10 * p), char(20), char(30), char(255)};
  const ImageRgba8 image = decodeImage(tiff(4, 3, 4, pixels));
  REQUIRE(image.width == 4);
  REQUIRE(image.height == 3);
  CHECK(image.pixels[4 * 5] == 50);
  CHECK(image.pixels[4 * 5 + 3] == 255);
  // 2000×2000 with 1000 samples per pixel: 4 GB of samples in a 4 KB file.
  try {
    decodeImage(tiff(2000, 2000, 1000, std::string(64, '\1')));
    FAIL("a 1000-sample TIFF was decoded");
  } catch (const InvalidInput& e) {
    CHECK(std::string(e.what()).find("channels") != std::string::npos);
  }
  CHECK_THROWS_AS(decodeImage(tiff(4000, 4000, 100, "")), InvalidInput);
}

TEST_CASE("A truncated TIFF is refused, not decoded as zeros", "[image][tiff]") {
  std::string pixels;
  for (int p = 0; p < 64 * 64; ++p) pixels += std::string{char(200), char(20), char(30), char(255)};
  REQUIRE(decodeImage(tiff(64, 64, 4, pixels)).width == 64);
  CHECK_THROWS_AS(decodeImage(tiff(64, 64, 4, pixels.substr(0, pixels.size() / 3))), InvalidInput);
  CHECK_THROWS_AS(decodeImage(tiff(64, 64, 4, "")), InvalidInput);
}

TEST_CASE("Only the promised formats are decoded: PNG, JPEG, GIF, BMP, WebP and TIFF",
          "[image]") {
  // A 2×2 binary PGM (netpbm), which OpenImageIO could read.
  const std::string pgm = std::string("P5\n2 2\n255\n") + std::string("\x01\x02\x03\x04", 4);
  try {
    decodeImage(pgm);
    FAIL("a PGM was decoded");
  } catch (const InvalidInput& e) {
    CHECK(std::string(e.what()).find("PNG, JPEG, GIF, BMP, WebP or TIFF") != std::string::npos);
  }
  CHECK(decodeImage(std::string(reinterpret_cast<const char*>(kGrayPng), sizeof kGrayPng)).width ==
        3);
}

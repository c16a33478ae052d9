#include "core/image/image.h"

#include <OpenImageIO/filesystem.h>
#include <OpenImageIO/imageio.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <string>

#include "core/base/errors.h"
#include "core/image/png_strips.h"

namespace deform {

namespace {

/// Most channels (samples per pixel) a decoded picture may have.
constexpr int kMaxChannels = 4;

/// The file name OpenImageIO is given for an in-memory image. It has no
/// extension, so every reader is tried; readers use the attached proxy, and
/// one that cannot is refused. No file can exist at this path (/dev/null is
/// not a directory), so no reader can pick up a file instead.
constexpr const char* kMemoryName = "/dev/null/in-memory-image";

/// Attaches an IO proxy through a configuration spec: OpenImageIO 2.4 readers
/// only honour the proxy passed this way (the `ioproxy` argument of
/// ImageInput::open is not forwarded to the readers it tries).
void attachProxy(OIIO::ImageSpec& spec, OIIO::Filesystem::IOProxy* proxy) {
  void* pointer = proxy;
  spec.attribute("oiio:ioproxy", OIIO::TypeDesc::PTR, &pointer);
}

/// Collects and clears the errors an OpenImageIO object and the library hold,
/// so that none is left pending (OpenImageIO prints unretrieved errors).
template <class T>
std::string errorsOf(T& io) {
  std::string message = io.geterror();
  const std::string global = OIIO::geterror();
  if (!global.empty()) message += (message.empty() ? "" : "; ") + global;
  while (!message.empty() && message.back() == '\n') message.pop_back();
  // One line: readers stack their messages on separate lines.
  for (std::size_t at = message.find('\n'); at != std::string::npos; at = message.find('\n', at))
    message.replace(at, 1, "; ");
  return message.empty() ? std::string("unknown error") : message;
}

/// The pixel count a GIF, BMP or WebP header declares, 0 for other bytes.
/// OpenImageIO 2.4's readers of these formats allocate and fill a buffer of
/// that size when the file is opened, before the caller sees the size, and
/// do not consult its "limits:imagesize_MB": a 43-byte GIF declaring a
/// 20000×20000 screen costs 1.6 GB (65535×65535 overflows the reader's int
/// arithmetic into std::length_error), a 54-byte RLE BMP of 26370×29184
/// costs 770 MB, a 33-byte WebP bitstream of 6913×11373 314 MB.
unsigned long long declaredPixels(const std::string& bytes) {
  const auto littleEndian = [&](std::size_t at, int size) {
    unsigned long long value = 0;
    for (int k = size - 1; k >= 0; --k)
      value = value << 8 | static_cast<unsigned char>(bytes[at + k]);
    return value;
  };
  // giflib checks only the "GIF" signature; the logical screen follows the
  // version.
  if (bytes.size() >= 10 && bytes.compare(0, 3, "GIF") == 0)
    return littleEndian(6, 2) * littleEndian(8, 2);
  // WebP in a RIFF container, or a bare VP8L or VP8 bitstream (libwebp takes
  // both). VP8L: the signature 0x2f, then 14-bit sides − 1 and a 3-bit
  // version 0; VP8: a 3-byte frame tag, the start code, 14-bit sides.
  const auto vp8l = [&](std::size_t at) -> unsigned long long {
    const unsigned long long bits = littleEndian(at + 1, 4);
    if (static_cast<unsigned char>(bytes[at]) != 0x2f || bits >> 29 != 0) return 0;
    return ((bits & 0x3fff) + 1) * (((bits >> 14) & 0x3fff) + 1);
  };
  const auto vp8 = [&](std::size_t at) -> unsigned long long {
    if (bytes.compare(at + 3, 3, "\x9d\x01\x2a") != 0) return 0;
    return (littleEndian(at + 6, 2) & 0x3fff) * (littleEndian(at + 8, 2) & 0x3fff);
  };
  if (bytes.size() >= 30 && bytes.compare(0, 4, "RIFF") == 0 && bytes.compare(8, 4, "WEBP") == 0) {
    if (bytes.compare(12, 4, "VP8X") == 0)
      return (littleEndian(24, 3) + 1) * (littleEndian(27, 3) + 1);
    if (bytes.compare(12, 4, "VP8L") == 0) return vp8l(20);
    if (bytes.compare(12, 4, "VP8 ") == 0) return vp8(20);
  }
  if (bytes.size() >= 10) {
    if (const unsigned long long pixels = vp8l(0)) return pixels;
    if (const unsigned long long pixels = vp8(0)) return pixels;
  }
  // The BMP signatures OpenImageIO's reader takes; the info header follows
  // the 14-byte file header, its size first.
  bool bmp = false;
  for (const char* signature : {"BM", "BA", "CI", "CP", "PT"})
    bmp = bmp || (bytes.size() >= 26 && bytes.compare(0, 2, signature) == 0);
  if (!bmp) return 0;
  if (littleEndian(14, 4) == 12) return littleEndian(18, 2) * littleEndian(20, 2);  // OS/2 1.x
  // Signed 32-bit sides; a negative height means rows top to bottom.
  const auto side = [&](std::size_t at) {
    const auto value = static_cast<std::int32_t>(static_cast<std::uint32_t>(littleEndian(at, 4)));
    return static_cast<unsigned long long>(std::llabs(static_cast<long long>(value)));
  };
  return side(18) * side(22);
}

/// Whether PNG bytes hold whole chunks up to IEND (true for bytes that are
/// not a PNG). OpenImageIO 2.4's PNG reader leaks its error message when
/// libpng reads past the end of the data (the read callback longjmps over a
/// std::string), one leak per truncated upload; with every chunk whole up to
/// IEND, libpng never reads past the end.
bool pngChunksComplete(const std::string& bytes) {
  static constexpr char kSignature[] = "\x89PNG\r\n\x1a\n";
  if (bytes.compare(0, 8, kSignature, 8) != 0) return true;
  std::size_t at = 8;
  // Each chunk: 4-byte big-endian length, 4-byte type, data, 4-byte CRC.
  while (bytes.size() - at >= 12) {
    std::uint64_t length = 0;
    for (int k = 0; k < 4; ++k) length = length << 8 | static_cast<unsigned char>(bytes[at + k]);
    if (length > bytes.size() - at - 12) return false;
    const bool end = bytes.compare(at + 4, 4, "IEND") == 0;
    at += 12 + static_cast<std::size_t>(length);
    if (end) return true;
  }
  return false;
}

/// The formats decoded, by their signature: the ones the API promises. Other
/// formats OpenImageIO could read are refused before any reader sees them,
/// so that a reader nobody relies on cannot be made to allocate (OpenImageIO
/// tries every reader it has on bytes without a known extension).
/// @return OpenImageIO's name of the format, or null
const char* supportedFormat(const std::string& bytes) {
  const auto starts = [&](const char* signature, std::size_t size, std::size_t at = 0) {
    return bytes.size() >= at + size && bytes.compare(at, size, signature, size) == 0;
  };
  if (starts("\x89PNG\r\n\x1a\n", 8)) return "png";
  if (starts("\xff\xd8\xff", 3)) return "jpeg";
  if (starts("GIF87a", 6) || starts("GIF89a", 6)) return "gif";
  if (starts("RIFF", 4) && starts("WEBP", 4, 8)) return "webp";
  if (starts("II*\0", 4) || starts("MM\0*", 4) || starts("II+\0", 4) || starts("MM\0+", 4))
    return "tiff";
  for (const char* signature : {"BM", "BA", "CI", "CP", "PT"})
    if (starts(signature, 2) && bytes.size() >= 26) return "bmp";
  return nullptr;
}

constexpr const char* kSupportedFormats = "PNG, JPEG, GIF, BMP, WebP or TIFF";

std::string globalError() {
  std::string message = OIIO::geterror();
  while (!message.empty() && message.back() == '\n') message.pop_back();
  return message.empty() ? std::string("unknown error") : message;
}

}  // namespace

std::vector<std::uint8_t> encodePng(const ImageRgba8& image, const PngOptions& options) {
  const int level = options.level;
  if (level < 0 || level > 9)
    throw InvalidInput("the PNG compression level must be in [0, 9], not " + std::to_string(level),
                       "level");
  if (image.width <= 0 || image.height <= 0)
    throw InvalidInput("an image to encode needs a positive width and height");
  const std::size_t expected = std::size_t(image.width) * std::size_t(image.height) * 4;
  if (image.pixels.size() != expected)
    throw InvalidInput("image pixels hold " + std::to_string(image.pixels.size()) + " bytes; a " +
                       std::to_string(image.width) + "×" + std::to_string(image.height) +
                       " RGBA image needs " + std::to_string(expected));

  // One filter on every row: libpng cannot encode in parallel, so the
  // project's strip encoder does it on all cores.
  if (options.filter == PngFilter::Up) return detail::encodePngStrips(image, level);

  std::vector<unsigned char> buffer;
  OIIO::Filesystem::IOVecOutput proxy(buffer);
  auto out = OIIO::ImageOutput::create("png");
  if (!out) throw NumericalFailure("no PNG writer: " + globalError());

  OIIO::ImageSpec spec(image.width, image.height, 4, OIIO::TypeDesc::UINT8);
  // Straight alpha as stored: no premultiplication on the way out, which
  // would otherwise lose the colour of faint pixels.
  spec.attribute("oiio:UnassociatedAlpha", 1);
  spec.attribute("png:compressionLevel", level);
  attachProxy(spec, &proxy);
  if (!out->open(kMemoryName, spec)) throw NumericalFailure("PNG encoding: " + errorsOf(*out));
  if (!out->write_image(OIIO::TypeDesc::UINT8, image.pixels.data()))
    throw NumericalFailure("PNG encoding: " + errorsOf(*out));
  if (!out->close()) throw NumericalFailure("PNG encoding: " + errorsOf(*out));
  return std::vector<std::uint8_t>(buffer.begin(), buffer.end());
}

std::vector<std::uint8_t> encodeGif(const std::vector<ImageRgba8>& frames, double framesPerSecond) {
  if (frames.empty()) throw InvalidInput("an animation needs at least one frame", "frames");
  if (!(framesPerSecond >= 1 && framesPerSecond <= 60))
    throw InvalidInput("the frame rate must be in [1, 60]", "framesPerSecond");
  const int width = frames.front().width, height = frames.front().height;
  for (std::size_t i = 0; i < frames.size(); ++i)
    if (frames[i].width != width || frames[i].height != height || width <= 0 || height <= 0 ||
        frames[i].pixels.size() != std::size_t(width) * std::size_t(height) * 4)
      throw InvalidInput("frame " + std::to_string(i) + " is empty or differs in size",
                         "frames/" + std::to_string(i));

  auto out = OIIO::ImageOutput::create("gif");
  if (!out) throw NumericalFailure("no GIF writer: " + globalError());
  OIIO::ImageSpec spec(width, height, 4, OIIO::TypeDesc::UINT8);
  spec.attribute("oiio:UnassociatedAlpha", 1);
  const int rate[2] = {static_cast<int>(std::lround(framesPerSecond * 100)), 100};
  spec.attribute("FramesPerSecond", OIIO::TypeRational, rate);
  spec.attribute("oiio:LoopCount", 0);
  std::vector<OIIO::ImageSpec> specs(frames.size(), spec);

  // The GIF writer of OpenImageIO 2.4 writes to a file, not through an IO
  // proxy: a private temporary file, read back and removed.
  char path[] = "/tmp/deform-gif-XXXXXX";
  const int fd = ::mkstemp(path);
  if (fd < 0) throw NumericalFailure("GIF encoding: cannot create a temporary file");
  ::close(fd);
  struct Remove {
    const char* path;
    ~Remove() { std::remove(path); }
  } remove{path};
  const std::string name = std::string(path);
  if (!out->open(name + ".gif", static_cast<int>(specs.size()), specs.data()))
    throw NumericalFailure("GIF encoding: " + errorsOf(*out));
  struct RemoveGif {
    std::string path;
    ~RemoveGif() { std::remove(path.c_str()); }
  } removeGif{name + ".gif"};
  for (std::size_t i = 0; i < frames.size(); ++i) {
    if (i > 0 && !out->open(name + ".gif", specs[i], OIIO::ImageOutput::AppendSubimage))
      throw NumericalFailure("GIF encoding: " + errorsOf(*out));
    if (!out->write_image(OIIO::TypeDesc::UINT8, frames[i].pixels.data()))
      throw NumericalFailure("GIF encoding: " + errorsOf(*out));
  }
  if (!out->close()) throw NumericalFailure("GIF encoding: " + errorsOf(*out));
  std::ifstream in(name + ".gif", std::ios::binary);
  return std::vector<std::uint8_t>(std::istreambuf_iterator<char>(in), {});
}

ImageRgba8 decodeImage(const std::string& bytes, unsigned long long maxPixels) {
  maxPixels = std::min(maxPixels, kMaxImagePixels);
  if (bytes.empty()) throw InvalidInput("the image data is empty");

  if (const unsigned long long declared = declaredPixels(bytes); declared > maxPixels)
    throw InvalidInput("the image header declares " + std::to_string(declared) +
                           " pixels; at most " + std::to_string(maxPixels) + " are accepted",
                       "pixels");

  const char* expected = supportedFormat(bytes);
  if (!expected)
    throw InvalidInput(std::string("the data is not an image in a supported format (") +
                       kSupportedFormats + ")");

  if (!pngChunksComplete(bytes))
    throw InvalidInput(
        "the png image is truncated or corrupt: a chunk is cut short or IEND is missing");

  OIIO::Filesystem::IOMemReader proxy(bytes.data(), bytes.size());
  OIIO::ImageSpec config;
  // Keep straight alpha as stored (PNG, TIFF with unassociated alpha)
  // instead of premultiplying it.
  config.attribute("oiio:UnassociatedAlpha", 1);
  attachProxy(config, &proxy);
  OIIO::ImageInput::unique_ptr in;
  try {
    in = OIIO::ImageInput::open(kMemoryName, &config, &proxy);
  } catch (const std::exception&) {
    // A reader sizing a buffer from a corrupt header (std::length_error,
    // std::bad_alloc): the bytes are not a usable image.
    in.reset();
  }
  if (!in) {
    globalError();  // clear it: the message names the internal file name
    throw InvalidInput("the data is not an image in a readable format");
  }
  if (!in->supports("ioproxy")) {
    errorsOf(*in);
    throw InvalidInput("the data is not an image in a readable format");
  }

  const OIIO::ImageSpec spec = in->spec();
  const std::string format = in->format_name();
  if (format != expected) {
    errorsOf(*in);
    throw InvalidInput(std::string("the data is not an image in a supported format (") +
                       kSupportedFormats + ")");
  }
  if (spec.width <= 0 || spec.height <= 0 || spec.nchannels <= 0)
    throw InvalidInput("the " + format + " image is empty (" + std::to_string(spec.width) + "×" +
                       std::to_string(spec.height) + ")");
  if (spec.image_pixels() > maxPixels)
    throw InvalidInput("the " + format + " image is " + std::to_string(spec.width) + "×" +
                           std::to_string(spec.height) + " pixels; at most " +
                           std::to_string(maxPixels) + " are accepted",
                       "pixels");

  // A TIFF header may declare any number of samples per pixel, and the
  // decoded buffer holds them all: 1000 samples on 2000×2000 pixels are 4 GB
  // from a 4 KB upload. Colour, gray and alpha need at most four.
  if (spec.nchannels > kMaxChannels)
    throw InvalidInput("the " + format + " image has " + std::to_string(spec.nchannels) +
                           " channels (samples per pixel); at most " +
                           std::to_string(kMaxChannels) + " (RGBA) are accepted",
                       "channels");
  const int channels = spec.nchannels;
  const std::size_t pixelCount = std::size_t(spec.width) * std::size_t(spec.height);
  std::vector<std::uint8_t> native(pixelCount * channels);
  bool read = false;
  try {
    read = in->read_image(0, 0, 0, channels, OIIO::TypeDesc::UINT8, native.data());
  } catch (const std::exception& e) {
    throw InvalidInput("the " + format + " image is truncated or corrupt: " + e.what() + "; " +
                       errorsOf(*in));
  }
  // Some readers (TIFF's) report a strip cut short as an error but still
  // return its pixels as zeros.
  if (!read || in->has_error())
    throw InvalidInput("the " + format + " image is truncated or corrupt: " + errorsOf(*in));
  in->close();

  // Gray becomes RGB; a missing alpha channel means opaque.
  const int alpha = spec.alpha_channel >= 0 && spec.alpha_channel < channels
                        ? spec.alpha_channel
                        : (channels == 2 || channels == 4 ? channels - 1 : -1);
  const int colourChannels = channels >= 3 ? 3 : 1;
  ImageRgba8 image;
  image.width = spec.width;
  image.height = spec.height;
  image.pixels.resize(pixelCount * 4);
  for (std::size_t p = 0; p < pixelCount; ++p) {
    const std::uint8_t* source = &native[p * channels];
    std::uint8_t* target = &image.pixels[p * 4];
    for (int c = 0; c < 3; ++c) target[c] = source[colourChannels == 3 ? c : 0];
    target[3] = alpha >= 0 ? source[alpha] : 255;
  }
  return image;
}

}  // namespace deform

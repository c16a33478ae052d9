#include "core/image/png_strips.h"

#include <zlib.h>

#include <algorithm>
#include <cstring>
#include <string>

#include "core/base/errors.h"

#ifdef _OPENMP
#include <omp.h>
#endif

namespace deform::detail {

namespace {

void putUint32(std::vector<std::uint8_t>& out, std::uint32_t value) {
  for (int shift = 24; shift >= 0; shift -= 8)
    out.push_back(static_cast<std::uint8_t>(value >> shift));
}

/// A chunk: length, type, data, CRC-32 of type and data.
void putChunk(std::vector<std::uint8_t>& out, const char type[4], const std::uint8_t* data,
              std::size_t size) {
  putUint32(out, static_cast<std::uint32_t>(size));
  const std::size_t at = out.size();
  out.insert(out.end(), type, type + 4);
  out.insert(out.end(), data, data + size);
  const uLong crc = crc32(0L, out.data() + at, static_cast<uInt>(size + 4));
  putUint32(out, static_cast<std::uint32_t>(crc));
}

/// One strip of rows [first, last): filtered scanlines, raw-deflated.
struct Strip {
  std::vector<std::uint8_t> deflated;
  uLong adler = 1;
  std::size_t rawSize = 0;
  bool ok = true;
};

void encodeStrip(const ImageRgba8& image, int first, int last, bool final, int level,
                 Strip& strip) {
  const std::size_t stride = std::size_t(image.width) * 4;
  std::vector<std::uint8_t> raw((stride + 1) * std::size_t(last - first));
  std::uint8_t* out = raw.data();
  for (int y = first; y < last; ++y) {
    const std::uint8_t* row = &image.pixels[std::size_t(y) * stride];
    if (y == 0) {
      *out++ = 0;  // none
      std::memcpy(out, row, stride);
    } else {
      *out++ = 2;  // up
      const std::uint8_t* above = row - stride;
      for (std::size_t i = 0; i < stride; ++i)
        out[i] = static_cast<std::uint8_t>(row[i] - above[i]);
    }
    out += stride;
  }
  strip.rawSize = raw.size();
  strip.adler = adler32(1L, raw.data(), static_cast<uInt>(raw.size()));

  z_stream z{};
  // Raw deflate (no zlib header): the pieces are joined under one header.
  if (deflateInit2(&z, level, Z_DEFLATED, -15, 8, Z_DEFAULT_STRATEGY) != Z_OK) {
    strip.ok = false;
    return;
  }
  strip.deflated.resize(deflateBound(&z, static_cast<uLong>(raw.size())) + 16);
  z.next_in = raw.data();
  z.avail_in = static_cast<uInt>(raw.size());
  z.next_out = strip.deflated.data();
  z.avail_out = static_cast<uInt>(strip.deflated.size());
  const int result = deflate(&z, final ? Z_FINISH : Z_FULL_FLUSH);
  strip.ok = final ? result == Z_STREAM_END : result == Z_OK && z.avail_in == 0;
  strip.deflated.resize(strip.deflated.size() - z.avail_out);
  deflateEnd(&z);
}

}  // namespace

std::vector<std::uint8_t> encodePngStrips(const ImageRgba8& image, int level) {
  int threads = 1;
#ifdef _OPENMP
  threads = omp_get_max_threads();
#endif
  // Strips of at least 64 rows: below that the restarted windows cost more
  // than the threads save.
  const int strips = std::max(1, std::min(threads, image.height / 64));
  std::vector<Strip> pieces(strips);
#pragma omp parallel for num_threads(strips) schedule(static, 1)
  for (int k = 0; k < strips; ++k) {
    const int first = static_cast<int>(std::int64_t(image.height) * k / strips);
    const int last = static_cast<int>(std::int64_t(image.height) * (k + 1) / strips);
    encodeStrip(image, first, last, k == strips - 1, level, pieces[k]);
  }
  uLong adler = 1;
  std::size_t size = 2 + 4;
  for (const Strip& strip : pieces) {
    if (!strip.ok) throw NumericalFailure("PNG encoding: zlib failed");
    adler = adler32_combine(adler, strip.adler, static_cast<z_off_t>(strip.rawSize));
    size += strip.deflated.size();
  }
  std::vector<std::uint8_t> stream;
  stream.reserve(size);
  stream.push_back(0x78);  // deflate, 32 KiB window
  stream.push_back(0x01);  // no dictionary; check bits make the header a multiple of 31
  for (const Strip& strip : pieces)
    stream.insert(stream.end(), strip.deflated.begin(), strip.deflated.end());
  putUint32(stream, static_cast<std::uint32_t>(adler));

  std::vector<std::uint8_t> png = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  std::vector<std::uint8_t> header;
  putUint32(header, static_cast<std::uint32_t>(image.width));
  putUint32(header, static_cast<std::uint32_t>(image.height));
  header.insert(header.end(),
                {8, 6, 0, 0, 0});  // 8-bit RGBA, deflate, adaptive filtering, no interlace
  putChunk(png, "IHDR", header.data(), header.size());
  putChunk(png, "IDAT", stream.data(), stream.size());
  putChunk(png, "IEND", nullptr, 0);
  return png;
}

}  // namespace deform::detail

// libFuzzer target for the picture decoder (core/image/image.h), which reads every
// upload of a cut-out or a warp through OpenImageIO.
//
// The whole input is the file. The pixel limit is small so that each run
// stays fast; a decoded image must have the size it claims. Bad input must
// come out as InvalidInput; any other exception, a crash or a sanitizer
// report is a bug.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>

#include "core/base/errors.h"
#include "core/image/image.h"

namespace {

/// 128×128: enough for the seeds, small enough for thousands of runs a second.
constexpr unsigned long long kFuzzMaxPixels = 1u << 14;

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  try {
    const deform::ImageRgba8 image = deform::decodeImage(bytes, kFuzzMaxPixels);
    if (image.width <= 0 || image.height <= 0 ||
        static_cast<unsigned long long>(image.width) * image.height > kFuzzMaxPixels ||
        image.pixels.size() != std::size_t(image.width) * std::size_t(image.height) * 4)
      std::abort();
  } catch (const deform::InvalidInput&) {
  }
  return 0;
}

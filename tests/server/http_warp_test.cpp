// The stateless moving-least-squares image warp over real HTTP.
#include <catch2/catch.hpp>
#include <chrono>
#include <cstdint>

#include "core/image/image.h"
#include "http_test_support.h"

using namespace deform;
using namespace deform::test;

namespace {

/// A 64×48 picture: a colour gradient with a transparent border.
ImageRgba8 gradient() {
  ImageRgba8 image{64, 48, std::vector<std::uint8_t>(64 * 48 * 4)};
  for (int y = 0; y < 48; ++y)
    for (int x = 0; x < 64; ++x) {
      std::uint8_t* p = &image.pixels[4 * (y * 64 + x)];
      p[0] = static_cast<std::uint8_t>(4 * x);
      p[1] = static_cast<std::uint8_t>(5 * y);
      p[2] = static_cast<std::uint8_t>(128 + x - y);
      p[3] = x < 4 || y < 4 || x >= 60 || y >= 44 ? 0 : 255;
    }
  return image;
}

std::string pngOf(const ImageRgba8& image) {
  const std::vector<std::uint8_t> png = encodePng(image);
  return std::string(png.begin(), png.end());
}

const std::string kRest = "[[10,10],[50,12],[30,40]]";

std::string warpPath(const std::string& rest, const std::string& targets,
                     const std::string& extra = "") {
  return "/v1/warp?rest=" + rest + "&targets=" + targets + extra;
}

}  // namespace

TEST_CASE("Warping with unmoved control points gives the picture back", "[warp]") {
  TestServer server;
  ApiClient client(server.port());
  const ImageRgba8 image = gradient();
  for (const std::string variant : {"rigid", "similarity", "affine"}) {
    INFO(variant);
    const Reply reply = client.sendRaw("POST", warpPath(kRest, kRest, "&variant=" + variant),
                                       pngOf(image), "image/png");
    REQUIRE(reply.status == 200);
    CHECK(reply.header("Content-Type") == "image/png");
    CHECK(decodeImage(reply.body).pixels == image.pixels);
  }
}

TEST_CASE("Moving every control point by whole pixels shifts the picture", "[warp]") {
  TestServer server;
  ApiClient client(server.port());
  const ImageRgba8 image = gradient();
  const Reply reply =
      client.sendRaw("POST", warpPath(kRest, "[[15,7],[55,9],[35,37]]", "&cell_size=4"),
                     pngOf(image), "image/png");
  REQUIRE(reply.status == 200);
  const ImageRgba8 shifted = decodeImage(reply.body);
  for (int y = 10; y < 40; ++y)
    for (int x = 10; x < 55; ++x)
      for (int c = 0; c < 4; ++c)
        REQUIRE(shifted.pixels[4 * (y * 64 + x) + c] ==
                image.pixels[4 * ((y + 3) * 64 + x - 5) + c]);
}

TEST_CASE("The warp takes a form with the picture and its parameters", "[warp]") {
  TestServer server;
  ApiClient client(server.port());
  const ImageRgba8 image = gradient();
  const std::string boundary = "warp-form-boundary";
  std::string body;
  const auto field = [&](const std::string& name, const std::string& value,
                         const std::string& filename = "") {
    body += "--" + boundary + "\r\nContent-Disposition: form-data; name=\"" + name + "\"";
    if (!filename.empty()) body += "; filename=\"" + filename + "\"\r\nContent-Type: image/png";
    body += "\r\n\r\n" + value + "\r\n";
  };
  field("image", pngOf(image), "gradient.png");
  field("rest", kRest);
  field("targets", kRest);
  field("variant", "similarity");
  body += "--" + boundary + "--\r\n";
  const Reply reply =
      client.sendRaw("POST", "/v1/warp", body, "multipart/form-data; boundary=" + boundary);
  REQUIRE(reply.status == 200);
  CHECK(decodeImage(reply.body).pixels == image.pixels);
}

TEST_CASE("Bad warps are refused naming the field", "[warp]") {
  TestServer server;
  ApiClient client(server.port());
  const std::string png = pngOf(gradient());
  const auto expect = [&](const std::string& path, const std::string& body, const std::string& type,
                          int status, const std::string& field) {
    const Reply reply = client.sendRaw("POST", path, body, type);
    INFO(path << " → " << reply.body);
    CHECK(reply.status == status);
    CHECK(reply.errorField() == field);
  };
  expect("/v1/warp?targets=" + kRest, png, "image/png", 400, "/rest");
  expect(warpPath(kRest, "[[10,10],[50,12]]"), png, "image/png", 422, "/targets");
  expect(warpPath("[[10,10],[10,10],[30,40]]", kRest), png, "image/png", 422, "/rest/1");
  expect(warpPath("[[10,10],[50,12]]", "[[10,10],[50,12]]", "&variant=affine"), png, "image/png",
         422, "/rest");
  expect(warpPath("[[10,10],[20,20],[30,30]]", "[[10,10],[20,20],[30,30]]", "&variant=affine"), png,
         "image/png", 422, "/rest");
  expect(warpPath(kRest, kRest, "&variant=bendy"), png, "image/png", 400, "/variant");
  expect(warpPath(kRest, kRest, "&cell_size=0"), png, "image/png", 400, "/cell_size");
  expect(warpPath(kRest, kRest, "&alpha=-1"), png, "image/png", 400, "/alpha");
  expect(warpPath(kRest, kRest), "not a picture", "image/png", 422, "/image");
  const Reply json = client.sendRaw("POST", warpPath(kRest, kRest), "{}", "application/json");
  CHECK(json.status == 415);
}

TEST_CASE("A warp's work is bounded before it starts: points, and grid nodes × points", "[warp]") {
  TestServer server;
  ApiClient client(server.port());
  const std::string png = pngOf(gradient());
  std::string many = "[";
  for (int i = 0; i < 1001; ++i) many += (i ? ",[" : "[") + std::to_string(i % 60) + "," +
                                         std::to_string(i / 60) + "]";
  many += "]";
  // As a form: so many points do not fit in a URL.
  const std::string boundary = "warp-form-boundary";
  std::string body;
  for (const auto& [name, value] : {std::pair<std::string, std::string>{"rest", many},
                                    {"targets", many}})
    body += "--" + boundary + "\r\nContent-Disposition: form-data; name=\"" + name + "\"\r\n\r\n" +
            value + "\r\n";
  body += "--" + boundary + "\r\nContent-Disposition: form-data; name=\"image\"; filename=\"a.png\"" +
          "\r\nContent-Type: image/png\r\n\r\n" + png + "\r\n--" + boundary + "--\r\n";
  const Reply points =
      client.sendRaw("POST", "/v1/warp", body, "multipart/form-data; boundary=" + boundary);
  CHECK(points.status == 413);
  CHECK(points.errorField() == "/rest");
  // 2,048² pixels at cell 1 with 200 points: 840M node × point weights.
  ImageRgba8 large{2048, 2048, std::vector<std::uint8_t>(2048 * 2048 * 4, 255)};
  std::string rest = "[";
  for (int i = 0; i < 200; ++i)
    rest += (i ? ",[" : "[") + std::to_string(10 * (i % 20) + 5) + "," +
            std::to_string(10 * (i / 20) + 5) + "]";
  rest += "]";
  const auto start = std::chrono::steady_clock::now();
  const Reply work =
      client.sendRaw("POST", warpPath(rest, rest, "&cell_size=1"), pngOf(large), "image/png");
  CHECK(work.status == 413);
  CHECK(work.errorField() == "/cell_size");
  CHECK(std::chrono::steady_clock::now() - start < std::chrono::seconds(10));
  // The same warp on a coarser grid is done.
  CHECK(client.sendRaw("POST", warpPath(rest, rest, "&cell_size=8"), pngOf(large), "image/png").status ==
        200);
}

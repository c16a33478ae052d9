// Cut-outs over real HTTP: shapes made from uploaded pictures, rendering them
// to PNG, and every kind of bad picture.
#include <catch2/catch.hpp>
#include <cmath>
#include <filesystem>

#include "core/image/image.h"
#include "core/mesh/mesh.h"
#include "http_test_support.h"
#include "server/session_file.h"
#include "tests/data_files.h"

using namespace deform;
using namespace deform::test;

namespace {

/// The rest render of a cut-out in its own frame must reproduce the picture
/// at least this well over its opaque region.
constexpr double kMinPsnrDb = 35;

/// The puffin of data/ (fails the test case when it is missing).
std::string puffinPng() { return dataFile("puffin.png"); }

ImageRgba8 decoded(const std::string& png) { return decodeImage(png); }

/// A body of the given parts, as a browser's form would send it.
struct Part {
  std::string name, content, filename = {}, contentType = {};
};
const std::string kBoundary = "deform-test-boundary-7f3a";
std::string multipart(const std::vector<Part>& parts) {
  std::string body;
  for (const Part& part : parts) {
    body += "--" + kBoundary + "\r\nContent-Disposition: form-data; name=\"" + part.name + "\"";
    if (!part.filename.empty()) body += "; filename=\"" + part.filename + "\"";
    body += "\r\n";
    if (!part.contentType.empty()) body += "Content-Type: " + part.contentType + "\r\n";
    body += "\r\n" + part.content + "\r\n";
  }
  return body + "--" + kBoundary + "--\r\n";
}

/// PNG bytes of a whole RGBA picture, hand-assembled so that sizes the
/// encoder refuses (0×0) can be made too.
std::string pngOf(int width, int height, std::uint8_t alpha) {
  ImageRgba8 image{width, height, std::vector<std::uint8_t>(std::size_t(width) * height * 4, 200)};
  for (std::size_t k = 3; k < image.pixels.size(); k += 4) image.pixels[k] = alpha;
  const std::vector<std::uint8_t> png = encodePng(image);
  return std::string(png.begin(), png.end());
}

/// A PNG whose header says 0×0 (with a valid checksum), then nothing.
std::string zeroSizePng() {
  // Signature, IHDR of 13 bytes (0×0, 8-bit RGBA) with its CRC, IEND.
  const unsigned char bytes[] = {0x89, 'P', 'N', 'G', 0x0d, 0x0a, 0x1a, 0x0a, 0,    0, 0, 13,
                                 'I',  'H', 'D', 'R', 0,    0,    0,    0,    0,    0, 0, 0,
                                 8,    6,   0,   0,   0,    0x3b, 0x8b, 0x7c, 0x12, 0, 0, 0,
                                 0,    'I', 'E', 'N', 'D',  0xae, 0x42, 0x60, 0x82};
  return std::string(reinterpret_cast<const char*>(bytes), sizeof bytes);
}

/// Peak signal-to-noise ratio of b against a over the pixels where a is
/// opaque (alpha 255), in dB over the colour channels.
double opaquePsnr(const ImageRgba8& a, const ImageRgba8& b) {
  REQUIRE(a.width == b.width);
  REQUIRE(a.height == b.height);
  double sum = 0;
  std::size_t count = 0;
  for (std::size_t p = 0; p < a.pixels.size(); p += 4) {
    if (a.pixels[p + 3] != 255) continue;
    for (int c = 0; c < 3; ++c) {
      const double d = double(a.pixels[p + c]) - double(b.pixels[p + c]);
      sum += d * d;
    }
    count += 3;
  }
  REQUIRE(count > 0);
  const double mse = sum / count;
  return mse == 0 ? INFINITY : 10 * std::log10(255.0 * 255.0 / mse);
}

std::size_t filesIn(const std::filesystem::path& dir) {
  std::size_t n = 0;
  for (const auto& entry : std::filesystem::recursive_directory_iterator(dir))
    n += entry.is_regular_file();
  return n;
}

/// The signed area of the triangles of a shape as the server holds it.
double meshArea(const Json& shape) {
  Mesh2 mesh;
  mesh.vertices = matrixOf(shape.at("mesh").at("vertices"));
  const Json& triangles = shape.at("mesh").at("triangles");
  mesh.triangles.resize(static_cast<Eigen::Index>(triangles.size()), 3);
  for (std::size_t t = 0; t < triangles.size(); ++t)
    for (int k = 0; k < 3; ++k)
      mesh.triangles(static_cast<Eigen::Index>(t), k) = triangles[t][k].get<int>();
  double area = 0;
  for (int t = 0; t < mesh.triangleCount(); ++t) area += signedArea(mesh, t);
  return area;
}

}  // namespace

TEST_CASE("An uploaded PNG becomes a textured shape in image pixels", "[cutout]") {
  const std::string png = puffinPng();
  const ImageRgba8 picture = decoded(png);
  TestServer server;
  ApiClient client(server.port());

  const Reply created = client.sendRaw("POST", "/v1/shapes?name=puffin&expand=0", png, "image/png");
  REQUIRE(created.status == 201);
  const Json body = created.json();
  CHECK(body.at("name") == "puffin");
  CHECK(body.at("image").at("width") == picture.width);
  CHECK(body.at("image").at("height") == picture.height);
  CHECK(body.at("cutout").at("expand") == 0.0);
  CHECK(body.at("cutout").at("max_area") == 64.0);
  CHECK(body.at("components").get<int>() >= 1);
  CHECK(created.header("Location") == "/v1/shapes/" + body.at("id").get<std::string>());

  const Reply shape = client.get(shapePath(body.at("id")));
  REQUIRE(shape.status == 200);
  CHECK(shape.json().at("image").at("width") == picture.width);
  // Rest positions are image pixels, and the mesh covers the opaque region.
  const Eigen::MatrixX2d rest = matrixOf(shape.json().at("mesh").at("vertices"));
  CHECK(rest.col(0).minCoeff() >= 0);
  CHECK(rest.col(1).minCoeff() >= 0);
  CHECK(rest.col(0).maxCoeff() <= picture.width);
  CHECK(rest.col(1).maxCoeff() <= picture.height);
  std::size_t opaque = 0;
  for (std::size_t p = 3; p < picture.pixels.size(); p += 4) opaque += picture.pixels[p] >= 128;
  const double area = meshArea(shape.json());
  INFO("mesh area " << area << " px², " << opaque << " pixels with alpha ≥ ½");
  CHECK(std::abs(area - double(opaque)) <= 0.02 * double(opaque));
}

TEST_CASE("A multipart upload takes the mesher's parameters from its fields", "[cutout]") {
  const std::string png = puffinPng();
  TestServer server;
  ApiClient client(server.port());
  const auto upload = [&](const std::string& density) {
    const Reply reply = client.sendRaw("POST", "/v1/shapes",
                                       multipart({{"image", png, "puffin.png", "image/png"},
                                                  {"density", density},
                                                  {"name", "puffin " + density}}),
                                       "multipart/form-data; boundary=" + kBoundary);
    REQUIRE(reply.status == 201);
    return reply.json();
  };
  const Json coarse = upload("coarse"), fine = upload("fine");
  CHECK(coarse.at("name") == "puffin coarse");
  CHECK(coarse.at("cutout").at("max_area") == 256.0);
  CHECK(fine.at("cutout").at("max_area") == 16.0);
  CHECK(fine.at("triangle_count").get<int>() > 3 * coarse.at("triangle_count").get<int>());

  const Reply noPicture = client.sendRaw("POST", "/v1/shapes", multipart({{"density", "fine"}}),
                                         "multipart/form-data; boundary=" + kBoundary);
  CHECK(noPicture.status == 400);
  CHECK(noPicture.errorField() == "/image");
  const Reply badDensity = client.sendRaw("POST", "/v1/shapes?density=extreme", png, "image/png");
  CHECK(badDensity.status == 400);
  CHECK(badDensity.errorField() == "/density");
  const Reply badArea = client.sendRaw("POST", "/v1/shapes?max_area=-3", png, "image/png");
  CHECK(badArea.status == 400);
  CHECK(badArea.errorField() == "/max_area");
}

TEST_CASE("The rest pose rendered in the source frame reproduces the picture", "[cutout]") {
  const std::string png = puffinPng();
  const ImageRgba8 picture = decoded(png);
  TestServer server;
  ApiClient client(server.port());
  const std::string id = client.sendRaw("POST", "/v1/shapes", png, "image/png").json().at("id");

  const Reply rendered = client.get(shapePath(id, "/render.png?viewport=source"));
  REQUIRE(rendered.status == 200);
  CHECK(rendered.header("Content-Type") == "image/png");
  const ImageRgba8 image = decoded(rendered.body);
  REQUIRE(image.width == picture.width);
  REQUIRE(image.height == picture.height);
  const double psnr = opaquePsnr(picture, image);
  INFO("PSNR over the opaque region: " << psnr << " dB");
  CHECK(psnr >= kMinPsnrDb);

  // The picture itself, for clients that texture the mesh on their side.
  const Reply source = client.get(shapePath(id, "/image"));
  REQUIRE(source.status == 200);
  CHECK(source.header("Content-Type") == "image/png");
  CHECK(decoded(source.body).pixels == picture.pixels);

  // POST with the same members answers the same picture, every time.
  const Reply posted = client.post(shapePath(id, "/render"), {{"viewport", "source"}});
  REQUIRE(posted.status == 200);
  CHECK(posted.body == rendered.body);
  CHECK(client.get(shapePath(id, "/render.png?viewport=source")).body == rendered.body);
}

TEST_CASE("A render follows the drag and shows the overlays asked for", "[cutout]") {
  const std::string png = puffinPng();
  TestServer server;
  ApiClient client(server.port());
  const std::string id = client.sendRaw("POST", "/v1/shapes", png, "image/png").json().at("id");
  const Json pins = {{"pins", {{{"point", {60, 60}}}, {{"point", {100, 150}}}}}};
  REQUIRE(client.put(shapePath(id, "/pins"), pins).status == 200);
  const Json box = {{"viewport", {{"box", {-50, -50, 250, 250}}}}, {"width", 300}};
  const Reply rest = client.post(shapePath(id, "/render"), box);
  REQUIRE(rest.status == 200);

  // Turn every pin 30° about the picture's centre: the render turns with them.
  const Json shape = client.get(shapePath(id)).json();
  Eigen::MatrixX2d pinRest(2, 2);
  for (int p = 0; p < 2; ++p)
    for (int k = 0; k < 2; ++k) pinRest(p, k) = shape.at("pins")[p].at("rest")[k].get<double>();
  const Eigen::MatrixX2d turned =
      rigidMotion(pinRest, M_PI / 6, Eigen::Vector2d(91, 108.5), Eigen::Vector2d::Zero());
  REQUIRE(client.post(shapePath(id, "/deform"), deformBody(turned, 50)).status == 200);
  const Reply moved = client.post(shapePath(id, "/render"), box);
  REQUIRE(moved.status == 200);
  CHECK(moved.body != rest.body);
  // Rendering the rest pose explicitly gives the rest picture back.
  Json restPose = box;
  restPose["vertices"] = shape.at("mesh").at("vertices");
  CHECK(client.post(shapePath(id, "/render"), restPose).body == rest.body);

  Json overlays = box;
  overlays["wireframe"] = true;
  overlays["pins"] = true;
  overlays["background"] = "#ffffffff";
  const Reply decorated = client.post(shapePath(id, "/render"), overlays);
  REQUIRE(decorated.status == 200);
  const ImageRgba8 plain = decoded(moved.body), marked = decoded(decorated.body);
  CHECK(marked.pixels != plain.pixels);
  CHECK(marked.pixels[3] == 255);  // the corner is background, now opaque white
  CHECK(plain.pixels[3] == 0);

  // Depth per pin is accepted and gives a stable picture.
  Json depth = box;
  depth["pin_depth"] = {1, 0};
  const Reply ordered = client.post(shapePath(id, "/render"), depth);
  REQUIRE(ordered.status == 200);
  CHECK(client.post(shapePath(id, "/render"), depth).body == ordered.body);

  SECTION("a heat map needs handles, then tints the shape") {
    Json heat = box;
    heat["heatmap"] = 0;
    const Reply early = client.post(shapePath(id, "/render"), heat);
    CHECK(early.status == 409);
    CHECK(early.errorCode() == "handles_not_set");
    const Json handles = {
        {"handles",
         {{{"type", "point"}, {"point", {60, 60}}}, {{"type", "point"}, {"point", {100, 150}}}}}};
    REQUIRE(client.put(shapePath(id, "/handles"), handles).status == 200);
    const Reply tinted = client.post(shapePath(id, "/render"), heat);
    REQUIRE(tinted.status == 200);
    CHECK(decoded(tinted.body).pixels != plain.pixels);
    heat["heatmap"] = 2;
    const Reply missing = client.post(shapePath(id, "/render"), heat);
    CHECK(missing.status == 422);
    CHECK(missing.errorField() == "/heatmap");
    heat["heatmap"] = 1;
    heat["handles"] = true;
    CHECK(client.post(shapePath(id, "/render"), heat).status == 200);
  }
}

TEST_CASE("A shape made from a mesh renders flat-shaded", "[cutout]") {
  TestServer server;
  ApiClient client(server.port());
  const std::string id = createShape(client, bar());
  const Reply flat = client.get(shapePath(id, "/render.png?width=200&background=[255,255,255]"));
  REQUIRE(flat.status == 200);
  const ImageRgba8 image = decoded(flat.body);
  CHECK(image.width == 200);
  // The bar is 4 × 1: the fitted picture keeps its aspect ratio.
  CHECK(std::abs(image.height - 200.0 * (1 + 0.06 * 4) / (4 + 0.06 * 4)) <= 2);
  const std::uint8_t* centre = &image.pixels[4 * (std::size_t(image.height / 2) * 200 + 100)];
  CHECK((centre[0] == 118 && centre[1] == 146 && centre[2] == 186));
  const Reply source = client.get(shapePath(id, "/render.png?viewport=source"));
  CHECK(source.status == 422);
  CHECK(source.errorField() == "/viewport");
  CHECK(client.get(shapePath(id, "/image")).status == 404);
  // The POST's body is optional: none is every default, as {} is.
  const Reply defaults = client.post(shapePath(id, "/render"), Json::object());
  REQUIRE(defaults.status == 200);
  for (const char* type : {"", "application/json"}) {
    INFO("Content-Type \"" << type << "\"");
    const Reply bare = client.sendRaw("POST", shapePath(id, "/render"), "", type);
    REQUIRE(bare.status == 200);
    CHECK(bare.header("Content-Type") == "image/png");
    CHECK(bare.body == defaults.body);
  }
}

TEST_CASE("Bad render requests are refused naming the member", "[cutout]") {
  TestServer server;
  ApiClient client(server.port());
  const std::string id = createShape(client, bar());
  setPins(client, id, barEndPins());
  const auto expect = [&](const std::string& query, int status, const std::string& field) {
    const Reply reply = client.get(shapePath(id, "/render.png" + query));
    INFO(query << ": " << reply.body);
    CHECK(reply.status == status);
    CHECK(reply.errorField() == field);
  };
  expect("?width=-1", 400, "/width");
  expect("?width=9000", 400, "/width");
  expect("?height=1.5", 400, "/height");
  expect("?viewport=sideways", 400, "/viewport");
  expect("?box=[0,0,0,1]", 400, "/box");
  expect("?box=[0,0,1]", 400, "/box");
  expect("?background=purple", 400, "/background");
  expect("?background=[1,2,300]", 400, "/background/2");
  expect("?wireframe=maybe", 400, "/wireframe");
  expect("?heatmap=-1", 400, "/heatmap");
  expect("?pin_depth=[1,2,3]", 422, "/pin_depth");
  expect("?triangle_depth=[1]", 422, "/triangle_depth");
  expect("?triangle_depth=[1]&pin_depth=[1]", 400, "/pin_depth");
  const Reply shortPose = client.sendRaw("POST", shapePath(id, "/render"),
                                         R"({"vertices": [[0, 0]]})", "application/json");
  CHECK(shortPose.status == 422);
  CHECK(shortPose.errorField() == "/vertices");
  const Reply notJson = client.sendRaw("POST", shapePath(id, "/render"), "{", "application/json");
  CHECK(notJson.status == 400);
  CHECK(client.get(shapePath("0123456789abcdef0123456789abcdef", "/render.png")).status == 404);
}

TEST_CASE("Bad pictures get a clear 4xx and leave nothing behind", "[cutout]") {
  TempDir data;
  TestServerOptions options;
  options.dataDir = data.path();
  options.maxImagePixels = 100 * 100;
  TestServer server(options);
  ApiClient client(server.port());
  const std::size_t filesBefore = filesIn(data.path());
  const std::string opaque = pngOf(32, 32, 255);

  struct Case {
    const char* what;
    std::string body;
    std::string contentType;
    int status;
    std::string code;
  };
  const std::string good = pngOf(64, 64, 255);
  const std::vector<Case> cases = {
      {"a truncated PNG", good.substr(0, good.size() / 2), "image/png", 422, "invalid_image"},
      {"a body that is not an image", "just some text, not a picture", "image/png", 422,
       "invalid_image"},
      {"an image with no opaque pixel", pngOf(32, 32, 0), "image/png", 422, "invalid_image"},
      {"a 0×0 image", zeroSizePng(), "image/png", 422, "invalid_image"},
      {"an image over the pixel limit", pngOf(101, 100, 255), "image/png", 413,
       "payload_too_large"},
      {"an empty body", "", "image/png", 422, "invalid_image"},
  };
  for (const Case& c : cases) {
    INFO(c.what);
    const Reply reply = client.sendRaw("POST", "/v1/shapes", c.body, c.contentType);
    CHECK(reply.status == c.status);
    CHECK(reply.errorCode() == c.code);
    CHECK(reply.errorField() == "/image");
    CHECK(!reply.json().at("error").at("message").get<std::string>().empty());
    CHECK(reply.json().at("error").at("message").get<std::string>().find('\n') ==
          std::string::npos);
  }
  CHECK(client.get("/v1/shapes").json().at("shapes").empty());
  CHECK(filesIn(data.path()) == filesBefore);

  // An opaque picture with no transparency is cut by its border colour: a
  // uniform one has nothing that differs from its border.
  const Reply uniform = client.sendRaw("POST", "/v1/shapes", opaque, "image/png");
  CHECK(uniform.status == 422);
  CHECK(uniform.errorCode() == "invalid_image");
  // The server is still there, and takes a good picture.
  std::string withSquare;
  {
    ImageRgba8 image{48, 48, std::vector<std::uint8_t>(48 * 48 * 4, 0)};
    for (int y = 12; y < 36; ++y)
      for (int x = 12; x < 36; ++x) image.pixels[4 * (y * 48 + x) + 3] = 255;
    const std::vector<std::uint8_t> bytes = encodePng(image);
    withSquare.assign(bytes.begin(), bytes.end());
  }
  CHECK(client.sendRaw("POST", "/v1/shapes", withSquare, "image/png").status == 201);
}

TEST_CASE("A cut-out keeps its picture through a restart and loses it on delete", "[cutout]") {
  const std::string png = puffinPng();
  TempDir data;
  TestServerOptions options;
  options.dataDir = data.path();
  std::string id, before;
  {
    TestServer server(options);
    ApiClient client(server.port());
    id = client.sendRaw("POST", "/v1/shapes", png, "image/png").json().at("id");
    before = client.get(shapePath(id, "/render.png?viewport=source")).body;
    const std::filesystem::path directory = data.path() / "shapes" / id;
    const Json manifest = Json::parse(server::readFile(directory / "session.json"));
    REQUIRE(std::filesystem::exists(directory / manifest.at("image").get<std::string>()));
  }
  TestServer server(options);
  ApiClient client(server.port());
  const Reply after = client.get(shapePath(id, "/render.png?viewport=source"));
  REQUIRE(after.status == 200);
  CHECK(after.body == before);
  CHECK(client.get(shapePath(id)).json().at("image").at("width") == decoded(png).width);
  REQUIRE(client.del(shapePath(id)).status == 204);
  CHECK(!std::filesystem::exists(data.path() / "shapes" / id));
}

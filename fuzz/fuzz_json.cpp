// libFuzzer target for the wire format's request parsers (proto/).
//
// The first byte picks the parser (its value minus '0', modulo the count, so
// the seeds start with a digit); the rest is the request:
//   '0' POST /v1/shapes body (mesh, obj or off), then mesh validation
//   '1' PUT .../pins body          '2' POST .../deform body
//   '3' PUT .../handles body       '4' POST .../render body
//   '5' POST .../interpolate body  '6' POST .../poses body
//   '7' query parameters, one "key=value" per line: a cut-out upload, a
//       render, a warp and a heat map read from them
//   '8' a binary deform: query lines, an empty line, then the vertex block
//       (also read as float32 and as a weight matrix)
//   '9' parseJson and dumpJson alone
// Bad input must come out as ApiError (with an error status) or InvalidInput;
// any other exception, a crash or a sanitizer report is a bug.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>
#include <string_view>

#include "core/base/errors.h"
#include "core/mesh/mesh.h"
#include "proto/binary.h"
#include "proto/codec.h"
#include "proto/errors.h"
#include "proto/image_codec.h"
#include "proto/json_text.h"
#include "proto/pose_codec.h"
#include "proto/skinning_codec.h"
#include "server/methods.h"

namespace {

using namespace deform;
using namespace deform::proto;
using deform::server::deformMethodSyntax;

/// Runs a parser: its result is dropped, the errors it may throw on bad
/// input are checked and serialized as the server would answer them.
template <class F>
void expectParsedOrRejected(F&& parse) {
  try {
    parse();
  } catch (const ApiError& e) {
    if (e.status != 400 && e.status != 413 && e.status != 415 && e.status != 422) std::abort();
    const ErrorReply reply = describeError(std::current_exception());
    if (reply.status != e.status) std::abort();
    (void)dumpJson(reply.body);
  } catch (const InvalidInput& e) {
    (void)dumpJson(describeError(std::current_exception()).body);
  }
}

QueryParams queryLines(std::string_view text) {
  QueryParams query;
  while (!text.empty()) {
    const std::size_t end = text.find('\n');
    const std::string_view line = text.substr(0, end);
    const std::size_t equals = line.find('=');
    query.emplace(std::string(line.substr(0, equals)), equals == std::string_view::npos
                                                           ? std::string()
                                                           : std::string(line.substr(equals + 1)));
    if (end == std::string_view::npos) break;
    text.remove_prefix(end + 1);
  }
  return query;
}

void createShape(std::string_view text) {
  expectParsedOrRejected([&] {
    CreateShapeRequest request = parseCreateShapeRequest(parseJson(text));
    try {
      validateMesh(request.mesh);
    } catch (const InvalidInput& e) {
      throw meshError(e, request.source);
    }
  });
}

void queryParameters(std::string_view text) {
  const QueryParams query = queryLines(text);
  expectParsedOrRejected([&] {
    parseCutoutParameters(parametersObject(query, {"name", "density"}));
  });
  expectParsedOrRejected([&] {
    parseRenderRequest(parametersObject(query, {"background", "viewport"}));
  });
  expectParsedOrRejected([&] {
    parseWarpParameters(parametersObject(query, {"variant", "background"}));
  });
  const auto param = [&](const char* key) -> std::optional<std::string> {
    const auto it = query.find(key);
    return it == query.end() ? std::nullopt : std::optional<std::string>(it->second);
  };
  expectParsedOrRejected(
      [&] { parseHeatmapOptions(param("width"), param("wireframe"), param("y_up")); });
  expectParsedOrRejected([&] { parseDtype(param("dtype")); });
}

void binaryDeform(std::string_view text) {
  const std::size_t split = text.find("\n\n");
  const std::string_view head = text.substr(0, split);
  const std::string_view body =
      split == std::string_view::npos ? std::string_view() : text.substr(split + 2);
  const QueryParams query = queryLines(head);
  expectParsedOrRejected([&] { parseBinaryDeformRequest(body, query, deformMethodSyntax()); });
  expectParsedOrRejected([&] { decodeVertices(body, Dtype::Float32, "/targets"); });
  const Eigen::Index columns = 1 + static_cast<Eigen::Index>(head.size() % 7);
  expectParsedOrRejected([&] { decodeMatrix(body, columns, Dtype::Float64, "/weights"); });
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const unsigned mode = static_cast<std::uint8_t>(data[0] - '0') % 10;
  const std::string_view text(reinterpret_cast<const char*>(data) + 1, size - 1);
  switch (mode) {
    case 0:
      createShape(text);
      break;
    case 1:
      expectParsedOrRejected([&] { parsePinsRequest(parseJson(text)); });
      break;
    case 2:
      expectParsedOrRejected([&] { parseDeformRequest(parseJson(text), deformMethodSyntax()); });
      break;
    case 3:
      expectParsedOrRejected([&] { parseHandlesRequest(parseJson(text)); });
      break;
    case 4:
      expectParsedOrRejected([&] { parseRenderRequest(parseJson(text)); });
      break;
    case 5:
      expectParsedOrRejected(
          [&] { parseInterpolateRequest(parseJson(text), InterpolationLimits{}); });
      break;
    case 6:
      expectParsedOrRejected([&] { parseStorePoseRequest(parseJson(text)); });
      break;
    case 7:
      queryParameters(text);
      break;
    case 8:
      binaryDeform(text);
      break;
    default:
      expectParsedOrRejected([&] { (void)dumpJson(parseJson(text)); });
      break;
  }
  return 0;
}

#include "proto/binary_reply.h"

#include <catch2/catch.hpp>
#include <string>

using namespace deform;
using namespace deform::proto;

namespace {

/// The value of a header, or "<absent>".
std::string valueOf(const ReplyHeaders& headers, const std::string& name) {
  for (const auto& [key, value] : headers)
    if (key == name) return value;
  return "<absent>";
}

/// The names of the headers, in order.
std::vector<std::string> namesOf(const ReplyHeaders& headers) {
  std::vector<std::string> names;
  for (const auto& header : headers) names.push_back(header.first);
  return names;
}

Eigen::MatrixX2d threeVertices() {
  Eigen::MatrixX2d vertices(3, 2);
  vertices << 0, 0, 1, 0.5, 2, 1;
  return vertices;
}

}  // namespace

TEST_CASE("the expose list names Location and the headers a page reads, once each",
          "[binary_reply]") {
  CHECK(exposedReplyHeaders() ==
        "Location, X-Vertex-Count, X-Dtype, X-Iterations, X-Energy, X-Converged, X-Relative-Change, "
        "X-Timing-Ms, "
        "X-Solve-Ms, X-Precompute-Ms, X-Frame-Count, X-T, X-Render-Ms, X-Warp-Ms");
  CHECK(std::string(replyHeaderName(ReplyHeader::Dtype)) == "X-Dtype");
  CHECK(std::string(replyHeaderName(ReplyHeader::ImageHeight)) == "X-Image-Height");
}

TEST_CASE("an ARAP reply carries the block and its solve's headers", "[binary_reply]") {
  ArapResult result;
  result.vertices = threeVertices();
  result.iterations = 7;
  result.converged = true;
  result.initialEnergy = 2.5;
  result.energy = {1.5, 0.25};
  result.relativeChange = 0.125;
  result.timing.total = 3;
  const BinaryReply reply = arapVerticesReply(result, Dtype::Float32, 12.5);
  CHECK(reply.body == encodeVertices(result.vertices, Dtype::Float32));
  CHECK(reply.body.size() == 3 * 2 * 4);
  CHECK(namesOf(reply.headers) ==
        std::vector<std::string>{"X-Vertex-Count", "X-Dtype", "X-Iterations", "X-Energy",
                                 "X-Converged", "X-Relative-Change", "X-Timing-Ms",
                                 "X-Solve-Ms"});
  CHECK(valueOf(reply.headers, "X-Vertex-Count") == "3");
  CHECK(valueOf(reply.headers, "X-Dtype") == "float32");
  CHECK(valueOf(reply.headers, "X-Iterations") == "7");
  CHECK(valueOf(reply.headers, "X-Energy") == "0.25");
  CHECK(valueOf(reply.headers, "X-Converged") == "true");
  CHECK(valueOf(reply.headers, "X-Relative-Change") == "0.125");
  CHECK(valueOf(reply.headers, "X-Timing-Ms") == "12.5");
  // 17 significant digits: the double reads back exactly.
  CHECK(std::stod(valueOf(arapVerticesReply(result, Dtype::Float64, 0.1).headers, "X-Timing-Ms")) ==
        0.1);
}

TEST_CASE("a weights reply gives the matrix's rows and columns", "[binary_reply]") {
  const Eigen::MatrixXd weights = Eigen::MatrixXd::Constant(4, 3, 1.0 / 3);
  const BinaryReply reply = weightsReply(weights, Dtype::Float64);
  CHECK(reply.body.size() == 4 * 3 * 8);
  CHECK(namesOf(reply.headers) ==
        std::vector<std::string>{"X-Vertex-Count", "X-Handle-Count", "X-Dtype"});
  CHECK(valueOf(reply.headers, "X-Vertex-Count") == "4");
  CHECK(valueOf(reply.headers, "X-Handle-Count") == "3");
}

TEST_CASE("a frames reply lays the blocks end to end and lists their times", "[binary_reply]") {
  const std::vector<Eigen::MatrixX2d> frames = {threeVertices(), 2 * threeVertices()};
  int calls = 0;
  const BinaryReply reply = framesReply(frames, {0, 0.5}, 3, Dtype::Float64, [&] {
    ++calls;
    return 4.0;
  });
  CHECK(calls == 1);
  CHECK(reply.body ==
        encodeVertices(frames[0], Dtype::Float64) + encodeVertices(frames[1], Dtype::Float64));
  CHECK(namesOf(reply.headers) == std::vector<std::string>{"X-Frame-Count", "X-Vertex-Count",
                                                           "X-Dtype", "X-T", "X-Timing-Ms"});
  CHECK(valueOf(reply.headers, "X-Frame-Count") == "2");
  CHECK(valueOf(reply.headers, "X-T") == "0,0.5");
  CHECK(valueOf(reply.headers, "X-Timing-Ms") == "4");
}

TEST_CASE("picture replies' headers come in a fixed order", "[binary_reply]") {
  CHECK(namesOf(renderHeaders(1, 2, 640, 480)) ==
        std::vector<std::string>{"X-Render-Ms", "X-Timing-Ms", "X-Image-Width", "X-Image-Height"});
  CHECK(valueOf(renderHeaders(1, 2, 640, 480), "X-Image-Width") == "640");
  CHECK(namesOf(warpHeaders(1, 2)) == std::vector<std::string>{"X-Warp-Ms", "X-Timing-Ms"});
  CHECK(valueOf(framePicturesHeaders(5, 2), "X-Frame-Count") == "5");
}

#include "proto/binary_reply.h"

#include <cmath>
#include <cstdio>

#include "proto/codec.h"

namespace deform::proto {

namespace {

struct HeaderEntry {
  ReplyHeader header;
  const char* name;
  /// Listed in Access-Control-Expose-Headers.
  bool exposed;
};

/// Every reply header once; the expose list follows this order.
constexpr HeaderEntry kHeaders[] = {
    {ReplyHeader::VertexCount, "X-Vertex-Count", true},
    {ReplyHeader::Dtype, "X-Dtype", true},
    {ReplyHeader::Iterations, "X-Iterations", true},
    {ReplyHeader::Energy, "X-Energy", true},
    {ReplyHeader::Converged, "X-Converged", true},
    {ReplyHeader::RelativeChange, "X-Relative-Change", true},
    {ReplyHeader::TimingMs, "X-Timing-Ms", true},
    {ReplyHeader::SolveMs, "X-Solve-Ms", true},
    {ReplyHeader::PrecomputeMs, "X-Precompute-Ms", true},
    {ReplyHeader::FrameCount, "X-Frame-Count", true},
    {ReplyHeader::T, "X-T", true},
    {ReplyHeader::RenderMs, "X-Render-Ms", true},
    {ReplyHeader::WarpMs, "X-Warp-Ms", true},
    // Not exposed: the weight matrix's and the render's sizes.
    {ReplyHeader::HandleCount, "X-Handle-Count", false},
    {ReplyHeader::ImageWidth, "X-Image-Width", false},
    {ReplyHeader::ImageHeight, "X-Image-Height", false},
};

std::string number(double value) {
  char text[32];
  std::snprintf(text, sizeof text, "%.17g", value);
  return text;
}

/// Headers in the order given, named from the table.
class HeaderList {
 public:
  HeaderList& add(ReplyHeader header, std::string value) {
    headers_.emplace_back(replyHeaderName(header), std::move(value));
    return *this;
  }
  HeaderList& add(ReplyHeader header, double value) { return add(header, number(value)); }
  HeaderList& count(ReplyHeader header, long long value) {
    return add(header, std::to_string(value));
  }
  ReplyHeaders take() { return std::move(headers_); }

 private:
  ReplyHeaders headers_;
};

/// A vertex block's headers: its rows and dtype, to which the caller adds.
HeaderList blockHeaders(Eigen::Index rows, Dtype dtype) {
  HeaderList headers;
  headers.count(ReplyHeader::VertexCount, rows).add(ReplyHeader::Dtype, dtypeName(dtype));
  return headers;
}

}  // namespace

const char* replyHeaderName(ReplyHeader header) {
  for (const HeaderEntry& entry : kHeaders)
    if (entry.header == header) return entry.name;
  return "";
}

const std::string& exposedReplyHeaders() {
  static const std::string list = [] {
    std::string names = "Location";
    for (const HeaderEntry& entry : kHeaders)
      if (entry.exposed) names += std::string(", ") + entry.name;
    return names;
  }();
  return list;
}

BinaryReply arapVerticesReply(const ArapResult& result, Dtype dtype, double totalMs) {
  HeaderList headers = blockHeaders(result.vertices.rows(), dtype);
  headers.count(ReplyHeader::Iterations, result.iterations)
      .add(ReplyHeader::Energy, finalEnergy(result))
      .add(ReplyHeader::Converged, result.converged ? "true" : "false");
  // Unknown when no iteration ran on a pose that was not already converged.
  if (std::isfinite(result.relativeChange))
    headers.add(ReplyHeader::RelativeChange, result.relativeChange);
  headers.add(ReplyHeader::TimingMs, totalMs).add(ReplyHeader::SolveMs, result.timing.total);
  return {encodeVertices(result.vertices, dtype), headers.take()};
}

BinaryReply pinMethodVerticesReply(const Eigen::MatrixX2d& vertices, Dtype dtype, double totalMs,
                                   double solveMs, double precomputeMs) {
  return {encodeVertices(vertices, dtype), blockHeaders(vertices.rows(), dtype)
                                               .add(ReplyHeader::TimingMs, totalMs)
                                               .add(ReplyHeader::SolveMs, solveMs)
                                               .add(ReplyHeader::PrecomputeMs, precomputeMs)
                                               .take()};
}

BinaryReply blendVerticesReply(const Eigen::MatrixX2d& vertices, Dtype dtype, double totalMs,
                               double blendMs) {
  return {encodeVertices(vertices, dtype), blockHeaders(vertices.rows(), dtype)
                                               .add(ReplyHeader::TimingMs, totalMs)
                                               .add(ReplyHeader::SolveMs, blendMs)
                                               .take()};
}

BinaryReply weightsReply(const Eigen::MatrixXd& weights, Dtype dtype) {
  return {encodeMatrix(weights, dtype), HeaderList()
                                            .count(ReplyHeader::VertexCount, weights.rows())
                                            .count(ReplyHeader::HandleCount, weights.cols())
                                            .add(ReplyHeader::Dtype, dtypeName(dtype))
                                            .take()};
}

BinaryReply framesReply(const std::vector<Eigen::MatrixX2d>& frames, const std::vector<double>& t,
                        Eigen::Index vertexCount, Dtype dtype,
                        const std::function<double()>& elapsedMs) {
  std::string body, times;
  for (std::size_t f = 0; f < frames.size(); ++f) {
    body += encodeVertices(frames[f], dtype);
    times += (f ? "," : "") + number(t[f]);
  }
  return {std::move(body),
          HeaderList()
              .count(ReplyHeader::FrameCount, static_cast<long long>(frames.size()))
              .count(ReplyHeader::VertexCount, vertexCount)
              .add(ReplyHeader::Dtype, dtypeName(dtype))
              .add(ReplyHeader::T, std::move(times))
              .add(ReplyHeader::TimingMs, elapsedMs())
              .take()};
}

ReplyHeaders framePicturesHeaders(std::size_t frameCount, double totalMs) {
  return HeaderList()
      .count(ReplyHeader::FrameCount, static_cast<long long>(frameCount))
      .add(ReplyHeader::TimingMs, totalMs)
      .take();
}

ReplyHeaders warpHeaders(double warpMs, double totalMs) {
  return HeaderList().add(ReplyHeader::WarpMs, warpMs).add(ReplyHeader::TimingMs, totalMs).take();
}

ReplyHeaders renderHeaders(double renderMs, double totalMs, int width, int height) {
  return HeaderList()
      .add(ReplyHeader::RenderMs, renderMs)
      .add(ReplyHeader::TimingMs, totalMs)
      .count(ReplyHeader::ImageWidth, width)
      .count(ReplyHeader::ImageHeight, height)
      .take();
}

}  // namespace deform::proto

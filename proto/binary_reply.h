#pragma once
/// The headers that describe binary and picture replies (X-Vertex-Count,
/// X-Dtype, X-Timing-Ms, ...), named once, and the binary replies built with
/// them: a vertex block, weight matrix or frame sequence (proto/binary.h) and
/// its headers from one function each.
///
/// Numbers in headers are printed with 17 significant digits ("%.17g"), so
/// that a client reads back the double that was sent; times are milliseconds.

#include <Eigen/Core>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "core/methods/arap.h"
#include "proto/binary.h"

namespace deform::proto {

/// Every header a binary or picture reply may carry.
enum class ReplyHeader {
  VertexCount,   ///< X-Vertex-Count: rows of the vertex block (per frame)
  Dtype,         ///< X-Dtype: "float64" or "float32"
  Iterations,    ///< X-Iterations: ARAP iterations run
  Energy,        ///< X-Energy: ARAP energy of the answer
  Converged,     ///< X-Converged: "true" or "false"
  RelativeChange,  ///< X-Relative-Change: the last iteration's relative energy decrease
  TimingMs,      ///< X-Timing-Ms: the whole request
  SolveMs,       ///< X-Solve-Ms: the solve (or blend) alone
  PrecomputeMs,  ///< X-Precompute-Ms: the method's precomputation (0: cached)
  FrameCount,    ///< X-Frame-Count: frames of an interpolation
  T,             ///< X-T: the frames' times, comma-separated
  RenderMs,      ///< X-Render-Ms: drawing the picture
  WarpMs,        ///< X-Warp-Ms: warping the picture
  HandleCount,   ///< X-Handle-Count: columns of a weight matrix
  ImageWidth,    ///< X-Image-Width: a render's width in pixels
  ImageHeight,   ///< X-Image-Height: a render's height in pixels
};

/// The header's name ("X-Vertex-Count").
const char* replyHeaderName(ReplyHeader header);

/// Access-Control-Expose-Headers for cross-origin pages: "Location" and the
/// reply headers a page reads, comma-separated, from the table of names.
const std::string& exposedReplyHeaders();

using ReplyHeaders = std::vector<std::pair<std::string, std::string>>;

/// A binary reply (application/octet-stream): body and describing headers.
struct BinaryReply {
  std::string body;
  ReplyHeaders headers;
};

/// An ARAP deformation as a vertex block.
/// @param totalMs  the request's time so far
/// Headers: vertex count, dtype, iterations, energy, converged, timing, solve.
BinaryReply arapVerticesReply(const ArapResult& result, Dtype dtype, double totalMs);

/// A pin method's deformation (MLS, tps, ...) as a vertex block.
/// Headers: vertex count, dtype, timing, solve, precompute.
BinaryReply pinMethodVerticesReply(const Eigen::MatrixX2d& vertices, Dtype dtype, double totalMs,
                                   double solveMs, double precomputeMs);

/// A linear blend skinning pose as a vertex block.
/// @param blendMs  the blend alone, sent as X-Solve-Ms
/// Headers: vertex count, dtype, timing, solve.
BinaryReply blendVerticesReply(const Eigen::MatrixX2d& vertices, Dtype dtype, double totalMs,
                               double blendMs);

/// #V×#H weights as a row-major matrix block.
/// Headers: vertex count, handle count, dtype.
BinaryReply weightsReply(const Eigen::MatrixXd& weights, Dtype dtype);

/// #T frames as #T vertex blocks one after another.
/// @param frames       #T poses of #V×2
/// @param t            #T times of the frames
/// @param vertexCount  #V
/// @param elapsedMs    called once the blocks are encoded: the request's time
/// Headers: frame count, vertex count, dtype, times (X-T, "0,0.5,1"), timing.
BinaryReply framesReply(const std::vector<Eigen::MatrixX2d>& frames, const std::vector<double>& t,
                        Eigen::Index vertexCount, Dtype dtype,
                        const std::function<double()>& elapsedMs);

/// Headers of an interpolation answered as a PNG strip or a GIF.
ReplyHeaders framePicturesHeaders(std::size_t frameCount, double totalMs);
/// Headers of a warped picture.
ReplyHeaders warpHeaders(double warpMs, double totalMs);
/// Headers of a rendered picture.
ReplyHeaders renderHeaders(double renderMs, double totalMs, int width, int height);

}  // namespace deform::proto

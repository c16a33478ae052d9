#pragma once
/// The benchmark programs' side of the HTTP API: a keep-alive client of a
/// deform-server, status checks, and the calls that set a session up.

#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/mesh/mesh.h"

// Last, and this header after any Eigen header of the includer: cpp-httplib
// pulls in <resolv.h>, whose `_res` macro breaks Eigen headers included after it.
#include <httplib.h>

namespace deform::bench {

/// The media type of binary vertex blocks.
inline constexpr const char* kOctetStream = "application/octet-stream";

/// A keep-alive, no-delay client of 127.0.0.1:`port` with long timeouts
/// (large meshes take seconds to upload and factor).
httplib::Client makeClient(int port);

/// The response, or an exception naming the call and what came back. The
/// reference lives as long as `result`: keep the Result in a variable.
/// @throws std::runtime_error on a failed call or another status
const httplib::Response& expectStatus(const httplib::Result& result, int status,
                                      const std::string& what);
const httplib::Response& expectStatus(httplib::Result&& result, int status,
                                      const std::string& what) = delete;

/// #N×2 points as a JSON array of [x, y] pairs.
nlohmann::json verticesJson(const Eigen::MatrixX2d& points);

/// POST /v1/shapes with `mesh`; returns the new shape's id.
std::string createShape(httplib::Client& client, const Mesh2& mesh);

/// PUT /v1/shapes/{id}/pins with one vertex pin per entry of `pins`.
void setPins(httplib::Client& client, const std::string& id, const std::vector<int>& pins);

/// #P×2 points as a binary vertex block: little-endian float64, x0 y0 x1 y1 …
std::string encodeTargets(const Eigen::MatrixX2d& targets);

/// A float64 binary vertex block as #V×2 points.
/// @throws std::runtime_error if its length is not a multiple of 16 bytes
Eigen::MatrixX2d decodeVertices(const std::string& block);

/// The header `name` as a number; NaN when absent.
double headerNumber(const httplib::Response& response, const char* name);

}  // namespace deform::bench

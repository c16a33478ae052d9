#include "core/mesh/mesh_io.h"

#include <array>
#include <cmath>
#include <cstdlib>
#include <sstream>
#include <string>
#include <vector>

#include "core/base/errors.h"

namespace deform {
namespace {

[[noreturn]] void failAt(int line, const std::string& what) {
  throw InvalidInput("line " + std::to_string(line) + ": " + what);
}

bool parseDouble(const std::string& token, double& out) {
  const char* begin = token.c_str();
  char* end = nullptr;
  out = std::strtod(begin, &end);
  return end != begin && *end == '\0';
}

bool parseInt(const std::string& token, long& out) {
  const char* begin = token.c_str();
  char* end = nullptr;
  out = std::strtol(begin, &end, 10);
  return end != begin && *end == '\0';
}

/// Collects vertices (with optional z) and polygons, then builds the mesh.
class MeshBuilder {
 public:
  /// @param oneBased  whether the file numbers vertices from 1 (OBJ) or 0
  ///                  (OFF), for the indices that error messages quote
  MeshBuilder(bool oneBased, const MeshTextLimits& limits) : oneBased_(oneBased), limits_(limits) {}

  void addVertex(int line, const std::vector<std::string>& coords) {
    if (coords.size() < 2) failAt(line, "a vertex needs at least 2 coordinates");
    double xyz[3] = {0, 0, 0};
    const size_t n = std::min<size_t>(coords.size(), 3);
    for (size_t c = 0; c < n; ++c)
      if (!parseDouble(coords[c], xyz[c]) || !std::isfinite(xyz[c]))
        failAt(line, "'" + coords[c] + "' is not a finite number");
    if (n == 3) {
      if (!zSeen_) {
        z0_ = xyz[2];
        zSeen_ = true;
      } else if (std::abs(xyz[2] - z0_) > 1e-9 * (1.0 + std::abs(z0_))) {
        failAt(line, "the mesh is not planar: z varies between vertices (" +
                         std::to_string(z0_) + " and " + std::to_string(xyz[2]) + ")");
      }
    }
    if (vertexCount() >= limits_.maxVertices)
      throw TooLarge("line " + std::to_string(line) + ": more than " +
                         std::to_string(limits_.maxVertices) + " vertices",
                     "vertices");
    xy_.push_back(xyz[0]);
    xy_.push_back(xyz[1]);
  }

  /// Adds a polygon of 0-based indices, fan-triangulated.
  void addPolygon(int line, const std::vector<long>& indices) {
    if (indices.size() < 3) failAt(line, "a face needs at least 3 vertices");
    for (size_t k = 1; k + 1 < indices.size(); ++k) {
      if (static_cast<long>(tris_.size()) >= limits_.maxTriangles)
        throw TooLarge("line " + std::to_string(line) + ": more than " +
                           std::to_string(limits_.maxTriangles) + " triangles",
                       "triangles");
      tris_.push_back({indices[0], indices[k], indices[k + 1]});
      lines_.push_back(line);
    }
  }

  long vertexCount() const { return static_cast<long>(xy_.size() / 2); }

  Mesh2 build() const {
    Mesh2 mesh;
    mesh.vertices.resize(vertexCount(), 2);
    for (long i = 0; i < vertexCount(); ++i) {
      mesh.vertices(i, 0) = xy_[2 * i];
      mesh.vertices(i, 1) = xy_[2 * i + 1];
    }
    mesh.triangles.resize(static_cast<Eigen::Index>(tris_.size()), 3);
    for (size_t t = 0; t < tris_.size(); ++t)
      for (int k = 0; k < 3; ++k) {
        const long v = tris_[t][k];
        // The index as the file wrote it. An OFF index can be LONG_MAX, so
        // 1 is added only for OBJ, whose 0-based indices are i − 1 or #V + i.
        if (v < 0 || v >= vertexCount())
          failAt(lines_[t], "vertex index " + std::to_string(oneBased_ ? v + 1 : v) +
                                " is out of range (the file has " + std::to_string(vertexCount()) +
                                " vertices)");
        mesh.triangles(static_cast<Eigen::Index>(t), k) = static_cast<int>(v);
      }
    return mesh;
  }

 private:
  std::vector<double> xy_;
  std::vector<std::array<long, 3>> tris_;
  std::vector<int> lines_;
  bool oneBased_;
  MeshTextLimits limits_;
  bool zSeen_ = false;
  double z0_ = 0;
};

std::vector<std::string> tokens(const std::string& line) {
  std::vector<std::string> out;
  std::istringstream in(line.substr(0, line.find('#')));
  for (std::string t; in >> t;) out.push_back(t);
  return out;
}

}  // namespace

Mesh2 readObj(const std::string& text, const MeshTextLimits& limits) {
  MeshBuilder builder(/*oneBased=*/true, limits);
  std::istringstream in(text);
  int lineNo = 0;
  for (std::string line; std::getline(in, line);) {
    ++lineNo;
    auto tok = tokens(line);
    if (tok.empty()) continue;
    const std::string key = tok[0];
    tok.erase(tok.begin());
    if (key == "v") {
      builder.addVertex(lineNo, tok);
    } else if (key == "f") {
      std::vector<long> indices;
      for (const auto& t : tok) {
        long i = 0;
        if (!parseInt(t.substr(0, t.find('/')), i) || i == 0)
          failAt(lineNo, "'" + t + "' is not a vertex reference");
        // OBJ indices are 1-based; negative ones count back from the last vertex.
        indices.push_back(i > 0 ? i - 1 : builder.vertexCount() + i);
      }
      builder.addPolygon(lineNo, indices);
    }
  }
  if (builder.vertexCount() == 0) throw InvalidInput("the OBJ text has no vertices ('v' lines)");
  return builder.build();
}

Mesh2 readOff(const std::string& text, const MeshTextLimits& limits) {
  std::istringstream in(text);
  int lineNo = 0;
  std::vector<std::string> tok;
  const auto next = [&]() {
    for (std::string line; std::getline(in, line);) {
      ++lineNo;
      tok = tokens(line);
      if (!tok.empty()) return true;
    }
    return false;
  };
  if (!next() || tok[0].size() < 3 || tok[0].compare(tok[0].size() - 3, 3, "OFF") != 0)
    throw InvalidInput("line 1: OFF text must start with 'OFF'");
  tok.erase(tok.begin());
  if (tok.empty() && !next()) failAt(lineNo, "missing vertex and face counts");
  long nv = 0, nf = 0;
  if (tok.size() < 2 || !parseInt(tok[0], nv) || !parseInt(tok[1], nf) || nv < 0 || nf < 0)
    failAt(lineNo, "expected vertex and face counts");
  if (nv > limits.maxVertices)
    throw TooLarge("line " + std::to_string(lineNo) + ": the OFF header declares " +
                       std::to_string(nv) + " vertices; at most " +
                       std::to_string(limits.maxVertices) + " are accepted",
                   "vertices");
  if (nf > limits.maxTriangles)
    throw TooLarge("line " + std::to_string(lineNo) + ": the OFF header declares " +
                       std::to_string(nf) + " faces; at most " +
                       std::to_string(limits.maxTriangles) + " triangles are accepted",
                   "triangles");
  MeshBuilder builder(/*oneBased=*/false, limits);
  for (long i = 0; i < nv; ++i) {
    if (!next()) failAt(lineNo, "expected " + std::to_string(nv) + " vertices, found " + std::to_string(i));
    builder.addVertex(lineNo, tok);
  }
  for (long f = 0; f < nf; ++f) {
    if (!next()) failAt(lineNo, "expected " + std::to_string(nf) + " faces, found " + std::to_string(f));
    long n = 0;
    if (!parseInt(tok[0], n) || n < 3 || n > static_cast<long>(tok.size()) - 1)
      failAt(lineNo, "a face is 'n i0 ... i(n-1)' with n ≥ 3");
    std::vector<long> indices(n);
    for (long k = 0; k < n; ++k)
      if (!parseInt(tok[k + 1], indices[k])) failAt(lineNo, "'" + tok[k + 1] + "' is not an index");
    builder.addPolygon(lineNo, indices);
  }
  return builder.build();
}

std::string writeObj(const Mesh2& mesh) {
  std::ostringstream out;
  out.precision(17);
  for (Eigen::Index i = 0; i < mesh.vertices.rows(); ++i)
    out << "v " << mesh.vertices(i, 0) << ' ' << mesh.vertices(i, 1) << " 0\n";
  for (Eigen::Index t = 0; t < mesh.triangles.rows(); ++t)
    out << "f " << mesh.triangles(t, 0) + 1 << ' ' << mesh.triangles(t, 1) + 1 << ' '
        << mesh.triangles(t, 2) + 1 << '\n';
  return out.str();
}

}  // namespace deform

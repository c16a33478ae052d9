// libFuzzer target for the mesh file readers (core/mesh/mesh_io.h) and the
// validation every uploaded mesh goes through (core/mesh/mesh.h).
//
// The first byte picks the reader: even ('0') OBJ, odd ('1') OFF; the rest
// is the file text. A mesh that is read (with a vertex) must survive
// writeObj → readObj unchanged, and validation must accept it or reject it with InvalidInput;
// any other exception, a crash or a sanitizer report is a bug.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>

#include "core/base/errors.h"
#include "core/mesh/mesh.h"
#include "core/mesh/mesh_io.h"

namespace {

using namespace deform;

bool sameMesh(const Mesh2& a, const Mesh2& b) {
  return a.vertices.rows() == b.vertices.rows() && a.triangles.rows() == b.triangles.rows() &&
         a.vertices == b.vertices && a.triangles == b.triangles;
}

void checkReport(const Mesh2& mesh, const MeshReport& report) {
  if (report.vertexComponent.size() != mesh.vertexCount() ||
      report.triangleComponent.size() != mesh.triangleCount())
    std::abort();
  for (Eigen::Index t = 0; t < mesh.triangles.rows(); ++t)
    if (!(signedArea(mesh, static_cast<int>(t)) > 0)) std::abort();
  const VertexTriangles incident(mesh);
  if (incident.triangles.size() != 3 * static_cast<std::size_t>(mesh.triangleCount())) std::abort();
  (void)boundingDiagonal(mesh);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const bool off = (data[0] & 1) != 0;
  const std::string text(reinterpret_cast<const char*>(data) + 1, size - 1);
  Mesh2 mesh;
  try {
    mesh = off ? readOff(text) : readObj(text);
  } catch (const InvalidInput&) {
    return 0;
  }
  // OBJ text needs a vertex; OFF may declare none ("OFF 0 0 0").
  if (mesh.vertexCount() > 0 && !sameMesh(readObj(writeObj(mesh)), mesh)) std::abort();
  try {
    const MeshReport report = validateMesh(mesh);
    checkReport(mesh, report);
  } catch (const InvalidInput&) {
  }
  return 0;
}

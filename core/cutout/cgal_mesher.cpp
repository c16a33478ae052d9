// The only translation unit that includes CGAL: its 2-D triangulation and
// meshing packages are GPL-3.0-or-later.
#include "core/cutout/cgal_mesher.h"

#include <CGAL/Constrained_Delaunay_triangulation_2.h>
#include <CGAL/Delaunay_mesh_face_base_2.h>
#include <CGAL/Delaunay_mesh_size_criteria_2.h>
#include <CGAL/Delaunay_mesh_vertex_base_2.h>
#include <CGAL/Delaunay_mesher_2.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Triangulation_face_base_with_info_2.h>
#include <CGAL/Triangulation_vertex_base_with_info_2.h>

#include <cmath>
#include <list>
#include <string>

#include "core/base/errors.h"
#include "core/mesh/reorder.h"

namespace deform {

namespace {

using K = CGAL::Exact_predicates_inexact_constructions_kernel;
using Vb =
    CGAL::Triangulation_vertex_base_with_info_2<int, K, CGAL::Delaunay_mesh_vertex_base_2<K>>;
/// Face info: nesting level (number of rings around the face), −1 unvisited.
using Fb = CGAL::Triangulation_face_base_with_info_2<int, K, CGAL::Delaunay_mesh_face_base_2<K>>;
using Tds = CGAL::Triangulation_data_structure_2<Vb, Fb>;
// Crossing rings are an error of the caller, not something to repair here.
using Cdt = CGAL::Constrained_Delaunay_triangulation_2<
    K, Tds, CGAL::No_constraint_intersection_requiring_constructions_tag>;
using Criteria = CGAL::Delaunay_mesh_size_criteria_2<Cdt>;
using Mesher = CGAL::Delaunay_mesher_2<Cdt, Criteria>;
using FaceHandle = Cdt::Face_handle;

constexpr double kPi = 3.14159265358979323846;

void checkInput(const std::vector<Polygon>& polygons, const MeshingOptions& o) {
  if (polygons.empty()) throw InvalidInput("no polygon to mesh", "polygons");
  auto checkRing = [](const Ring& ring, const std::string& location) {
    if (ring.size() < 3) throw InvalidInput("a ring needs at least 3 vertices", location);
    for (std::size_t k = 0; k < ring.size(); ++k)
      if (!ring[k].allFinite())
        throw InvalidInput("ring vertex is not finite", location + "/" + std::to_string(k));
  };
  for (std::size_t p = 0; p < polygons.size(); ++p) {
    const std::string at = "polygons/" + std::to_string(p);
    checkRing(polygons[p].outer, at + "/outer");
    for (std::size_t h = 0; h < polygons[p].holes.size(); ++h)
      checkRing(polygons[p].holes[h], at + "/holes/" + std::to_string(h));
  }
  if (!(std::isfinite(o.maxArea) && o.maxArea > 0))
    throw InvalidInput("maxArea must be finite and > 0", "maxArea");
  if (!(o.minAngleDegrees > 0 && o.minAngleDegrees <= 30))
    throw InvalidInput("minAngleDegrees must be in (0, 30]", "minAngleDegrees");
  if (o.maxVertices < 3) throw InvalidInput("maxVertices must be at least 3", "maxVertices");
}

void insertRing(Cdt& cdt, const Ring& ring) {
  std::vector<Cdt::Vertex_handle> handles;
  handles.reserve(ring.size());
  for (const auto& p : ring) handles.push_back(cdt.insert(K::Point_2(p.x(), p.y())));
  for (std::size_t k = 0; k < handles.size(); ++k) {
    const auto a = handles[k], b = handles[(k + 1) % handles.size()];
    if (a != b) cdt.insert_constraint(a, b);
  }
}

/// Floods the faces reachable from `start` without crossing a constraint with
/// `level`; constrained edges met on the way go to `border`.
void floodLevel(FaceHandle start, int level, std::list<Cdt::Edge>& border, const Cdt& cdt) {
  std::list<FaceHandle> queue{start};
  while (!queue.empty()) {
    FaceHandle f = queue.front();
    queue.pop_front();
    if (f->info() != -1) continue;
    f->info() = level;
    for (int i = 0; i < 3; ++i) {
      FaceHandle n = f->neighbor(i);
      if (n->info() != -1) continue;
      if (cdt.is_constrained(Cdt::Edge(f, i)))
        border.emplace_back(f, i);
      else
        queue.push_back(n);
    }
  }
}

/// Marks as in the domain the faces inside an odd number of rings (the
/// nesting-level flood fill of CGAL's "polygon with holes" example).
void markDomain(Cdt& cdt) {
  for (auto f = cdt.all_faces_begin(); f != cdt.all_faces_end(); ++f) f->info() = -1;
  std::list<Cdt::Edge> border;
  floodLevel(cdt.infinite_face(), 0, border, cdt);
  while (!border.empty()) {
    const Cdt::Edge e = border.front();
    border.pop_front();
    FaceHandle n = e.first->neighbor(e.second);
    if (n->info() == -1) floodLevel(n, e.first->info() + 1, border, cdt);
  }
  for (auto f = cdt.all_faces_begin(); f != cdt.all_faces_end(); ++f)
    f->set_in_domain(!cdt.is_infinite(f) && f->info() % 2 == 1);
}

}  // namespace

Mesh2 meshPolygons(const std::vector<Polygon>& polygons, const MeshingOptions& options) {
  checkInput(polygons, options);
  Cdt cdt;
  try {
    for (const Polygon& polygon : polygons) {
      insertRing(cdt, polygon.outer);
      for (const Ring& hole : polygon.holes) insertRing(cdt, hole);
    }
  } catch (const Cdt::Intersection_of_constraints_exception&) {
    throw NumericalFailure("outline rings cross each other");
  }
  markDomain(cdt);

  // The shape bound is the squared sine of the smallest angle; the size bound
  // is on the longest edge.
  const double sine = std::sin(options.minAngleDegrees * kPi / 180);
  const double edgeBound = std::sqrt(4 * options.maxArea / std::sqrt(3.0));
  Mesher mesher(cdt, Criteria(sine * sine, edgeBound));
  mesher.init(/*domain_specified=*/true);
  while (!mesher.is_refinement_done()) {
    if (int(cdt.number_of_vertices()) > options.maxVertices)
      throw NumericalFailure("quality refinement exceeded maxVertices (" +
                             std::to_string(options.maxVertices) +
                             "); lower minAngleDegrees or raise maxArea");
    mesher.step_by_step_refine_mesh();
  }

  for (auto v = cdt.finite_vertices_begin(); v != cdt.finite_vertices_end(); ++v) v->info() = -1;
  std::vector<Eigen::Vector2d> vertices;
  std::vector<Eigen::Vector3i> triangles;
  for (auto f = cdt.finite_faces_begin(); f != cdt.finite_faces_end(); ++f) {
    if (!f->is_in_domain()) continue;
    Eigen::Vector3i t;
    for (int k = 0; k < 3; ++k) {
      auto v = f->vertex(k);
      if (v->info() < 0) {
        v->info() = int(vertices.size());
        vertices.emplace_back(v->point().x(), v->point().y());
      }
      t[k] = v->info();
    }
    triangles.push_back(t);  // CGAL's faces are counter-clockwise
  }
  if (triangles.empty()) throw NumericalFailure("the polygons enclose no area to mesh");

  Mesh2 mesh;
  mesh.vertices.resize(Eigen::Index(vertices.size()), 2);
  for (std::size_t i = 0; i < vertices.size(); ++i)
    mesh.vertices.row(Eigen::Index(i)) = vertices[i];
  mesh.triangles.resize(Eigen::Index(triangles.size()), 3);
  for (std::size_t t = 0; t < triangles.size(); ++t)
    mesh.triangles.row(Eigen::Index(t)) = triangles[t];
  // Numbered in the refinement's insertion order, a vertex's neighbours are
  // scattered over the whole mesh.
  return spatiallyOrdered(mesh);
}

}  // namespace deform

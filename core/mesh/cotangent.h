#pragma once
/// Cotangent weights of planar triangle meshes.

#include <Eigen/Core>
#include <Eigen/SparseCore>

#include "core/mesh/mesh.h"

namespace deform {

/// #F×3 half-cotangents: entry (t, k) is ½ cot of the angle of triangle t at
/// corner k, i.e. the weight of the edge opposite corner k
/// (edge (t,(k+1)%3)–(t,(k+2)%3)).
Eigen::MatrixX3d halfCotangents(const Mesh2& mesh);

/// #V×#V cotangent Laplacian, positive semi-definite convention:
/// L_ij = −w_ij, L_ii = Σ_j w_ij with w_ij = ½(cot α_ij + cot β_ij).
/// Compressed; an entry for every edge (zero weights included) and every
/// referenced vertex's diagonal; exactly symmetric. Each entry sums its
/// triangles' terms in triangle order. O(#F) with one pass over the mesh for
/// the pattern and one for the values.
Eigen::SparseMatrix<double> cotangentLaplacian(const Mesh2& mesh);
/// The same from halfCotangents(mesh), when the caller has them already.
Eigen::SparseMatrix<double> cotangentLaplacian(const Mesh2& mesh, const Eigen::MatrixX3d& halfCot);

/// #V lumped (barycentric) vertex areas: a third of each incident triangle's area.
Eigen::VectorXd lumpedMass(const Mesh2& mesh);

}  // namespace deform

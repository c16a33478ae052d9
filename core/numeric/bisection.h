#pragma once
/// The graph of a sparse symmetric matrix, and a vertex separator that cuts
/// it in two halves: what lets SpdSolver factor the halves at the same time
/// and their separator after.

#include <Eigen/SparseCore>
#include <vector>

namespace deform {

/// A symmetric matrix by rows: its off-diagonal entries, both triangles,
/// row i's at column[start[i]] … column[start[i+1] − 1] (columns ascending),
/// and its diagonal.
struct SymmetricRows {
  std::vector<int> start = {0};
  std::vector<int> column;
  std::vector<double> value;
  std::vector<double> diagonal;

  int size() const { return static_cast<int>(diagonal.size()); }
};

/// The rows of the symmetric matrix whose lower triangle is `lower` (n×n,
/// compressed by columns; entries above the diagonal are ignored). O(nnz).
SymmetricRows symmetricRows(const Eigen::SparseMatrix<double>& lower);

/// Two halves of a graph's vertices and a separator between them: no edge
/// joins the halves.
struct GraphBisection {
  /// The halves' vertices, ascending.
  std::vector<int> halves[2];
  /// The separator's vertices, ascending.
  std::vector<int> separator;
};

/// A level set of a breadth-first search as separator: each connected
/// component is searched from a pseudo-peripheral vertex (the last one that
/// a search from its lowest vertex reaches), the components one after the
/// other in order of their lowest vertex, and the level set that holds the
/// middle vertex of that sequence separates the vertices before it from
/// those after. On a planar mesh's Laplacian it cuts the mesh across, with a
/// separator about as long as the mesh is wide. Deterministic; O(nnz).
/// @param graph  the matrix whose off-diagonal pattern is the graph
/// Both halves are empty only for a graph of one vertex; one half is empty
/// when the middle level set reaches an end of the sequence.
GraphBisection bisectGraph(const SymmetricRows& graph);

}  // namespace deform

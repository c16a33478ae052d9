#pragma once
/// Quadratic problems with some variables fixed: the system matrix split into
/// the rows and columns of the free variables and their coupling to the fixed
/// ones, factored once (libigl's min_quad_with_fixed, without linear equality
/// constraints). ARAP's global step, ARAP interpolation and bounded
/// biharmonic weights solve Q_ff X_f = B_f − Q_fk X_k for one partition many
/// times.

#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <vector>

#include "core/numeric/spd_solver.h"

namespace deform {

using RowSparse = Eigen::SparseMatrix<double, Eigen::RowMajor>;

/// Q's blocks for a partition of its variables.
struct FixedRowsSplit {
  /// Q_ff: free rows and columns, both triangles, nf×nf.
  RowSparse freeBlock;
  /// Q_fk: free rows, all n columns, the free columns' entries left out (so
  /// that Q_fk·X reads only X's fixed rows).
  RowSparse coupling;
};

/// Splits a symmetric n×n `Q` (both triangles stored).
/// @param freeIndex  n entries: a variable's row among the free ones
///                   (0 … nf−1, in increasing order of variable), or −1 when fixed
/// O(nnz(Q)), no sort.
/// @throws InvalidInput if freeIndex.size() is not Q's size, or the free
///         variables are not numbered 0, 1, … in increasing order of variable
FixedRowsSplit splitFixedRows(const Eigen::SparseMatrix<double>& Q,
                              const std::vector<int>& freeIndex);

/// The split of a symmetric Q whose free block is positive definite, and the
/// free block's factorization. Immutable once built; every member is const
/// and thread-safe.
class FixedRowsSolver {
 public:
  /// Q must be symmetric to the last bit (a Laplacian assembled entry by
  /// entry is): the factorization reads Q_ff's rows, by columns, as its
  /// lower triangle, without a transposed copy.
  /// @throws NumericalFailure if Q_ff is not positive definite
  FixedRowsSolver(const Eigen::SparseMatrix<double>& Q, std::vector<int> freeIndex);

  /// Free variables.
  int freeCount() const { return static_cast<int>(split_.freeBlock.rows()); }
  /// Variable → row among the free ones, or −1.
  const std::vector<int>& freeIndex() const { return freeIndex_; }
  const RowSparse& freeBlock() const { return split_.freeBlock; }
  const RowSparse& coupling() const { return split_.coupling; }
  const SpdSolver& factor() const { return factor_; }

  /// Solves Q_ff X_f = B in place for an nf×2 right-hand side B.
  void solveInPlace(Eigen::MatrixX2d& freeRhs) const { factor_.solveInPlace(freeRhs); }

 private:
  std::vector<int> freeIndex_;
  FixedRowsSplit split_;
  SpdSolver factor_;
};

}  // namespace deform

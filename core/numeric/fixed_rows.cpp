#include "core/numeric/fixed_rows.h"

#include <utility>

#include "core/base/errors.h"

namespace deform {

FixedRowsSplit splitFixedRows(const Eigen::SparseMatrix<double>& Q,
                              const std::vector<int>& freeIndex) {
  if (Q.rows() != Q.cols() || static_cast<std::size_t>(Q.cols()) != freeIndex.size())
    throw InvalidInput("the partition does not match the system matrix");
  int nf = 0;
  for (const int f : freeIndex)
    if (f >= 0) ++nf;
  std::vector<Eigen::Triplet<double>> ff, fk;
  ff.reserve(static_cast<std::size_t>(Q.nonZeros()));
  for (int col = 0; col < Q.outerSize(); ++col) {
    const int fj = freeIndex[col];
    for (Eigen::SparseMatrix<double>::InnerIterator it(Q, col); it; ++it) {
      const int fi = freeIndex[it.row()];
      if (fi < 0) continue;
      if (fj >= 0)
        ff.emplace_back(fi, fj, it.value());
      else
        fk.emplace_back(fi, col, it.value());
    }
  }
  FixedRowsSplit split;
  split.freeBlock.resize(nf, nf);
  split.freeBlock.setFromTriplets(ff.begin(), ff.end());
  split.coupling.resize(nf, Q.cols());
  split.coupling.setFromTriplets(fk.begin(), fk.end());
  return split;
}

FixedRowsSolver::FixedRowsSolver(const Eigen::SparseMatrix<double>& Q, std::vector<int> freeIndex)
    : freeIndex_(std::move(freeIndex)),
      split_(splitFixedRows(Q, freeIndex_)),
      factor_(Eigen::SparseMatrix<double>(split_.freeBlock)) {}

}  // namespace deform

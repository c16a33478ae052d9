#include "core/numeric/fixed_rows.h"

#include <algorithm>
#include <utility>

#include "core/base/errors.h"
#include "core/base/huge_pages.h"

namespace deform {

namespace {

/// Q's entries (row, col) of free rows, as compressed rows: with one
/// counting pass and one filling pass over Q's columns in order, each row
/// comes out in increasing column order (a transposition, no sort). `keep`
/// says which columns go into `block`, and `column` numbers them there.
template <class Keep, class Column>
void freeRows(const Eigen::SparseMatrix<double>& Q, const std::vector<int>& freeIndex, int nf,
              Keep keep, Column column, RowSparse& block) {
  std::vector<int> start(static_cast<std::size_t>(nf) + 1, 0);
  for (int col = 0; col < Q.outerSize(); ++col) {
    if (!keep(col)) continue;
    for (Eigen::SparseMatrix<double>::InnerIterator it(Q, col); it; ++it)
      if (freeIndex[it.row()] >= 0) ++start[freeIndex[it.row()] + 1];
  }
  for (int f = 0; f < nf; ++f) start[f + 1] += start[f];
  block.resizeNonZeros(start[nf]);
  adviseSparseHugePages(block, start[nf]);
  std::copy(start.begin(), start.end(), block.outerIndexPtr());
  for (int col = 0; col < Q.outerSize(); ++col) {
    if (!keep(col)) continue;
    const int c = column(col);
    for (Eigen::SparseMatrix<double>::InnerIterator it(Q, col); it; ++it) {
      const int f = freeIndex[it.row()];
      if (f < 0) continue;
      block.innerIndexPtr()[start[f]] = c;
      block.valuePtr()[start[f]] = it.value();
      ++start[f];
    }
  }
}

}  // namespace

FixedRowsSplit splitFixedRows(const Eigen::SparseMatrix<double>& Q,
                              const std::vector<int>& freeIndex) {
  if (Q.rows() != Q.cols() || static_cast<std::size_t>(Q.cols()) != freeIndex.size())
    throw InvalidInput("the partition does not match the system matrix");
  int nf = 0;
  for (const int f : freeIndex)
    if (f >= 0) {
      if (f != nf) throw InvalidInput("the free variables are not numbered in increasing order");
      ++nf;
    }
  FixedRowsSplit split;
  split.freeBlock.resize(nf, nf);
  freeRows(
      Q, freeIndex, nf, [&](int col) { return freeIndex[col] >= 0; },
      [&](int col) { return freeIndex[col]; }, split.freeBlock);
  split.coupling.resize(nf, Q.cols());
  freeRows(
      Q, freeIndex, nf, [&](int col) { return freeIndex[col] < 0; }, [](int col) { return col; },
      split.coupling);
  return split;
}

FixedRowsSolver::FixedRowsSolver(const Eigen::SparseMatrix<double>& Q, std::vector<int> freeIndex)
    : freeIndex_(std::move(freeIndex)),
      split_(splitFixedRows(Q, freeIndex_)),
      factor_(Eigen::Map<const Eigen::SparseMatrix<double>>(
          split_.freeBlock.rows(), split_.freeBlock.cols(), split_.freeBlock.nonZeros(),
          split_.freeBlock.outerIndexPtr(), split_.freeBlock.innerIndexPtr(),
          split_.freeBlock.valuePtr())) {}

}  // namespace deform

#include "core/numeric/spd_solver.h"

#include <Eigen/OrderingMethods>
#include <Eigen/SparseCholesky>
#include <vector>

#include "core/base/errors.h"
#include "core/base/huge_pages.h"
#include "core/base/stopwatch.h"

#ifdef DEFORM_HAVE_CHOLMOD
#include <cholmod.h>
#endif

namespace deform {
namespace {

using SparseMatrix = Eigen::SparseMatrix<double>;

#ifdef DEFORM_HAVE_CHOLMOD
/// Fill-reducing permutation from CHOLMOD's analysis (it tries AMD and, when
/// the fill is high, METIS, and keeps the better). perm[k] = original index of
/// the k-th pivot.
std::vector<int> cholmodOrdering(const SparseMatrix& lower, std::string& name) {
  cholmod_common common;
  cholmod_start(&common);
  common.supernodal = CHOLMOD_SIMPLICIAL;
  cholmod_sparse A{};
  A.nrow = A.ncol = static_cast<size_t>(lower.rows());
  A.nzmax = static_cast<size_t>(lower.nonZeros());
  A.p = const_cast<int*>(lower.outerIndexPtr());
  A.i = const_cast<int*>(lower.innerIndexPtr());
  A.x = const_cast<double*>(lower.valuePtr());
  A.stype = -1;  // symmetric, lower triangle stored
  A.itype = CHOLMOD_INT;
  A.xtype = CHOLMOD_REAL;
  A.dtype = CHOLMOD_DOUBLE;
  A.sorted = 1;
  A.packed = 1;
  cholmod_factor* L = cholmod_analyze(&A, &common);
  if (!L) {
    cholmod_finish(&common);
    return {};
  }
  std::vector<int> perm(static_cast<const int*>(L->Perm), static_cast<const int*>(L->Perm) + L->n);
  switch (L->ordering) {
    case CHOLMOD_AMD: name = "cholmod-amd"; break;
    case CHOLMOD_METIS: name = "cholmod-metis"; break;
    case CHOLMOD_NESDIS: name = "cholmod-nesdis"; break;
    default: name = "cholmod"; break;
  }
  cholmod_free_factor(&L, &common);
  cholmod_finish(&common);
  return perm;
}
#endif

/// Eigen's AMD ordering, in the same convention as cholmodOrdering.
std::vector<int> eigenOrdering(const SparseMatrix& lower) {
  Eigen::PermutationMatrix<Eigen::Dynamic, Eigen::Dynamic, int> P;
  Eigen::AMDOrdering<int> amd;
  const SparseMatrix full = lower.selfadjointView<Eigen::Lower>();
  amd(full, P);
  // Eigen's AMD returns the inverse convention: P.indices()[old] = new.
  std::vector<int> perm(P.size());
  for (int old = 0; old < P.size(); ++old) perm[P.indices()[old]] = old;
  return perm;
}

/// Eigen's LDLᵀ of a matrix already in pivot order, given by its upper
/// triangle: the storage Eigen factors, so that neither analysis nor
/// factorization copies the matrix again. The diagonal is in view (vectorD()
/// returns a copy), and the factor's arrays are advised as huge pages before
/// the numeric factorization first writes them.
class PreorderedLdlt
    : public Eigen::SimplicialLDLT<SparseMatrix, Eigen::Upper, Eigen::NaturalOrdering<int>> {
 public:
  const Eigen::VectorXd& diagonal() const { return m_diag; }
  void adviseFactorHugePages() const { adviseSparseHugePages(m_matrix, m_matrix.nonZeros()); }
};

/// A's lower triangle, compressed by columns in A's order (what
/// triangularView<Lower> copies), its arrays advised as huge pages.
SparseMatrix lowerTriangle(const Eigen::Ref<const SparseMatrix>& A) {
  const Eigen::Index n = A.cols();
  Eigen::Index nnz = 0;
  for (Eigen::Index col = 0; col < n; ++col)
    for (Eigen::Ref<const SparseMatrix>::InnerIterator it(A, col); it; ++it)
      if (it.row() >= col) ++nnz;
  SparseMatrix lower(A.rows(), n);
  lower.resizeNonZeros(nnz);
  adviseSparseHugePages(lower, nnz);
  int k = 0;
  for (Eigen::Index col = 0; col < n; ++col) {
    lower.outerIndexPtr()[col] = k;
    for (Eigen::Ref<const SparseMatrix>::InnerIterator it(A, col); it; ++it)
      if (it.row() >= col) {
        lower.innerIndexPtr()[k] = static_cast<int>(it.row());
        lower.valuePtr()[k] = it.value();
        ++k;
      }
  }
  lower.outerIndexPtr()[n] = k;
  return lower;
}

}  // namespace

struct SpdSolver::Impl {
  int n = 0;
  std::vector<int> perm;  // perm[k] = original index of pivot k
  // The factorization of the permuted matrix, kept as Eigen built it (a copy
  // of a factor of 10⁶–10⁷ entries costs as much as its symbolic analysis).
  PreorderedLdlt ldlt;
  // Its unit lower-triangular factor, strictly lower part, compressed by
  // columns; and the diagonal D.
  const int* Lp = nullptr;
  const int* Li = nullptr;
  const double* Lx = nullptr;
  const double* D = nullptr;
  long nonZeros = 0;
  std::string ordering;
  SpdTimings timings;

  /// Solves in place for K interleaved right-hand sides stored row-major in y
  /// (y[k*K + c] = column c of pivot k). One sweep over L for all columns.
  template <int K>
  void solvePermuted(double* y) const {
    for (int j = 0; j < n; ++j) {
      const double* yj = y + j * K;
      for (int p = Lp[j]; p < Lp[j + 1]; ++p) {
        double* yi = y + Li[p] * K;
        const double l = Lx[p];
        for (int c = 0; c < K; ++c) yi[c] -= l * yj[c];
      }
    }
    for (int j = 0; j < n; ++j)
      for (int c = 0; c < K; ++c) y[j * K + c] /= D[j];
    for (int j = n - 1; j >= 0; --j) {
      double acc[K] = {};
      for (int p = Lp[j]; p < Lp[j + 1]; ++p) {
        const double* yi = y + Li[p] * K;
        const double l = Lx[p];
        for (int c = 0; c < K; ++c) acc[c] += l * yi[c];
      }
      for (int c = 0; c < K; ++c) y[j * K + c] -= acc[c];
    }
  }
};

SpdSolver::SpdSolver(const Eigen::Ref<const SparseMatrix>& A) : impl_(std::make_unique<Impl>()) {
  if (A.rows() != A.cols()) throw InvalidInput("the system matrix is not square");
  Impl& s = *impl_;
  s.n = static_cast<int>(A.rows());
  if (s.n == 0) return;
  Stopwatch watch;
  const SparseMatrix lower = lowerTriangle(A);
  s.timings.lower = watch.lap();
#ifdef DEFORM_HAVE_CHOLMOD
  s.perm = cholmodOrdering(lower, s.ordering);
#endif
  if (s.perm.empty()) {
    s.perm = eigenOrdering(lower);
    s.ordering = "eigen-amd";
  }
  s.timings.ordering = watch.lap();
  // Eigen's twistedBy(P) maps row i to P.indices()[i], so P.indices()[old] = new.
  Eigen::PermutationMatrix<Eigen::Dynamic, Eigen::Dynamic, int> P(s.n);
  for (int k = 0; k < s.n; ++k) P.indices()[s.perm[k]] = k;
  // Permuted in the lower triangle, then moved to the upper one: the steps
  // (and so the order of the entries in each column, which the elimination
  // follows) of Eigen's SimplicialLDLT with a lower-triangle input.
  SparseMatrix upper(s.n, s.n);
  {
    SparseMatrix permuted(s.n, s.n);
    permuted.selfadjointView<Eigen::Lower>() = lower.selfadjointView<Eigen::Lower>().twistedBy(P);
    upper.selfadjointView<Eigen::Upper>() = permuted.selfadjointView<Eigen::Lower>();
  }
  s.timings.permute = watch.lap();

  s.ldlt.analyzePattern(upper);
  s.ldlt.adviseFactorHugePages();
  s.timings.symbolic = watch.lap();
  s.ldlt.factorize(upper);
  s.timings.numeric = watch.lap();
  if (s.ldlt.info() != Eigen::Success)
    throw NumericalFailure("the sparse LDLᵀ factorization failed");
  const SparseMatrix& L = s.ldlt.matrixL().nestedExpression();
  s.Lp = L.outerIndexPtr();
  s.Li = L.innerIndexPtr();
  s.Lx = L.valuePtr();
  s.nonZeros = static_cast<long>(L.nonZeros());
  s.D = s.ldlt.diagonal().data();
  // A pivot at rounding level relative to the matrix means a singular matrix.
  const double tiny = 1e-13 * lower.diagonal().cwiseAbs().maxCoeff();
  for (int k = 0; k < s.n; ++k)
    if (!(s.D[k] > tiny))
      throw NumericalFailure("the system matrix is not positive definite (pivot " +
                             std::to_string(k) + ")");
  s.timings.keep = watch.lap();
}

SpdSolver::~SpdSolver() = default;

int SpdSolver::size() const { return impl_->n; }
long SpdSolver::factorNonZeros() const { return impl_->nonZeros; }
std::string SpdSolver::ordering() const { return impl_->ordering; }
const SpdTimings& SpdSolver::timings() const { return impl_->timings; }

void SpdSolver::solveInPlace(Eigen::MatrixX2d& B) const {
  const Impl& s = *impl_;
  std::vector<double> y(2 * static_cast<size_t>(s.n));
  for (int k = 0; k < s.n; ++k) {
    y[2 * k] = B(s.perm[k], 0);
    y[2 * k + 1] = B(s.perm[k], 1);
  }
  s.solvePermuted<2>(y.data());
  for (int k = 0; k < s.n; ++k) {
    B(s.perm[k], 0) = y[2 * k];
    B(s.perm[k], 1) = y[2 * k + 1];
  }
}

Eigen::MatrixXd SpdSolver::solve(const Eigen::MatrixXd& B) const {
  const Impl& s = *impl_;
  if (B.rows() != s.n) throw InvalidInput("right-hand side has the wrong number of rows");
  Eigen::MatrixXd X(B.rows(), B.cols());
  std::vector<double> y(static_cast<size_t>(s.n));
  for (Eigen::Index c = 0; c < B.cols(); ++c) {
    for (int k = 0; k < s.n; ++k) y[k] = B(s.perm[k], c);
    s.solvePermuted<1>(y.data());
    for (int k = 0; k < s.n; ++k) X(s.perm[k], c) = y[k];
  }
  return X;
}

}  // namespace deform

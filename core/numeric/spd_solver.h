#pragma once
/// Sparse symmetric positive-definite solver: factor once, solve many times.

#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <memory>
#include <string>

namespace deform {

/// Wall time of the phases of an SpdSolver's factorization, ms.
struct SpdTimings {
  /// Copying out the lower triangle, compressed.
  double lower = 0;
  /// The fill-reducing ordering (CHOLMOD's analysis, or Eigen's AMD; in
  /// halves, the bisection and each half's ordering and analysis).
  double ordering = 0;
  /// Permuting the matrix symmetrically by that ordering.
  double permute = 0;
  /// Symbolic analysis of the permuted matrix: elimination tree and column
  /// counts (supernodal: included in `ordering`, CHOLMOD's analysis does both).
  double symbolic = 0;
  /// Numeric LDLᵀ factorization.
  double numeric = 0;
  /// Keeping the factor (copy into the solver's arrays), checking its
  /// pivots, finding the columns that share their rows, and splitting its
  /// elimination tree for solveInPlace.
  double keep = 0;
};

/// How solveInPlace sweeps the factor. Each schedule gives the same result
/// on every run, whatever the number of threads; Sequential and Subtrees
/// differ only by rounding (in the order of some sums).
enum class SolveSchedule {
  /// automaticSchedule(): Subtrees for factors large enough to gain from
  /// it, Sequential for the others.
  Automatic,
  /// One forward and one backward sweep over the columns, on the calling thread.
  Sequential,
  /// Disjoint subtrees of the elimination tree, in a fixed number of parts
  /// run on OpenMP's threads, then their common ancestors on one thread
  /// (forward), and the reverse (backward). Sequential instead for a factor
  /// whose columns are not in a postorder of its tree (none that SpdSolver
  /// builds has been).
  Subtrees,
};

/// How SpdSolver computes its factor. Either way the solves sweep the same
/// kind of factor (unit lower-triangular L by columns and diagonal D); the
/// two differ in speed and, by rounding, in the factor's last bits.
enum class Factorization {
  /// Supernodal when CHOLMOD is available and the analysis counts enough
  /// flops for it to pay, Simplicial otherwise: in halves (see Supernodal)
  /// from 150,000 rows and 10⁹ flops (about 150,000 rows of a planar mesh's
  /// Laplacian), in one piece, where the graph has no small separator, from
  /// 300,000 rows and 5·10⁹ flops (about 450,000 rows). Below, the simplicial
  /// factorization measured as fast or faster on the bench bars.
  Automatic,
  /// Eigen's simplicial LDLᵀ, column by column. The same bits on every
  /// processor.
  Simplicial,
  /// CHOLMOD's supernodal LLᵀ (dense blocks through BLAS), rewritten as LDLᵀ
  /// without its explicit zeros. Its rounding depends on the BLAS kernel, so
  /// on the processor. Without CHOLMOD, Simplicial runs instead.
  ///
  /// From 20,000 rows, where the matrix's graph has a small separator
  /// (bisectGraph: at most 3,000 vertices, whose dense block costs at most a
  /// tenth of the rest), it runs in halves: each half is ordered (AMD) and
  /// factored with the separator last, both at once on two threads (BLAS on
  /// one thread each meanwhile), then the separator's dense block from both
  /// halves' updates. The halves are the same whatever the number of
  /// threads, and so is the factor.
  Supernodal,
};

/// LDLᵀ factorization of a sparse SPD matrix with a fill-reducing ordering
/// (CHOLMOD's choice of AMD or METIS when SuiteSparse is available, Eigen's
/// AMD otherwise). `solve` is const and thread-safe; it solves all columns of
/// the right-hand side in one sweep over the factor.
class SpdSolver {
 public:
  /// @param A  n×n symmetric positive-definite (only the lower triangle is read)
  /// @throws NumericalFailure if A is not numerically positive definite
  explicit SpdSolver(const Eigen::Ref<const Eigen::SparseMatrix<double>>& A,
                     Factorization method = Factorization::Automatic);
  ~SpdSolver();
  SpdSolver(const SpdSolver&) = delete;
  SpdSolver& operator=(const SpdSolver&) = delete;

  /// Solves A X = B for an n×k B.
  Eigen::MatrixXd solve(const Eigen::MatrixXd& B) const;
  /// Solves in place for an n×2 right-hand side (the ARAP hot path), with
  /// the automatic schedule.
  /// @throws InvalidInput if B does not have n rows
  void solveInPlace(Eigen::MatrixX2d& B) const;
  /// The same with a given schedule.
  void solveInPlace(Eigen::MatrixX2d& B, SolveSchedule schedule) const;
  /// What SolveSchedule::Automatic means for this factor: a function of its
  /// size and elimination tree only.
  SolveSchedule automaticSchedule() const;

  int size() const;
  /// Non-zeros of the factor L (fill), a measure of solve cost.
  long factorNonZeros() const;
  /// "cholmod-amd", "cholmod-metis", "eigen-amd", "bisection+cholmod-amd"
  /// (AMD within each half of a bisection, the separator last), ...
  std::string ordering() const;
  /// The factorization that ran: Simplicial or Supernodal, never Automatic.
  Factorization factorization() const;
  /// The ordering and the factorization: "cholmod-amd+ldlt",
  /// "bisection+cholmod-amd+supernodal-ldlt", ...
  std::string name() const;
  /// Where the constructor's time went.
  const SpdTimings& timings() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace deform

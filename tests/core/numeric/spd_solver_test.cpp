#include <catch2/catch.hpp>
#include <Eigen/SparseCholesky>
#include <omp.h>
#include <random>
#include <thread>
#include <vector>

#include "core/base/errors.h"
#include "core/mesh/cotangent.h"
#include "core/mesh/mesh.h"
#include "core/mesh/shapes.h"
#include "core/numeric/bisection.h"
#include "core/numeric/spd_solver.h"
#include "tests/core/test_support.h"

using namespace deform;
using deform::test::blockDiagonal;
using deform::test::pathMatrix;

namespace {
/// The cotangent Laplacian of a grid with a diagonal shift: SPD.
Eigen::SparseMatrix<double> spdMatrix(int n) {
  Eigen::SparseMatrix<double> L = cotangentLaplacian(makeGrid(n, n, 0, 0, 1, 1));
  for (int i = 0; i < L.rows(); ++i) L.coeffRef(i, i) += 1e-2;
  return L;
}

Eigen::MatrixX2d randomRhs(Eigen::Index rows, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> normal;
  Eigen::MatrixX2d B(rows, 2);
  for (Eigen::Index i = 0; i < B.size(); ++i) B.data()[i] = normal(rng);
  return B;
}

Eigen::MatrixX2d solved(const SpdSolver& solver, Eigen::MatrixX2d B, SolveSchedule schedule) {
  solver.solveInPlace(B, schedule);
  return B;
}

/// A grid whose vertices are jittered: obtuse triangles (positive
/// off-diagonal weights), and a factor without the regular grid's pattern
/// of entries that cancel to zero; shifted.
Eigen::SparseMatrix<double> jitteredMatrix(int n) {
  Mesh2 jittered = makeGrid(n, n, 0, 0, 1, 1);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> jitter(-0.2 / n, 0.2 / n);
  for (Eigen::Index i = 0; i < jittered.vertices.size(); ++i) jittered.vertices.data()[i] += jitter(rng);
  Eigen::SparseMatrix<double> L = cotangentLaplacian(jittered);
  for (int i = 0; i < L.rows(); ++i) L.coeffRef(i, i) += 1e-2;
  return L;
}

/// A dense SPD matrix, stored sparse: its factor is one chain of columns,
/// each sharing the rows of the one before it, which the sweeps take in
/// blocks (n not a multiple of the block width).
Eigen::SparseMatrix<double> denseMatrix(int n) {
  std::mt19937 rng(5);
  std::normal_distribution<double> normal;
  Eigen::MatrixXd M(n, n);
  for (Eigen::Index i = 0; i < M.size(); ++i) M.data()[i] = normal(rng);
  const Eigen::MatrixXd A = M * M.transpose() + n * Eigen::MatrixXd::Identity(n, n);
  return A.sparseView();
}

/// Matrices whose elimination trees take every shape the solver meets.
std::vector<std::pair<const char*, Eigen::SparseMatrix<double>>> treeShapes() {
  return {
      {"mesh Laplacian", spdMatrix(70)},
      {"jittered mesh Laplacian", jitteredMatrix(60)},
      {"two meshes (a forest)", blockDiagonal({spdMatrix(40), spdMatrix(25)})},
      {"a path (a chain)", pathMatrix(3000)},
      {"a dense matrix (one supernode)", denseMatrix(37)},
      {"a mesh beside a dense block", blockDiagonal({spdMatrix(30), denseMatrix(21)})},
      {"a diagonal (isolated roots)",
       blockDiagonal(std::vector<Eigen::SparseMatrix<double>>(500, pathMatrix(1)))},
      {"one unknown", pathMatrix(1)},
  };
}

/// Sets OpenMP's thread count for the scope, restoring it after.
class OmpThreads {
 public:
  explicit OmpThreads(int count) : saved_(omp_get_max_threads()) { omp_set_num_threads(count); }
  ~OmpThreads() { omp_set_num_threads(saved_); }
  OmpThreads(const OmpThreads&) = delete;
  OmpThreads& operator=(const OmpThreads&) = delete;

 private:
  int saved_;
};

/// The subtree schedule's tolerance against the sequential one: they differ
/// in the order of some sums only.
constexpr double kScheduleTolerance = 1e-12;
}  // namespace

TEST_CASE("The SPD solver solves to rounding error for one and several right-hand sides", "[solver]") {
  const Eigen::SparseMatrix<double> A = spdMatrix(30);
  const SpdSolver solver(A);
  std::mt19937 rng(7);
  std::normal_distribution<double> normal;
  Eigen::MatrixXd B(A.rows(), 3);
  for (Eigen::Index i = 0; i < B.size(); ++i) B.data()[i] = normal(rng);
  const Eigen::MatrixXd X = solver.solve(B);
  CHECK((A * X - B).norm() <= 1e-10 * B.norm());
  Eigen::MatrixX2d B2 = B.leftCols(2);
  solver.solveInPlace(B2);
  CHECK((B2 - X.leftCols(2)).norm() <= 1e-12 * X.norm());
  CHECK(solver.factorNonZeros() > 0);
  CHECK(!solver.ordering().empty());
}

TEST_CASE("The SPD solver matches Eigen's SimplicialLDLT", "[solver]") {
  const Eigen::SparseMatrix<double> A = spdMatrix(20);
  const Eigen::VectorXd b = Eigen::VectorXd::LinSpaced(A.rows(), -1, 1);
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> reference(A);
  const Eigen::VectorXd expected = reference.solve(b);
  CHECK((SpdSolver(A).solve(b) - expected).norm() <= 1e-10 * expected.norm());
}

TEST_CASE("A singular matrix is reported as a numerical failure", "[solver]") {
  const Eigen::SparseMatrix<double> L = cotangentLaplacian(makeGrid(5, 5, 0, 0, 1, 1));
  CHECK_THROWS_AS(SpdSolver(L), NumericalFailure);
}

TEST_CASE("The subtree schedule matches the sequential solve to rounding on any tree shape",
          "[solver]") {
  for (const auto& [name, A] : treeShapes()) {
    INFO(name);
    const SpdSolver solver(A);
    const Eigen::MatrixX2d B = randomRhs(A.rows(), 11);
    const Eigen::MatrixX2d sequential = solved(solver, B, SolveSchedule::Sequential);
    const Eigen::MatrixX2d split = solved(solver, B, SolveSchedule::Subtrees);
    CHECK((split - sequential).norm() <= kScheduleTolerance * sequential.norm());
    CHECK((A * split - B).norm() <= 1e-10 * B.norm());
  }
}

TEST_CASE("The subtree schedule gives the same bits on every run and any number of threads",
          "[solver]") {
  const Eigen::SparseMatrix<double> A = spdMatrix(90);
  const SpdSolver solver(A);
  const Eigen::MatrixX2d B = randomRhs(A.rows(), 12);
  const Eigen::MatrixX2d first = solved(solver, B, SolveSchedule::Subtrees);
  for (int run = 0; run < 5; ++run) CHECK(solved(solver, B, SolveSchedule::Subtrees) == first);
  for (int threads : {1, 2, 3}) {
    INFO(threads << " threads");
    const OmpThreads scope(threads);
    CHECK(solved(solver, B, SolveSchedule::Subtrees) == first);
  }
  // Several callers at once, each with its own OpenMP team.
  std::vector<Eigen::MatrixX2d> results(4);
  std::vector<std::thread> callers;
  for (Eigen::MatrixX2d& result : results)
    callers.emplace_back([&] { result = solved(solver, B, SolveSchedule::Subtrees); });
  for (std::thread& caller : callers) caller.join();
  for (const Eigen::MatrixX2d& result : results) CHECK(result == first);
}

TEST_CASE("Solves that reuse the solver's work arrays give what a fresh solver gives",
          "[solver]") {
  // The work arrays are kept between solves and shared out to callers at
  // once: no solve may see another's right-hand side or buffers.
  const Eigen::SparseMatrix<double> A = spdMatrix(90);
  std::vector<Eigen::MatrixX2d> rhs, expected;
  for (int k = 0; k < 4; ++k) {
    rhs.push_back(randomRhs(A.rows(), 20 + k));
    for (SolveSchedule schedule : {SolveSchedule::Subtrees, SolveSchedule::Sequential})
      expected.push_back(solved(SpdSolver(A), rhs.back(), schedule));
  }
  const SpdSolver solver(A);
  std::vector<std::thread> callers;
  std::vector<int> mismatches(4, 0);
  for (int k = 0; k < 4; ++k)
    callers.emplace_back([&, k] {
      for (int round = 0; round < 20; ++round)
        for (int which = 0; which < 2; ++which) {
          const int c = (k + round) % 4;
          const SolveSchedule schedule = which ? SolveSchedule::Sequential : SolveSchedule::Subtrees;
          if (solved(solver, rhs[c], schedule) != expected[2 * c + which]) ++mismatches[k];
        }
    });
  for (std::thread& caller : callers) caller.join();
  for (int k = 0; k < 4; ++k) CHECK(mismatches[k] == 0);
}

TEST_CASE("Small systems are solved sequentially, large ones by subtrees", "[solver]") {
  const Eigen::SparseMatrix<double> small = spdMatrix(30);
  const SpdSolver smallSolver(small);
  CHECK(smallSolver.automaticSchedule() == SolveSchedule::Sequential);
  const Eigen::MatrixX2d B = randomRhs(small.rows(), 13);
  Eigen::MatrixX2d automatic = B;
  smallSolver.solveInPlace(automatic);
  CHECK(automatic == solved(smallSolver, B, SolveSchedule::Sequential));

  const Eigen::SparseMatrix<double> large = spdMatrix(200);
  const SpdSolver largeSolver(large);
  CHECK(largeSolver.automaticSchedule() == SolveSchedule::Subtrees);
  const Eigen::MatrixX2d C = randomRhs(large.rows(), 14);
  automatic = C;
  largeSolver.solveInPlace(automatic);
  CHECK(automatic == solved(largeSolver, C, SolveSchedule::Subtrees));
  CHECK((automatic - solved(largeSolver, C, SolveSchedule::Sequential)).norm() <=
        kScheduleTolerance * automatic.norm());
}

#ifdef DEFORM_HAVE_CHOLMOD
namespace {
/// Checks that `supernodal` solves A X = B as `simplicial` does, to 1e-10,
/// in both schedules and for several right-hand sides (seeds seed, seed + 1).
void checkSolvesAsSimplicial(const Eigen::SparseMatrix<double>& A, const SpdSolver& simplicial,
                             const SpdSolver& supernodal, unsigned seed) {
  const Eigen::MatrixX2d B = randomRhs(A.rows(), seed);
  const Eigen::MatrixX2d expected = solved(simplicial, B, SolveSchedule::Sequential);
  const Eigen::MatrixX2d sequential = solved(supernodal, B, SolveSchedule::Sequential);
  const Eigen::MatrixX2d split = solved(supernodal, B, SolveSchedule::Subtrees);
  CHECK((A * sequential - B).norm() <= 1e-10 * B.norm());
  CHECK((sequential - expected).norm() <= 1e-10 * expected.norm());
  CHECK((split - sequential).norm() <= kScheduleTolerance * sequential.norm());
  const Eigen::MatrixX2d several = randomRhs(A.rows(), seed + 1);
  const Eigen::MatrixXd X = supernodal.solve(several);
  CHECK((A * X - several).norm() <= 1e-10 * X.norm() * A.norm());
}
}  // namespace

TEST_CASE("The supernodal factorization solves as the simplicial one, on any tree shape",
          "[solver]") {
  for (const auto& [name, A] : treeShapes()) {
    INFO(name);
    const SpdSolver simplicial(A, Factorization::Simplicial);
    const SpdSolver supernodal(A, Factorization::Supernodal);
    CHECK(simplicial.factorization() == Factorization::Simplicial);
    REQUIRE(supernodal.factorization() == Factorization::Supernodal);
    // Its explicit zeros are left out: at most the simplicial factor's entries.
    CHECK(supernodal.factorNonZeros() <= simplicial.factorNonZeros());
    checkSolvesAsSimplicial(A, simplicial, supernodal, 21);
  }
}

TEST_CASE("The supernodal factor is split for solves on several threads like the simplicial one",
          "[solver]") {
  const Eigen::SparseMatrix<double> A = spdMatrix(200);
  const SpdSolver solver(A, Factorization::Supernodal);
  REQUIRE(solver.factorization() == Factorization::Supernodal);
  CHECK(solver.name() == solver.ordering() + "+supernodal-ldlt");
  CHECK(solver.automaticSchedule() == SolveSchedule::Subtrees);
  const Eigen::MatrixX2d B = randomRhs(A.rows(), 23);
  const Eigen::MatrixX2d first = solved(solver, B, SolveSchedule::Subtrees);
  for (int threads : {1, 2, 3}) {
    INFO(threads << " threads");
    const OmpThreads scope(threads);
    CHECK(solved(solver, B, SolveSchedule::Subtrees) == first);
  }
}

/// Matrices of every tree shape large enough (from 20,000 rows) for the
/// supernodal factorization to run in halves.
std::vector<std::pair<const char*, Eigen::SparseMatrix<double>>> largeTreeShapes() {
  return {
      {"mesh Laplacian", spdMatrix(150)},
      {"jittered mesh Laplacian", jitteredMatrix(150)},
      {"two meshes (a forest)", blockDiagonal({spdMatrix(130), spdMatrix(80)})},
      {"two equal meshes (cut where the second starts)",
       blockDiagonal({spdMatrix(110), spdMatrix(110)})},
      {"a path (a chain)", pathMatrix(30000)},
      {"a diagonal (isolated roots)",
       blockDiagonal(std::vector<Eigen::SparseMatrix<double>>(25000, pathMatrix(1)))},
  };
}

TEST_CASE("The supernodal factorization in halves solves as the simplicial one, on any tree shape",
          "[solver]") {
  for (const auto& [name, A] : largeTreeShapes()) {
    INFO(name);
    const SpdSolver simplicial(A, Factorization::Simplicial);
    const SpdSolver halves(A, Factorization::Supernodal);
    REQUIRE(halves.factorization() == Factorization::Supernodal);
    CHECK(halves.ordering() == "bisection+cholmod-amd");
    CHECK(halves.name() == "bisection+cholmod-amd+supernodal-ldlt");
    checkSolvesAsSimplicial(A, simplicial, halves, 31);
  }
}

TEST_CASE("The factor in halves is the same on one thread or two, and splits for solves",
          "[solver]") {
  const Eigen::SparseMatrix<double> A = jitteredMatrix(180);
  const Eigen::MatrixX2d B = randomRhs(A.rows(), 33);
  std::vector<Eigen::MatrixX2d> answers;
  for (int threads : {1, 2}) {
    INFO(threads << " threads");
    const OmpThreads scope(threads);
    const SpdSolver solver(A, Factorization::Supernodal);
    REQUIRE(solver.ordering() == "bisection+cholmod-amd");
    // The halves' subtrees go to the parts; the separator is in the top.
    CHECK(solver.automaticSchedule() == SolveSchedule::Subtrees);
    answers.push_back(solved(solver, B, SolveSchedule::Subtrees));
    CHECK(solved(solver, B, SolveSchedule::Sequential) != answers.back());  // another order of sums
  }
  CHECK(answers[0] == answers[1]);
}

TEST_CASE("A singular or indefinite matrix fails the factorization in halves", "[solver]") {
  const Eigen::SparseMatrix<double> L = cotangentLaplacian(makeGrid(150, 150, 0, 0, 1, 1));
  CHECK_THROWS_AS(SpdSolver(L, Factorization::Supernodal), NumericalFailure);
  // A row in each half and one in the separator.
  const Eigen::SparseMatrix<double> A = spdMatrix(150);
  const GraphBisection bisection = bisectGraph(symmetricRows(A.triangularView<Eigen::Lower>()));
  for (const int row : {bisection.halves[0][100], bisection.halves[1][100],
                        bisection.separator[bisection.separator.size() / 2]}) {
    INFO("negative pivot at row " << row);
    Eigen::SparseMatrix<double> indefinite = A;
    indefinite.coeffRef(row, row) = -1.0;
    CHECK_THROWS_AS(SpdSolver(indefinite, Factorization::Supernodal), NumericalFailure);
  }
}

TEST_CASE("A singular or indefinite matrix fails the supernodal factorization too", "[solver]") {
  const Eigen::SparseMatrix<double> L = cotangentLaplacian(makeGrid(5, 5, 0, 0, 1, 1));
  CHECK_THROWS_AS(SpdSolver(L, Factorization::Supernodal), NumericalFailure);
  Eigen::SparseMatrix<double> indefinite = spdMatrix(20);
  indefinite.coeffRef(7, 7) = -1.0;
  CHECK_THROWS_AS(SpdSolver(indefinite, Factorization::Supernodal), NumericalFailure);
}
#endif

TEST_CASE("Small systems are factored simplicially by default", "[solver]") {
  // Factorization::Automatic turns supernodal only at billions of flops.
  CHECK(SpdSolver(spdMatrix(200)).factorization() == Factorization::Simplicial);
}

TEST_CASE("A large system with little fill is analysed supernodally but factored simplicially",
          "[solver]") {
  // 400,000 rows are enough to be analysed for the supernodal factorization;
  // a chain's factor costs a few million flops, far below its threshold,
  // so the simplicial factorization runs, in the ordering the analysis found.
  const Eigen::SparseMatrix<double> A = pathMatrix(400000);
  const SpdSolver solver(A);
  CHECK(solver.factorization() == Factorization::Simplicial);
#ifdef DEFORM_HAVE_CHOLMOD
  CHECK(solver.ordering() == "bisection+cholmod-amd");  // the halves' ordering
#endif
  const Eigen::MatrixX2d B = randomRhs(A.rows(), 24);
  const Eigen::MatrixX2d X = solved(solver, B, SolveSchedule::Sequential);
  CHECK((A * X - B).norm() <= 1e-10 * B.norm());
}

#ifdef DEFORM_HAVE_CHOLMOD
TEST_CASE("A large mesh system is factored supernodally in halves by default", "[solver]") {
  // 160,000 rows of a mesh's Laplacian: past both of Automatic's thresholds
  // for the factorization in halves (rows and flops).
  const Eigen::SparseMatrix<double> A = spdMatrix(400);
  const SpdSolver solver(A);
  CHECK(solver.factorization() == Factorization::Supernodal);
  CHECK(solver.name() == "bisection+cholmod-amd+supernodal-ldlt");
  const Eigen::MatrixX2d B = randomRhs(A.rows(), 25);
  const Eigen::MatrixX2d X = solved(solver, B, SolveSchedule::Automatic);
  CHECK((A * X - B).norm() <= 1e-10 * B.norm());
}
#endif

TEST_CASE("A right-hand side of the wrong size is refused", "[solver]") {
  const SpdSolver solver(spdMatrix(10));
  Eigen::MatrixX2d B = Eigen::MatrixX2d::Zero(solver.size() + 1, 2);
  CHECK_THROWS_AS(solver.solveInPlace(B), InvalidInput);
}

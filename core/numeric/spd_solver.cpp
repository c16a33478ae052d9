#include "core/numeric/spd_solver.h"

#include <Eigen/Cholesky>
#include <Eigen/OrderingMethods>
#include <Eigen/SparseCholesky>
#include <omp.h>
#include <algorithm>
#include <exception>
#include <limits>
#include <memory>
#include <type_traits>
#include <utility>
#include <vector>

#include "core/base/errors.h"
#include "core/base/huge_pages.h"
#include "core/base/idle_pool.h"
#include "core/base/stopwatch.h"
#include "core/numeric/bisection.h"

#ifdef DEFORM_HAVE_CHOLMOD
#include <cholmod.h>
// OpenBLAS's thread count, when OpenBLAS is the BLAS CHOLMOD runs on (weak
// references: null with any other BLAS).
extern "C" void openblas_set_num_threads(int threads) __attribute__((weak));
extern "C" int openblas_get_num_threads(void) __attribute__((weak));
#endif

namespace deform {
namespace {

using SparseMatrix = Eigen::SparseMatrix<double>;

#ifdef DEFORM_HAVE_CHOLMOD
/// Frees what SuiteSparse allocated.
struct SuiteSparseFree {
  void operator()(double* p) const { SuiteSparse_free(p); }
};

/// CHOLMOD's view of a lower triangle, compressed by columns (no copy).
cholmod_sparse cholmodView(const SparseMatrix& lower) {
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
  return A;
}

std::string cholmodOrderingName(int ordering) {
  switch (ordering) {
    case CHOLMOD_AMD: return "cholmod-amd";
    case CHOLMOD_METIS: return "cholmod-metis";
    case CHOLMOD_NESDIS: return "cholmod-nesdis";
    default: return "cholmod";
  }
}

/// Fill-reducing permutation from CHOLMOD's analysis (it tries AMD and, when
/// the fill is high, METIS, and keeps the better). perm[k] = original index of
/// the k-th pivot.
std::vector<int> cholmodOrdering(const SparseMatrix& lower, std::string& name) {
  cholmod_common common;
  cholmod_start(&common);
  common.print = 0;
  common.supernodal = CHOLMOD_SIMPLICIAL;
  cholmod_sparse A = cholmodView(lower);
  cholmod_factor* L = cholmod_analyze(&A, &common);
  if (!L) {
    cholmod_finish(&common);
    return {};
  }
  std::vector<int> perm(static_cast<const int*>(L->Perm), static_cast<const int*>(L->Perm) + L->n);
  name = cholmodOrderingName(L->ordering);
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
  // Eigen's orderings return the inverse permutation (SimplicialLDLT
  // permutes by its inverse): P.indices()[new] = old, this convention.
  return std::vector<int>(P.indices().data(), P.indices().data() + P.size());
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
  /// The elimination tree: parent()[j] = the parent of column j, −1 at a root.
  const int* parent() const { return m_parent.data(); }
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

/// True when the columns are in a postorder of the elimination tree
/// `parent`: the descendants of every column j are the columns just before
/// it, so that each subtree is a contiguous range ending at its root. O(n).
bool isPostordered(const int* parent, int n) {
  std::vector<int> size(n, 1), first(n);
  for (int j = 0; j < n; ++j) first[j] = j;
  for (int j = 0; j < n; ++j) {
    if (j - first[j] + 1 != size[j]) return false;
    if (const int p = parent[j]; p >= 0) {
      size[p] += size[j];
      first[p] = std::min(first[p], first[j]);
    }
  }
  return true;
}

/// Children lists of the forest `parent`, each in ascending order:
/// head[j] = first child of j, next[c] = c's next sibling, −1 for none.
void childLists(const int* parent, int n, std::vector<int>& head, std::vector<int>& next) {
  head.assign(n, -1);
  next.assign(n, -1);
  for (int j = n - 1; j >= 0; --j)
    if (const int p = parent[j]; p >= 0) {
      next[j] = head[p];
      head[p] = j;
    }
}

/// A postorder of the forest `parent`, children in ascending order:
/// post[k] = the column placed k-th. Reordering a factor's columns so
/// leaves its fill unchanged [Liu 1990].
std::vector<int> postorder(const int* parent, int n) {
  std::vector<int> head, next, post, stack;
  childLists(parent, n, head, next);
  post.reserve(n);
  for (int root = 0; root < n; ++root) {
    if (parent[root] >= 0) continue;
    stack.push_back(root);
    while (!stack.empty()) {
      const int j = stack.back();
      if (const int child = head[j]; child >= 0) {
        head[j] = next[child];
        stack.push_back(child);
      } else {
        stack.pop_back();
        post.push_back(j);
      }
    }
  }
  return post;
}

/// Parts of a split solve. A fixed number, so that the split, and so the
/// result, does not depend on how many threads run it; two per core of the
/// two-core target, so that one core can take over a busy core's share.
constexpr int kSplitParts = 4;
/// Pool sizes up to which the split's cost estimate packs the subtrees
/// into parts exactly as the split will (beyond, it takes a lower bound).
constexpr std::size_t kExactPackingPool = 64;

/// The factor's columns divided for a solve on several threads: disjoint
/// subtrees of the elimination tree (contiguous column ranges, the columns
/// being in postorder) grouped into parts, and the columns of no subtree,
/// their common ancestors (the "top", solved on one thread).
struct SubtreeSplit {
  /// Column ranges [first, end) of the subtrees, part by part: part q's
  /// are ranges[partStart[q]] … ranges[partStart[q + 1] − 1].
  std::vector<std::pair<int, int>> ranges;
  std::vector<int> partStart = {0};
  /// The top's columns, ascending.
  std::vector<int> top;
  /// topSlot[i] = the index of column i in top, −1 for a subtree's column.
  std::vector<int> topSlot;
  /// The estimated time of the split solve on two threads over that of
  /// the sequential one, by the work (factor entries + 1) of each column.
  double twoThreadShare = 1;

  int parts() const { return static_cast<int>(partStart.size()) - 1; }
};

/// Longest-processing-time packing of `items` into `bins` bins: sorts
/// `items` heaviest first (ties: lower index first) and returns the bin of
/// each, in that order; `loads` receives the bins' work.
std::vector<int> pack(std::vector<int>& items, const std::vector<long>& work, int bins,
                      std::vector<long>& loads) {
  std::sort(items.begin(), items.end(),
            [&work](int a, int b) { return work[a] != work[b] ? work[a] > work[b] : a < b; });
  loads.assign(bins, 0);
  std::vector<int> bin(items.size());
  for (std::size_t k = 0; k < items.size(); ++k) {
    bin[k] = static_cast<int>(std::min_element(loads.begin(), loads.end()) - loads.begin());
    loads[bin[k]] += work[items[k]];
  }
  return bin;
}

/// The time of the subtrees `pool` on two threads taking the kSplitParts
/// parts, packed as the split packs them, in units of work.
double twoThreadTime(std::vector<int> pool, const std::vector<long>& work) {
  std::vector<long> loads, threads;
  (void)pack(pool, work, kSplitParts, loads);
  std::vector<int> parts(kSplitParts);
  for (int q = 0; q < kSplitParts; ++q) parts[q] = q;
  (void)pack(parts, loads, 2, threads);
  return static_cast<double>(std::max(threads[0], threads[1]));
}

/// The columns of the forest `parent` to leave to the top: starting from
/// the roots, the heaviest subtree is split (its root moved to the top, its
/// children made subtrees) for as long as that may lower the estimated
/// two-thread time; the prefix of those splits with the lowest estimate is
/// kept. `estimate` receives that estimate, in units of work. A heap keeps
/// the subtrees: each step costs O(log #subtrees), or a packing while they
/// are few.
std::vector<char> topColumns(const int* parent, int n, const std::vector<long>& work,
                             const std::vector<long>& own, double& estimate) {
  std::vector<int> head, next, pool, splits;
  childLists(parent, n, head, next);
  long total = 0;
  for (int j = 0; j < n; ++j)
    if (parent[j] < 0) {
      pool.push_back(j);
      total += work[j];
    }
  const auto lighter = [&work](int a, int b) {
    return work[a] != work[b] ? work[a] < work[b] : a > b;
  };
  std::make_heap(pool.begin(), pool.end(), lighter);
  long topWork = 0;
  const auto estimateNow = [&] {
    if (pool.size() <= kExactPackingPool) return topWork + twoThreadTime(pool, work);
    return topWork + std::max(static_cast<double>(work[pool.front()]),
                              0.5 * static_cast<double>(total - topWork));
  };
  estimate = estimateNow();
  std::size_t kept = 0;
  // The estimate is at least (total + topWork) / 2: past that, no gain.
  while (!pool.empty() && 0.5 * static_cast<double>(total + topWork) < estimate) {
    std::pop_heap(pool.begin(), pool.end(), lighter);
    const int root = pool.back();
    pool.pop_back();
    topWork += own[root];
    splits.push_back(root);
    for (int child = head[root]; child >= 0; child = next[child]) {
      pool.push_back(child);
      std::push_heap(pool.begin(), pool.end(), lighter);
    }
    if (const double e = estimateNow(); e < estimate) {
      estimate = e;
      kept = splits.size();
    }
  }
  std::vector<char> isTop(n, 0);
  for (std::size_t k = 0; k < kept; ++k) isTop[splits[k]] = 1;
  return isTop;
}

/// The split of a factor whose columns are in a postorder of its
/// elimination tree `parent`, weighing column j by its entries Lp[j+1] −
/// Lp[j] plus one. O(n log n).
SubtreeSplit splitSubtrees(const int* parent, const int* Lp, int n) {
  std::vector<long> work(n, 0), own(n);
  std::vector<int> size(n, 1);
  long total = 0;
  for (int j = 0; j < n; ++j) {
    own[j] = Lp[j + 1] - Lp[j] + 1;
    total += own[j];
    work[j] += own[j];
    if (const int p = parent[j]; p >= 0) {
      work[p] += work[j];
      size[p] += size[j];
    }
  }
  SubtreeSplit split;
  double estimate = 0;
  const std::vector<char> isTop = topColumns(parent, n, work, own, estimate);
  split.twoThreadShare = total > 0 ? estimate / static_cast<double>(total) : 1;
  std::vector<int> roots;
  split.topSlot.assign(n, -1);
  for (int j = 0; j < n; ++j) {
    if (isTop[j]) {
      split.topSlot[j] = static_cast<int>(split.top.size());
      split.top.push_back(j);
    } else if (parent[j] < 0 || isTop[parent[j]]) {
      roots.push_back(j);
    }
  }
  std::vector<long> loads;
  const std::vector<int> bin = pack(roots, work, kSplitParts, loads);
  for (int q = 0; q < kSplitParts; ++q) {
    for (std::size_t k = 0; k < roots.size(); ++k)
      if (bin[k] == q) split.ranges.emplace_back(roots[k] - size[roots[k]] + 1, roots[k] + 1);
    std::sort(split.ranges.begin() + split.partStart.back(), split.ranges.end());
    split.partStart.push_back(static_cast<int>(split.ranges.size()));
  }
  return split;
}

/// The upper triangle of P A Pᵀ from A's lower triangle, for the ordering
/// perm (perm[k] = original index of pivot k). Permuted in the lower
/// triangle, then moved to the upper one: the steps (and so the order of
/// the entries in each column, which the elimination follows) of Eigen's
/// SimplicialLDLT with a lower-triangle input.
SparseMatrix permutedUpper(const SparseMatrix& lower, const std::vector<int>& perm) {
  const auto n = static_cast<int>(perm.size());
  // Eigen's twistedBy(P) maps row i to P.indices()[i], so P.indices()[old] = new.
  Eigen::PermutationMatrix<Eigen::Dynamic, Eigen::Dynamic, int> P(n);
  for (int k = 0; k < n; ++k) P.indices()[perm[k]] = k;
  SparseMatrix upper(n, n);
  SparseMatrix permuted(n, n);
  permuted.selfadjointView<Eigen::Lower>() = lower.selfadjointView<Eigen::Lower>().twistedBy(P);
  upper.selfadjointView<Eigen::Upper>() = permuted.selfadjointView<Eigen::Lower>();
  return upper;
}

/// Factors with fewer entries are solved sequentially by default. On the
/// bench bars (deform-spd-bench, two cores) the split loses below about
/// 30,000 entries (0.66× at 11,420) and gains 1.2× at 62,635, 1.45× at
/// 237,648 and 1.7× at 3,993,754; up to here the gain is under 0.02 ms a
/// solve, less than a second core busy elsewhere can cost in waiting.
constexpr long kSplitMinNonZeros = 100000;
/// Nor is a split whose estimated two-thread time is above this share of
/// the sequential time (a tree too thin to split).
constexpr double kSplitMaxShare = 0.8;

/// Factorization::Automatic's choice where the factorization cannot run in
/// halves (no small separator). The supernodal factorization measured
/// (deform-spd-bench, 2-core AMD EPYC) 1.98× the simplicial one's time at
/// 10⁸ flops (99,382 rows), 1.03× at 3.9·10⁹ (400,371), 0.88× at 6.8·10⁹
/// (488,250), 0.72× at 1.2·10¹⁰ (638,000) and 0.62× at 2.4·10¹⁰ (997,500).
/// Matrices with fewer rows are not analysed for it: none of the bars below
/// 400,000 rows came near.
constexpr double kSupernodalMinFlops = 5e9;
constexpr int kSupernodalMinRows = 300000;

/// The supernodal factorization of this many rows or more is done in two
/// halves at once where the matrix's graph has a small separator
/// (bisectGraph); below, one factorization costs a few milliseconds.
constexpr int kHalvesMinRows = 20000;
/// Factorization::Automatic's choice of the factorization in halves, by
/// the flops the halves' analysis counts (both halves, separator included).
/// In halves the supernodal factorization measured (deform-spd-bench,
/// 2-core AMD EPYC) 0.98× the simplicial one's time at 99,382 rows (7·10⁸
/// flops), 0.62× at 248,750, 0.58× at 400,371, 0.37× at 638,000 and 0.30×
/// at 997,500; 159,000 rows count 1.5·10⁹.
constexpr double kHalvesMinFlops = 1e9;
constexpr int kHalvesAutomaticMinRows = 150000;
/// The largest separator taken: its block of the factor is dense
/// (s³/3 flops, 8 s² bytes while it is factored).
constexpr int kHalvesMaxSeparator = 3000;
/// Nor one whose dense block would cost more than this share of the
/// halves' flops: there the halves would gain little.
constexpr double kHalvesMaxSeparatorShare = 0.1;

}  // namespace

struct SpdSolver::Impl {
  int n = 0;
  std::vector<int> perm;  // perm[k] = original index of pivot k

  /// solveInPlace's work arrays: y (n×2, the permuted right-hand sides) and
  /// the split's buffers of top-row updates, kept between solves (one set
  /// per solve running at the time) so that a solve allocates nothing.
  struct Scratch {
    std::unique_ptr<double[]> y;
    std::vector<double> buffers;
  };
  mutable IdlePool<Scratch> scratch{2};
  IdlePool<Scratch>::Lease leaseScratch() const {
    return scratch.lease([](const Scratch&) { return true; }, [this] {
      auto made = std::make_unique<Scratch>();
      const std::size_t size = 2 * static_cast<std::size_t>(n);
      made->y.reset(new double[size]);
      adviseHugePages(made->y.get(), size * sizeof(double));
      return made;
    });
  }
  Factorization method = Factorization::Simplicial;
  // Simplicial: the factorization of the permuted matrix, kept as Eigen
  // built it (a copy of a factor of 10⁶–10⁷ entries costs as much as its
  // symbolic analysis).
  PreorderedLdlt ldlt;
  // Supernodal: the factor rewritten from CHOLMOD's, in arrays of its own.
  std::unique_ptr<int[]> ownLp, ownLi, ownParent;
  std::unique_ptr<double[]> ownD;
#ifdef DEFORM_HAVE_CHOLMOD
  // CHOLMOD's own value array, compacted in place (SuiteSparse allocated it).
  std::unique_ptr<double, SuiteSparseFree> ownLx;
  // A factor built in halves (factorHalves): each half's values, in the
  // array CHOLMOD allocated for them, and the separator's.
  std::unique_ptr<double, SuiteSparseFree> ownHalfValues[2];
  std::unique_ptr<double[]> ownSeparatorValues;
#endif
  // The unit lower-triangular factor, strictly lower part, compressed by
  // columns (rows ascending in each when splittable; the values by
  // values(j)); the diagonal D; the elimination tree (parent[j], −1 at a
  // root).
  const int* Lp = nullptr;
  const int* Li = nullptr;
  // Where the sweeps read column j's rows: Li + rowStart[j]. A column whose
  // rows are those of the column before it less its first (the row of this
  // column itself) reads them there, so that the columns of a supernode
  // share one list and the sweeps stream only their values
  // (shareRowLists).
  std::unique_ptr<int[]> rowStart;
  // sharesRows[j]: column j reads its rows in column j − 1's list.
  std::unique_ptr<char[]> sharesRows;
  // The values may lie in up to three arrays (a factor built in halves keeps
  // each half's where CHOLMOD wrote them): columns segmentColumn[s] …
  // segmentColumn[s+1] − 1 have theirs in segmentValues[s], from its start.
  // A factor in one array has segmentColumn = {0, n, n}.
  int segmentColumn[3] = {0, 0, 0};
  const double* segmentValues[3] = {nullptr, nullptr, nullptr};
  /// Column j's values, in the order of its rows Li[Lp[j]] ….
  const double* values(int j) const {
    const int segment = j >= segmentColumn[2] ? 2 : j >= segmentColumn[1] ? 1 : 0;
    return segmentValues[segment] + (Lp[j] - Lp[segmentColumn[segment]]);
  }
  /// Every column's values in one array, from its start.
  void oneValueArray(const double* values) {
    segmentColumn[1] = segmentColumn[2] = n;
    segmentValues[0] = values;
  }
  const double* D = nullptr;
  const int* parent = nullptr;
  long nonZeros = 0;
  std::string ordering;
  SpdTimings timings;
  // The factor's subtrees for solves on several threads, when the columns
  // are in a postorder of the elimination tree (splittable).
  bool splittable = false;
  SubtreeSplit split;
  SolveSchedule automatic = SolveSchedule::Sequential;

  /// Sets rowStart: each column's rows where the column before it lists
  /// them, when they are the same, else where its own are. O(nnz).
  void shareRowLists() {
    rowStart.reset(new int[std::max(n, 1)]);
    sharesRows.reset(new char[std::max(n, 1)]);
    for (int j = 0; j < n; ++j) {
      rowStart[j] = Lp[j];
      sharesRows[j] = 0;
      if (j == 0) continue;
      const int previous = rowStart[j - 1];
      const int count = Lp[j + 1] - Lp[j];
      if (Lp[j] - Lp[j - 1] != count + 1 || Li[previous] != j) continue;
      if (std::equal(Li + Lp[j], Li + Lp[j + 1], Li + previous + 1)) {
        rowStart[j] = previous + 1;
        sharesRows[j] = 1;
      }
    }
  }

  /// Eigen's LDLᵀ, in the ordering `perm` when it is set (else its own).
  void factorSimplicial(const SparseMatrix& lower, Stopwatch& watch);
#ifdef DEFORM_HAVE_CHOLMOD
  /// CHOLMOD's supernodal LLᵀ, kept as LDLᵀ. Unless `always`, it stops
  /// after the analysis when that counts fewer than kSupernodalMinFlops,
  /// leaves the ordering in `perm` and returns false.
  bool factorSupernodal(const SparseMatrix& lower, Stopwatch& watch, bool always);
  /// The same in halves: the two halves of bisectGraph factored at the same
  /// time on two threads, each with the separator ordered last, then the
  /// separator's dense block from both halves' updates; the factor's
  /// columns in a postorder of its tree, so that the solves split as any
  /// other factor's. The ordering: CHOLMOD's AMD within each half.
  /// Returns false, with nothing done, where the graph has no separator
  /// small enough; unless `always`, false too when the halves' analysis
  /// counts fewer than kHalvesMinFlops, with their ordering in `perm`.
  bool factorHalves(const SparseMatrix& lower, Stopwatch& watch, bool always);
#endif

  /// Solves in place for K interleaved right-hand sides stored row-major in y
  /// (y[k*K + c] = column c of pivot k). One sweep over L for all columns.
  template <int K>
  void solvePermuted(double* y) const {
    forwardRange<K>(0, n, y, n, nullptr);
    for (int j = 0; j < n; ++j)
      for (int c = 0; c < K; ++c) y[j * K + c] /= D[j];
    backwardRange<K>(0, n, y);
  }

  /// solvePermuted's sweeps split over `split`, for K right-hand sides
  /// whose column c is B[c·ld …] in the original order: the parts'
  /// subtrees forward (their updates of top rows kept in each part's
  /// buffer), the top, the parts' subtrees backward. The parts run on
  /// OpenMP's threads; which thread runs a part changes nothing, and the
  /// buffers are added in part order, so every run gives the same result.
  /// The subtrees' forward rows are computed as by solvePermuted; the top
  /// rows' forward sums in another order, and the backward sums of blocks
  /// that a subtree's bounds cut in another grouping.
  template <int K>
  void solveSplit(double* B, Eigen::Index ld, Scratch& scratch) const {
    static_assert(K <= 2, "the scratch's y holds two right-hand sides");
    const int parts = split.parts();
    const std::size_t slots = split.top.size() * K;
    // Every row of y is gathered from B before it is read: not zeroed
    // (16 MB a solve at a million rows). The buffers are summed into: zeroed.
    double* const y = scratch.y.get();
    std::vector<double>& buffers = scratch.buffers;
    buffers.assign(slots * parts, 0.0);
#pragma omp parallel
    {
#pragma omp for schedule(dynamic, 1)
      for (int q = 0; q < parts; ++q)
        forwardPart<K>(q, B, ld, y, buffers.data() + q * slots);
#pragma omp single
      solveTop<K>(B, ld, y, buffers.data());
#pragma omp for schedule(dynamic, 1)
      for (int q = 0; q < parts; ++q) backwardPart<K>(q, B, ld, y);
    }
  }

  /// Part q's subtrees: gathered from B, forward, divided by D.
  template <int K>
  void forwardPart(int q, const double* B, Eigen::Index ld, double* y, double* buffer) const {
    for (int r = split.partStart[q]; r < split.partStart[q + 1]; ++r) {
      const auto [first, end] = split.ranges[r];
      for (int k = first; k < end; ++k)
        for (int c = 0; c < K; ++c) y[k * K + c] = B[perm[k] + c * ld];
      // Rows ascend: the subtree's own rows, then its ancestors in the top.
      forwardRange<K>(first, end, y, end, buffer);
      for (int j = first; j < end; ++j)
        for (int c = 0; c < K; ++c) y[j * K + c] /= D[j];
    }
  }

  /// The top: gathered from B less the parts' buffers, forward, divided by
  /// D, backward, scattered back to B.
  template <int K>
  void solveTop(double* B, Eigen::Index ld, double* y, const double* buffers) const {
    const int top = static_cast<int>(split.top.size());
    for (int t = 0; t < top; ++t) {
      const int k = split.top[t];
      for (int c = 0; c < K; ++c) {
        double v = B[perm[k] + c * ld];
        for (int q = 0; q < split.parts(); ++q) v -= buffers[(q * top + t) * K + c];
        y[k * K + c] = v;
      }
    }
    // The top's columns ascend; a block is a run of consecutive ones.
    for (int t = 0; t < top;) {
      const int j = split.top[t];
      int w = 1;
      while (w < kBlock && t + w < top && split.top[t + w] == j + w && sharesRows[j + w]) ++w;
      forwardBlock<K>(j, w, y, n, nullptr);
      t += w;
    }
    for (const int j : split.top)
      for (int c = 0; c < K; ++c) y[j * K + c] /= D[j];
    for (int t = top - 1; t >= 0;) {
      const int j = split.top[t];
      int w = 1;
      while (w < kBlock && t - w >= 0 && split.top[t - w] == j - w && sharesRows[j - w + 1]) ++w;
      backwardBlock<K>(j - w + 1, w, y);
      t -= w;
    }
    for (const int k : split.top)
      for (int c = 0; c < K; ++c) B[perm[k] + c * ld] = y[k * K + c];
  }

  /// Part q's subtrees: backward (their ancestors are solved), scattered to B.
  template <int K>
  void backwardPart(int q, double* B, Eigen::Index ld, double* y) const {
    for (int r = split.partStart[q]; r < split.partStart[q + 1]; ++r) {
      const auto [first, end] = split.ranges[r];
      backwardRange<K>(first, end, y);
      for (int k = first; k < end; ++k)
        for (int c = 0; c < K; ++c) B[perm[k] + c * ld] = y[k * K + c];
    }
  }

  /// The most columns the sweeps take at once: a block is a run of up to
  /// kBlock consecutive columns, each after the first sharing the rows of
  /// the one before it (sharesRows), so that the block's rows below it are
  /// one list and each of their entries of y is read and written once for
  /// the whole block rather than once per column.
  static constexpr int kBlock = 8;

  /// The forward sweep over columns first … end − 1, block by block. Rows
  /// from `limit` on are not in y: their updates are added to `buffer`, at
  /// their top slot.
  template <int K>
  void forwardRange(int first, int end, double* y, int limit, double* buffer) const {
    for (int j = first; j < end;) {
      int w = 1;
      while (w < kBlock && j + w < end && sharesRows[j + w]) ++w;
      forwardBlock<K>(j, w, y, limit, buffer);
      j += w;
    }
  }

  /// The backward sweep over columns end − 1 … first, block by block.
  template <int K>
  void backwardRange(int first, int end, double* y) const {
    for (int j = end - 1; j >= first;) {
      int w = 1;
      while (w < kBlock && j - w >= first && sharesRows[j - w + 1]) ++w;
      backwardBlock<K>(j - w + 1, w, y);
      j -= w;
    }
  }

  /// Calls f(std::integral_constant<int, w>{}) for a block width 1 ≤ w ≤ kBlock.
  template <class F>
  static void withWidth(int w, F&& f) {
    static_assert(kBlock == 8, "one case per block width");
    switch (w) {
      case 1: return f(std::integral_constant<int, 1>{});
      case 2: return f(std::integral_constant<int, 2>{});
      case 3: return f(std::integral_constant<int, 3>{});
      case 4: return f(std::integral_constant<int, 4>{});
      case 5: return f(std::integral_constant<int, 5>{});
      case 6: return f(std::integral_constant<int, 6>{});
      case 7: return f(std::integral_constant<int, 7>{});
      default: return f(std::integral_constant<int, 8>{});
    }
  }

  /// forwardBlockOf for a block of w ≤ kBlock columns.
  template <int K>
  void forwardBlock(int a, int w, double* y, int limit, double* buffer) const {
    withWidth(w, [&](auto W) { forwardBlockOf<K, W()>(a, y, limit, buffer); });
  }

  /// backwardBlockOf for a block of w ≤ kBlock columns.
  template <int K>
  void backwardBlock(int a, int w, double* y) const {
    withWidth(w, [&](auto W) { backwardBlockOf<K, W()>(a, y); });
  }

  /// y −= L(:, j) y_j for the block's columns j = a … a + W − 1 in turn.
  /// Column a + c's first W − 1 − c rows are a + c + 1 … a + W − 1 (the
  /// block's own), its others the block's shared rows below it; each entry
  /// of y gets its columns' updates in column order, as column by column.
  template <int K, int W>
  void forwardBlockOf(int a, double* y, int limit, double* buffer) const {
    static_assert(W >= 1 && W <= kBlock);
    const double* v[W];
    for (int c = 0; c < W; ++c) v[c] = values(a + c);
    for (int c = 0; c + 1 < W; ++c)
      for (int e = 0; c + 1 + e < W; ++e)
        for (int k = 0; k < K; ++k) y[(a + c + 1 + e) * K + k] -= v[c][e] * y[(a + c) * K + k];
    double ya[W][K];
    for (int c = 0; c < W; ++c) {
      v[c] += W - 1 - c;
      for (int k = 0; k < K; ++k) ya[c][k] = y[(a + c) * K + k];
    }
    const int* rows = Li + rowStart[a] + (W - 1);
    const int m = Lp[a + 1] - Lp[a] - (W - 1);
    int e = 0;
    for (; e < m && rows[e] < limit; ++e) {
      double* yi = y + rows[e] * K;
      for (int k = 0; k < K; ++k) {
        double t = yi[k];
        for (int c = 0; c < W; ++c) t -= v[c][e] * ya[c][k];
        yi[k] = t;
      }
    }
    for (; e < m; ++e) {
      double* bi = buffer + split.topSlot[rows[e]] * K;
      for (int k = 0; k < K; ++k) {
        double t = bi[k];
        for (int c = 0; c < W; ++c) t += v[c][e] * ya[c][k];
        bi[k] = t;
      }
    }
  }

  /// y_j −= L(:, j)ᵀ y for the block's columns j = a + W − 1 … a in turn:
  /// each column's sum over the block's shared rows below it first (one
  /// pass over them for all W columns), then over the block's own rows.
  template <int K, int W>
  void backwardBlockOf(int a, double* y) const {
    static_assert(W >= 1 && W <= kBlock);
    const double* v[W];
    for (int c = 0; c < W; ++c) v[c] = values(a + c) + (W - 1 - c);
    const int* rows = Li + rowStart[a] + (W - 1);
    const int m = Lp[a + 1] - Lp[a] - (W - 1);
    double acc[W][K] = {};
    for (int e = 0; e < m; ++e) {
      const double* yi = y + rows[e] * K;
      for (int c = 0; c < W; ++c)
        for (int k = 0; k < K; ++k) acc[c][k] += v[c][e] * yi[k];
    }
    for (int c = W - 1; c >= 0; --c) {
      const double* lx = values(a + c);
      for (int e = 0; c + 1 + e < W; ++e)
        for (int k = 0; k < K; ++k) acc[c][k] += lx[e] * y[(a + c + 1 + e) * K + k];
      for (int k = 0; k < K; ++k) y[(a + c) * K + k] -= acc[c][k];
    }
  }
};

void SpdSolver::Impl::factorSimplicial(const SparseMatrix& lower, Stopwatch& watch) {
  if (perm.empty()) {
#ifdef DEFORM_HAVE_CHOLMOD
    perm = cholmodOrdering(lower, ordering);
#endif
    if (perm.empty()) {
      perm = eigenOrdering(lower);
      ordering = "eigen-amd";
    }
    timings.ordering = watch.lap();
  }
  SparseMatrix upper = permutedUpper(lower, perm);
  timings.permute = watch.lap();

  ldlt.analyzePattern(upper);
  if (!isPostordered(ldlt.parent(), n)) {
    // CHOLMOD postorders its orderings; Eigen's AMD may not. A postorder of
    // the elimination tree keeps the fill and makes the subtrees contiguous.
    const std::vector<int> post = postorder(ldlt.parent(), n);
    std::vector<int> reordered(n);
    for (int k = 0; k < n; ++k) reordered[k] = perm[post[k]];
    perm = std::move(reordered);
    upper = permutedUpper(lower, perm);
    ldlt.analyzePattern(upper);
  }
  ldlt.adviseFactorHugePages();
  timings.symbolic = watch.lap();
  ldlt.factorize(upper);
  timings.numeric = watch.lap();
  if (ldlt.info() != Eigen::Success) throw NumericalFailure("the sparse LDLᵀ factorization failed");
  const SparseMatrix& L = ldlt.matrixL().nestedExpression();
  Lp = L.outerIndexPtr();
  Li = L.innerIndexPtr();
  oneValueArray(L.valuePtr());
  nonZeros = static_cast<long>(L.nonZeros());
  D = ldlt.diagonal().data();
  parent = ldlt.parent();
  splittable = true;
}

#ifdef DEFORM_HAVE_CHOLMOD
namespace {

/// A huge-page-advised array of n default-initialised (unwritten) elements.
template <class T>
std::unique_ptr<T[]> hugeArray(std::size_t n) {
  std::unique_ptr<T[]> array(new T[std::max<std::size_t>(n, 1)]);
  adviseHugePages(array.get(), n * sizeof(T));
  return array;
}

/// True when every column's rows ascend and each is an ancestor of the
/// column in the tree `parent`, whose columns are in postorder (so that i
/// is an ancestor of j < i exactly when i's subtree starts at or before j):
/// what the subtree split needs of a factor's structure (the sequential
/// sweeps need neither). O(nnz).
bool rowsAreAscendingAncestors(const int* Lp, const int* Li, const int* parent, int n) {
  std::vector<int> first(n);
  for (int j = 0; j < n; ++j) first[j] = j;
  for (int j = 0; j < n; ++j)
    if (const int p = parent[j]; p >= 0) first[p] = std::min(first[p], first[j]);
  for (int j = 0; j < n; ++j)
    for (int q = Lp[j]; q < Lp[j + 1]; ++q)
      if (Li[q] <= (q > Lp[j] ? Li[q - 1] : j) || first[Li[q]] > j) return false;
  return true;
}

/// A CHOLMOD supernodal LLᵀ factor as the LDLᵀ the solves sweep. Supernode
/// s holds columns super[s] … super[s+1]−1 as one dense block, column-major,
/// of height(s) rows (rowsOf(s), the supernode's own columns first,
/// ascending). Column j = super[s] + c of LLᵀ has its diagonal at row c of
/// the block and its strict lower part below; in LDLᵀ, D_j = l_jj² and
/// L(:, j) = l(:, j) / l_jj. The explicit zeros (of relaxed supernodes, and
/// of cancellation, frequent on regular meshes) are left out: they would
/// cost every solve time. The tree is the supernodal structure's: within a
/// supernode each column's parent is the next, the last one's is the first
/// row below the block; every entry's row is an ancestor of its column in it.
struct Supernodes {
  explicit Supernodes(const cholmod_factor* F)
      : count(static_cast<int>(F->nsuper)), super(static_cast<const int*>(F->super)),
        pi(static_cast<const int*>(F->pi)), px(static_cast<const int*>(F->px)),
        rows(static_cast<const int*>(F->s)), x(static_cast<double*>(F->x)) {}
  int columns(int s) const { return super[s + 1] - super[s]; }
  int height(int s) const { return pi[s + 1] - pi[s]; }
  const int* rowsOf(int s) const { return rows + pi[s]; }
  double* column(int s, int c) const { return x + px[s] + static_cast<long>(c) * height(s); }

  /// For the columns j < end: count[j] = its entries below the diagonal that
  /// are not zero, parent[j] = its parent in the tree (−1 at a root), in the
  /// factor's own numbering. Parallel over supernodes.
  void countColumns(int end, int* countOut, int* parent) const {
#pragma omp parallel for schedule(dynamic, 256)
    for (int s = 0; s < count; ++s) {
      const int h = height(s);
      for (int c = 0; c < columns(s) && super[s] + c < end; ++c) {
        const double* values = column(s, c);
        int nonZero = 0;
        for (int r = c + 1; r < h; ++r) nonZero += values[r] != 0.0;
        countOut[super[s] + c] = nonZero;
        parent[super[s] + c] = c + 1 < h ? rowsOf(s)[c + 1] : -1;
      }
    }
  }

  /// Rewrites the columns j < end as LDLᵀ: D[j], and column j's rows (by
  /// `row`, from the factor's numbering to the solver's) at Li[Lp[j] …];
  /// the values compacted in place at the front of x (every value is
  /// written at or before where it was read, so none is overwritten before
  /// it is read), in column order. Returns the number of values kept.
  template <class RowMap>
  long rewriteColumns(int end, const int* Lp, RowMap row, int* Li, double* D) const {
    long kept = 0;
    for (int s = 0; s < count && super[s] < end; ++s) {
      const int h = height(s);
      const int* rowList = rowsOf(s);
      for (int c = 0; c < columns(s) && super[s] + c < end; ++c) {
        const int j = super[s] + c;
        const double* values = column(s, c);
        const double diagonal = values[c];
        D[j] = diagonal * diagonal;
        int p = Lp[j];
        for (int r = c + 1; r < h; ++r)
          if (const double value = values[r]; value != 0.0) {
            Li[p++] = row(rowList[r]);
            x[kept++] = value / diagonal;
          }
      }
    }
    return kept;
  }

  const int count;
  const int *super, *pi, *px, *rows;
  double* x;
};

/// CHOLMOD's value array of F, which rewriteColumns compacted to its first
/// `kept` values, taken from F and its unused tail given back (a shrinking
/// realloc of a large block remaps it, without a copy).
std::unique_ptr<double, SuiteSparseFree> keepValues(cholmod_factor* F, long kept) {
  int shrunk = 0;
  void* values = SuiteSparse_realloc(static_cast<std::size_t>(std::max<long>(kept, 1)), F->xsize,
                                     sizeof(double), F->x, &shrunk);
  F->x = nullptr;  // x itself when it could not shrink
  return std::unique_ptr<double, SuiteSparseFree>(static_cast<double*>(values));
}

}  // namespace

bool SpdSolver::Impl::factorSupernodal(const SparseMatrix& lower, Stopwatch& watch, bool always) {
  cholmod_common common;
  cholmod_start(&common);
  common.print = 0;  // failures are thrown, not printed
  common.supernodal = CHOLMOD_SUPERNODAL;
  cholmod_sparse A = cholmodView(lower);
  cholmod_factor* F = cholmod_analyze(&A, &common);
  const auto fail = [&](const std::string& what) {
    if (F) cholmod_free_factor(&F, &common);
    cholmod_finish(&common);
    throw NumericalFailure(what);
  };
  if (!F) fail("the sparse factorization's analysis failed");
  timings.ordering = watch.lap();
  perm.assign(static_cast<const int*>(F->Perm), static_cast<const int*>(F->Perm) + n);
  ordering = cholmodOrderingName(F->ordering);
  if (!always && common.fl < kSupernodalMinFlops) {
    cholmod_free_factor(&F, &common);
    cholmod_finish(&common);
    return false;
  }
  cholmod_factorize(&A, F, &common);
  timings.numeric = watch.lap();
  if (common.status == CHOLMOD_NOT_POSDEF || F->minor < F->n)
    fail("the system matrix is not positive definite (pivot " + std::to_string(F->minor) + ")");
  if (common.status < CHOLMOD_OK || !F->is_super) fail("the sparse LLᵀ factorization failed");
  method = Factorization::Supernodal;

  const Supernodes supernodes(F);
  ownLp = hugeArray<int>(static_cast<std::size_t>(n) + 1);
  ownParent = hugeArray<int>(n);
  supernodes.countColumns(n, ownLp.get() + 1, ownParent.get());
  long total = 0;
  ownLp[0] = 0;
  for (int j = 0; j < n; ++j) {
    total += ownLp[j + 1];
    if (total > std::numeric_limits<int>::max()) fail("the factor is too large");
    ownLp[j + 1] = static_cast<int>(total);
  }
  nonZeros = total;
  ownLi = hugeArray<int>(nonZeros);
  ownD = hugeArray<double>(n);
  const long kept = supernodes.rewriteColumns(n, ownLp.get(), [](int row) { return row; },
                                              ownLi.get(), ownD.get());
  ownLx = keepValues(F, kept);
  cholmod_free_factor(&F, &common);
  cholmod_finish(&common);
  Lp = ownLp.get();
  Li = ownLi.get();
  oneValueArray(ownLx.get());
  D = ownD.get();
  parent = ownParent.get();
  // (Otherwise solves are sequential, which any structure allows.)
  splittable = isPostordered(parent, n) && rowsAreAscendingAncestors(Lp, Li, parent, n);
  return true;
}
#endif

#ifdef DEFORM_HAVE_CHOLMOD
namespace {

/// One half of a bisected matrix, with the separator: the rows and columns
/// of `order` (the half's own pivots in CHOLMOD's AMD order, then the
/// separator's), CHOLMOD's analysis and supernodal factor of that block,
/// and what the whole factor takes from it.
struct HalfFactor {
  std::vector<int> order;
  /// The half's own pivots: order's first `own`.
  int own = 0;
  /// The block's lower triangle in `order`.
  SparseMatrix lower;
  cholmod_common common{};
  cholmod_factor* factor = nullptr;
  bool started = false;
  double flops = 0;
  /// The factor's separator block, dense (lower triangle): G Gᵀ is the
  /// separator's block less this half's update of it.
  Eigen::MatrixXd separatorBlock;
  /// The half's columns: entries below the diagonal that are not zero, and
  /// the parent in the supernodal tree in the block's numbering (−1 at a root).
  std::vector<int> count, parent;
  std::string failure;

  HalfFactor() = default;
  HalfFactor(const HalfFactor&) = delete;
  HalfFactor& operator=(const HalfFactor&) = delete;
  ~HalfFactor() {
    if (!started) return;
    if (factor) cholmod_free_factor(&factor, &common);
    cholmod_finish(&common);
  }
};

/// Orders the half `vertices` (ascending) by AMD and builds its block with
/// the separator, then analyses it supernodally in that order. `position`
/// holds each vertex's index in its own list (half or separator) and `side`
/// its list (0, 1: a half; 2: the separator); this half's entries of
/// `position` are overwritten with the block's numbering.
void analyzeHalf(const SymmetricRows& rows, const std::vector<int>& vertices,
                 const std::vector<int>& separator, const std::vector<char>& side, int q,
                 std::vector<int>& position, HalfFactor& half) {
  cholmod_start(&half.common);
  half.started = true;
  cholmod_common& common = half.common;
  common.print = 0;
  const int own = static_cast<int>(vertices.size()), ns = static_cast<int>(separator.size());
  half.own = own;
  // The half's own block, in ascending vertex order, for its ordering.
  {
    SparseMatrix block(own, own);
    std::vector<int> starts(static_cast<std::size_t>(own) + 1, 0);
    for (int c = 0; c < own; ++c) {
      const int v = vertices[c];
      starts[c + 1] = starts[c] + 1;
      for (int p = rows.start[v]; p < rows.start[v + 1]; ++p)
        if (const int u = rows.column[p]; u > v && side[u] == q) ++starts[c + 1];
    }
    block.resizeNonZeros(starts[own]);
    std::copy(starts.begin(), starts.end(), block.outerIndexPtr());
    int k = 0;
    for (int c = 0; c < own; ++c) {
      const int v = vertices[c];
      block.innerIndexPtr()[k] = c;
      block.valuePtr()[k++] = rows.diagonal[v];
      for (int p = rows.start[v]; p < rows.start[v + 1]; ++p)
        if (const int u = rows.column[p]; u > v && side[u] == q) {
          block.innerIndexPtr()[k] = position[u];
          block.valuePtr()[k++] = rows.value[p];
        }
    }
    common.supernodal = CHOLMOD_SIMPLICIAL;  // the ordering only
    common.nmethods = 1;
    common.method[0].ordering = CHOLMOD_AMD;
    cholmod_sparse A = cholmodView(block);
    cholmod_factor* F = cholmod_analyze(&A, &common);
    if (!F) {
      half.failure = "the sparse factorization's analysis failed";
      return;
    }
    const int* perm = static_cast<const int*>(F->Perm);
    half.order.resize(static_cast<std::size_t>(own) + ns);
    for (int k2 = 0; k2 < own; ++k2) half.order[k2] = vertices[perm[k2]];
    cholmod_free_factor(&F, &common);
  }
  std::copy(separator.begin(), separator.end(), half.order.begin() + own);
  for (int c = 0; c < own; ++c) position[half.order[c]] = c;
  const auto at = [&](int u) { return side[u] == 2 ? own + position[u] : position[u]; };
  // The block with the separator, lower triangle in `order`: column c's
  // entries in rows after c, from the half and the separator.
  const int nb = own + ns;
  SparseMatrix& block = half.lower;
  block.resize(nb, nb);
  std::vector<int> starts(static_cast<std::size_t>(nb) + 1, 0);
  for (int c = 0; c < nb; ++c) {
    const int v = half.order[c];
    starts[c + 1] = starts[c] + 1;
    for (int p = rows.start[v]; p < rows.start[v + 1]; ++p)
      if (const int u = rows.column[p]; (side[u] == q || side[u] == 2) && at(u) > c)
        ++starts[c + 1];
  }
  block.resizeNonZeros(starts[nb]);
  std::copy(starts.begin(), starts.end(), block.outerIndexPtr());
  for (int c = 0; c < nb; ++c) {
    const int v = half.order[c];
    int* index = block.innerIndexPtr() + starts[c];
    double* value = block.valuePtr() + starts[c];
    index[0] = c;
    value[0] = rows.diagonal[v];
    int k = 1;
    for (int p = rows.start[v]; p < rows.start[v + 1]; ++p) {
      const int u = rows.column[p];
      if ((side[u] != q && side[u] != 2) || at(u) <= c) continue;
      // Insertion by row: a column has a handful of entries.
      int i = k++;
      for (; i > 1 && index[i - 1] > at(u); --i) {
        index[i] = index[i - 1];
        value[i] = value[i - 1];
      }
      index[i] = at(u);
      value[i] = rows.value[p];
    }
  }
  // Supernodal, in this order as it stands (already postordered within
  // the half; the separator must stay last).
  common.supernodal = CHOLMOD_SUPERNODAL;
  common.method[0].ordering = CHOLMOD_NATURAL;
  common.postorder = 0;
  cholmod_sparse A = cholmodView(block);
  half.factor = cholmod_analyze(&A, &common);
  if (!half.factor) {
    half.failure = "the sparse factorization's analysis failed";
    return;
  }
  half.flops = common.fl;
}

/// Factors the analysed half and reads off its columns' counts and tree and
/// its separator block.
void factorHalf(HalfFactor& half) {
  cholmod_common& common = half.common;
  cholmod_sparse A = cholmodView(half.lower);
  cholmod_factorize(&A, half.factor, &common);
  cholmod_factor* F = half.factor;
  if (common.status == CHOLMOD_NOT_POSDEF || F->minor < F->n) {
    half.failure = "the system matrix is not positive definite";
    return;
  }
  if (common.status < CHOLMOD_OK || !F->is_super) {
    half.failure = "the sparse LLᵀ factorization failed";
    return;
  }
  const int own = half.own, ns = static_cast<int>(half.order.size()) - own;
  const Supernodes supernodes(F);
  half.count.assign(own, 0);
  half.parent.assign(own, -1);
  supernodes.countColumns(own, half.count.data(), half.parent.data());
  half.separatorBlock = Eigen::MatrixXd::Zero(ns, ns);
  for (int s = 0; s < supernodes.count; ++s)
    for (int c = 0; c < supernodes.columns(s); ++c)
      if (const int j = supernodes.super[s] + c; j >= own) {
        const double* values = supernodes.column(s, c);
        for (int r = c; r < supernodes.height(s); ++r)
          half.separatorBlock(supernodes.rowsOf(s)[r] - own, j - own) = values[r];
      }
}

}  // namespace

bool SpdSolver::Impl::factorHalves(const SparseMatrix& lower, Stopwatch& watch, bool always) {
  const SymmetricRows rows = symmetricRows(lower);
  const GraphBisection bisection = bisectGraph(rows);
  const std::vector<int>& separator = bisection.separator;
  const int ns = static_cast<int>(separator.size());
  if (bisection.halves[0].empty() || bisection.halves[1].empty() || ns > kHalvesMaxSeparator)
    return false;
  std::vector<char> side(n, 2);
  std::vector<int> position(n);
  for (int q = 0; q < 2; ++q)
    for (std::size_t k = 0; k < bisection.halves[q].size(); ++k) {
      side[bisection.halves[q][k]] = static_cast<char>(q);
      position[bisection.halves[q][k]] = static_cast<int>(k);
    }
  for (int t = 0; t < ns; ++t) position[separator[t]] = t;

  // Each half on a thread of its own; CHOLMOD's own OpenMP teams, nested
  // in this region, run serially, and BLAS runs on the calling thread.
  const int threads = std::min(2, omp_get_max_threads());
  const int blasThreads = openblas_get_num_threads ? openblas_get_num_threads() : 0;
  if (openblas_set_num_threads) openblas_set_num_threads(1);
  struct RestoreBlas {
    int threads;
    ~RestoreBlas() {
      if (openblas_set_num_threads && threads > 0) openblas_set_num_threads(threads);
    }
  } restore{blasThreads};
  HalfFactor halves[2];
  // (Nothing may leave an OpenMP region by an exception.)
#pragma omp parallel for num_threads(threads) schedule(static, 1)
  for (int q = 0; q < 2; ++q) try {
      analyzeHalf(rows, bisection.halves[q], separator, side, q, position, halves[q]);
    } catch (const std::exception& e) {
      halves[q].failure = std::string("the sparse factorization's analysis failed: ") + e.what();
    }
  for (const HalfFactor& half : halves)
    if (!half.failure.empty()) throw NumericalFailure(half.failure);
  const int n0 = halves[0].own, n1 = halves[1].own;
  const double flops = halves[0].flops + halves[1].flops;
  const double separatorFlops = static_cast<double>(ns) * ns * ns / 3;
  if (separatorFlops > kHalvesMaxSeparatorShare * flops) return false;
  ordering = "bisection+cholmod-amd";
  timings.ordering = watch.lap();
  if (!always && flops < kHalvesMinFlops) {
    // The ordering, as the simplicial factorization takes it.
    perm.assign(halves[0].order.begin(), halves[0].order.begin() + n0);
    perm.insert(perm.end(), halves[1].order.begin(), halves[1].order.begin() + n1);
    perm.insert(perm.end(), separator.begin(), separator.end());
    return false;
  }

#pragma omp parallel for num_threads(threads) schedule(static, 1)
  for (int q = 0; q < 2; ++q) try {
      factorHalf(halves[q]);
    } catch (const std::exception& e) {
      halves[q].failure = std::string("the sparse factorization failed: ") + e.what();
    }
  for (const HalfFactor& half : halves)
    if (!half.failure.empty()) throw NumericalFailure(half.failure);
  // The separator's block: A_ss less both halves' updates, where each
  // half's factor left G Gᵀ = A_ss − its update.
  Eigen::MatrixXd schur = Eigen::MatrixXd::Zero(ns, ns);
  for (int t = 0; t < ns; ++t) {
    const int v = separator[t];
    schur(t, t) = -rows.diagonal[v];
    for (int p = rows.start[v]; p < rows.start[v + 1]; ++p)
      if (const int u = rows.column[p]; side[u] == 2 && position[u] > t)
        schur(position[u], t) = -rows.value[p];
  }
  for (const HalfFactor& half : halves)
    schur.selfadjointView<Eigen::Lower>().rankUpdate(half.separatorBlock);
  const Eigen::LLT<Eigen::MatrixXd, Eigen::Lower> top(schur);
  if (top.info() != Eigen::Success)
    throw NumericalFailure("the system matrix is not positive definite");
  const Eigen::MatrixXd& G = top.matrixLLT();
  timings.numeric = watch.lap();
  method = Factorization::Supernodal;

  // The whole factor, numbered half 0, half 1, separator, and its tree:
  // the halves' supernodal trees with their roots under the separator's
  // first column, and the separator as a chain (its block is dense). Every
  // entry's row is then an ancestor of its column, and with each half in a
  // postorder of its own tree the whole is in a postorder of this one.
  const int offset[2] = {0, n0};
  const int top0 = n0 + n1;
  perm.resize(n);
  ownLp = hugeArray<int>(static_cast<std::size_t>(n) + 1);
  ownParent = hugeArray<int>(n);
  ownD = hugeArray<double>(n);
  int* parent_ = ownParent.get();
  int* Lp_ = ownLp.get();
  long total = 0;
  for (int q = 0; q < 2; ++q) {
    const HalfFactor& half = halves[q];
    for (int j = 0; j < half.own; ++j) {
      const int k = offset[q] + j, p = half.parent[j];
      perm[k] = half.order[j];
      parent_[k] = p >= 0 && p < half.own ? offset[q] + p : ns > 0 ? top0 : -1;
      Lp_[k] = static_cast<int>(total);
      total += half.count[j];
    }
  }
  for (int t = 0; t < ns; ++t) {
    const int k = top0 + t;
    perm[k] = separator[t];
    parent_[k] = t + 1 < ns ? k + 1 : -1;
    Lp_[k] = static_cast<int>(std::min<long>(total, std::numeric_limits<int>::max()));
    for (int r = t + 1; r < ns; ++r) total += G(r, t) != 0.0;
  }
  if (total > std::numeric_limits<int>::max()) throw NumericalFailure("the factor is too large");
  Lp_[n] = static_cast<int>(total);
  nonZeros = total;
  ownLi = hugeArray<int>(total);
  ownSeparatorValues = hugeArray<double>(total - Lp_[top0]);
  int* Li_ = ownLi.get();
  double* D_ = ownD.get();
  // The separator's columns: LLᵀ's G as LDLᵀ.
  for (int t = 0; t < ns; ++t) {
    const int k = top0 + t;
    const double diagonal = G(t, t);
    D_[k] = diagonal * diagonal;
    int p = Lp_[k];
    for (int r = t + 1; r < ns; ++r)
      if (const double value = G(r, t); value != 0.0) {
        Li_[p] = top0 + r;
        ownSeparatorValues[p - Lp_[top0]] = value / diagonal;
        ++p;
      }
  }
  // The halves' columns, each half on its own thread, rewritten as
  // factorSupernodal rewrites one factor (their values staying in CHOLMOD's
  // arrays).
#pragma omp parallel for num_threads(threads) schedule(static, 1)
  for (int q = 0; q < 2; ++q) {
    HalfFactor& half = halves[q];
    const auto global = [&](int row) {
      return row < half.own ? offset[q] + row : top0 + row - half.own;
    };
    const long kept = Supernodes(half.factor).rewriteColumns(half.own, Lp_ + offset[q], global,
                                                             Li_, D_ + offset[q]);
    ownHalfValues[q] = keepValues(half.factor, kept);
  }
  Lp = Lp_;
  Li = Li_;
  D = D_;
  parent = parent_;
  segmentColumn[1] = n0;
  segmentColumn[2] = top0;
  segmentValues[0] = ownHalfValues[0].get();
  segmentValues[1] = ownHalfValues[1].get();
  segmentValues[2] = ownSeparatorValues.get();
  splittable = isPostordered(parent, n) && rowsAreAscendingAncestors(Lp, Li, parent, n);
  return true;
}
#endif

SpdSolver::SpdSolver(const Eigen::Ref<const SparseMatrix>& A, Factorization method)
    : impl_(std::make_unique<Impl>()) {
  if (A.rows() != A.cols()) throw InvalidInput("the system matrix is not square");
  Impl& s = *impl_;
  s.n = static_cast<int>(A.rows());
  if (s.n == 0) return;
  Stopwatch watch;
  const SparseMatrix lower = lowerTriangle(A);
  s.timings.lower = watch.lap();
#ifdef DEFORM_HAVE_CHOLMOD
  const bool always = method == Factorization::Supernodal;
  const bool automatic = method == Factorization::Automatic;
  bool factored = false;
  if ((always && s.n >= kHalvesMinRows) || (automatic && s.n >= kHalvesAutomaticMinRows)) {
    factored = s.factorHalves(lower, watch, always);
    // Below the flop threshold, the halves' ordering stays in perm.
    if (!factored && !s.perm.empty()) {
      s.factorSimplicial(lower, watch);
      factored = true;
    }
  }
  if (!factored) {
    const bool supernodal = always || (automatic && s.n >= kSupernodalMinRows);
    if (!supernodal || !s.factorSupernodal(lower, watch, always)) s.factorSimplicial(lower, watch);
  }
#else
  (void)method;
  s.factorSimplicial(lower, watch);
#endif
  // A pivot at rounding level relative to the matrix means a singular matrix.
  const double tiny = 1e-13 * lower.diagonal().cwiseAbs().maxCoeff();
  for (int k = 0; k < s.n; ++k)
    if (!(s.D[k] > tiny))
      throw NumericalFailure("the system matrix is not positive definite (pivot " +
                             std::to_string(k) + ")");
  s.shareRowLists();
  if (s.splittable) {
    s.split = splitSubtrees(s.parent, s.Lp, s.n);
    if (s.nonZeros >= kSplitMinNonZeros && s.split.twoThreadShare <= kSplitMaxShare)
      s.automatic = SolveSchedule::Subtrees;
  }
  s.timings.keep = watch.lap();
}

SpdSolver::~SpdSolver() = default;

int SpdSolver::size() const { return impl_->n; }
long SpdSolver::factorNonZeros() const { return impl_->nonZeros; }
std::string SpdSolver::ordering() const { return impl_->ordering; }
Factorization SpdSolver::factorization() const { return impl_->method; }
std::string SpdSolver::name() const {
  return impl_->ordering +
         (impl_->method == Factorization::Supernodal ? "+supernodal-ldlt" : "+ldlt");
}
const SpdTimings& SpdSolver::timings() const { return impl_->timings; }

SolveSchedule SpdSolver::automaticSchedule() const { return impl_->automatic; }

void SpdSolver::solveInPlace(Eigen::MatrixX2d& B) const {
  solveInPlace(B, SolveSchedule::Automatic);
}

void SpdSolver::solveInPlace(Eigen::MatrixX2d& B, SolveSchedule schedule) const {
  const Impl& s = *impl_;
  if (B.rows() != s.n) throw InvalidInput("right-hand side has the wrong number of rows");
  if (s.n == 0) return;
  if (schedule == SolveSchedule::Automatic) schedule = s.automatic;
  const auto scratch = s.leaseScratch();
  if (schedule == SolveSchedule::Subtrees && s.splittable) {
    s.solveSplit<2>(B.data(), B.rows(), *scratch);
    return;
  }
  // Every row of y is gathered from B first: not zeroed.
  double* const y = scratch->y.get();
  for (int k = 0; k < s.n; ++k) {
    y[2 * k] = B(s.perm[k], 0);
    y[2 * k + 1] = B(s.perm[k], 1);
  }
  s.solvePermuted<2>(y);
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

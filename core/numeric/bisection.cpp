#include "core/numeric/bisection.h"

#include <algorithm>

namespace deform {

SymmetricRows symmetricRows(const Eigen::SparseMatrix<double>& lower) {
  const int n = static_cast<int>(lower.cols());
  SymmetricRows rows;
  rows.diagonal.assign(n, 0.0);
  rows.start.assign(static_cast<std::size_t>(n) + 1, 0);
  for (int col = 0; col < n; ++col)
    for (Eigen::SparseMatrix<double>::InnerIterator it(lower, col); it; ++it)
      if (it.row() > col) {
        ++rows.start[it.row() + 1];
        ++rows.start[col + 1];
      }
  for (int i = 0; i < n; ++i) rows.start[i + 1] += rows.start[i];
  rows.column.resize(rows.start[n]);
  rows.value.resize(rows.start[n]);
  std::vector<int> fill(rows.start.begin(), rows.start.end() - 1);
  // Column by column: row i receives its columns j < i in ascending order
  // (from column j's entries), then its columns j > i (its own column).
  for (int col = 0; col < n; ++col)
    for (Eigen::SparseMatrix<double>::InnerIterator it(lower, col); it; ++it) {
      const int row = static_cast<int>(it.row());
      if (row == col) {
        rows.diagonal[col] = it.value();
      } else if (row > col) {
        rows.column[fill[row]] = col;
        rows.value[fill[row]++] = it.value();
      }
    }
  for (int col = 0; col < n; ++col)
    for (Eigen::SparseMatrix<double>::InnerIterator it(lower, col); it; ++it)
      if (const int row = static_cast<int>(it.row()); row > col) {
        rows.column[fill[col]] = row;
        rows.value[fill[col]++] = it.value();
      }
  return rows;
}

namespace {

/// Breadth-first search of `from`'s component: appends it to `queue` in
/// search order and sets `level` (which must be −1 on the component).
void search(const SymmetricRows& graph, int from, std::vector<int>& level,
            std::vector<int>& queue) {
  std::size_t head = queue.size();
  queue.push_back(from);
  level[from] = 0;
  for (; head < queue.size(); ++head) {
    const int v = queue[head];
    for (int p = graph.start[v]; p < graph.start[v + 1]; ++p)
      if (const int u = graph.column[p]; level[u] < 0) {
        level[u] = level[v] + 1;
        queue.push_back(u);
      }
  }
}

}  // namespace

GraphBisection bisectGraph(const SymmetricRows& graph) {
  const int n = graph.size();
  GraphBisection bisection;
  if (n == 0) return bisection;
  std::vector<int> level(n, -1), order, scratch;
  order.reserve(n);
  // The components, each from a pseudo-peripheral vertex; `order` lists
  // them one after the other, each by levels.
  for (int v = 0; v < n; ++v) {
    if (level[v] >= 0) continue;
    scratch.clear();
    search(graph, v, level, scratch);
    for (const int u : scratch) level[u] = -1;
    search(graph, scratch.back(), level, order);
  }
  // The middle vertex's level set, a contiguous range of `order`.
  const std::size_t middle = static_cast<std::size_t>(n) / 2;
  const int cut = level[order[middle]];
  std::size_t first = middle, end = middle + 1;
  // Within a component the levels ascend from its first vertex, the only
  // one at level 0: a level set above 0 stops at the component's ends by
  // itself, and level 0 is one vertex.
  if (cut > 0) {
    while (level[order[first - 1]] == cut) --first;
    while (end < order.size() && level[order[end]] == cut) ++end;
  }
  bisection.halves[0].assign(order.begin(), order.begin() + static_cast<std::ptrdiff_t>(first));
  bisection.separator.assign(order.begin() + static_cast<std::ptrdiff_t>(first),
                             order.begin() + static_cast<std::ptrdiff_t>(end));
  bisection.halves[1].assign(order.begin() + static_cast<std::ptrdiff_t>(end), order.end());
  for (std::vector<int>* list : {&bisection.halves[0], &bisection.halves[1], &bisection.separator})
    std::sort(list->begin(), list->end());
  return bisection;
}

}  // namespace deform

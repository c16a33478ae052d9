#include "bench/precompute_table.h"

#include <cmath>
#include <cstdio>
#include <functional>

#include "bench/bench_support.h"

namespace deform::bench {
namespace {

std::string formatShare(double part, double total) {
  if (!(total > 0) || !std::isfinite(part)) return "–";
  char text[32];
  std::snprintf(text, sizeof text, "%.1f%%", 100 * part / total);
  return text;
}

}  // namespace

double factorizationMs(const PrecomputeTimings& phases) {
  double sum = 0;
  for (const PrecomputePhase& phase : kPrecomputePhases)
    if (phase.factorization) sum += phaseMs(phase, phases);
  return sum;
}

std::string precomputeTable(const std::vector<const SolverMeasurements*>& sizes) {
  std::vector<std::string> header = {"phase"};
  for (const SolverMeasurements* m : sizes) {
    header.push_back("ms at " + formatCount(m->vertices));
    header.push_back("share");
  }
  Table table(header);
  // A row of ms and shares, the value of each size given by `ms`.
  const auto addRow = [&](const std::string& label,
                          const std::function<double(const SolverMeasurements&)>& ms) {
    std::vector<std::string> cells = {label};
    for (const SolverMeasurements* m : sizes) {
      cells.push_back(formatMs(ms(*m)));
      cells.push_back(formatShare(ms(*m), m->precomputePhases.total));
    }
    table.addRow(std::move(cells));
  };
  const auto addRatio = [&](const std::string& label,
                            const std::function<double(const SolverMeasurements&)>& ratio) {
    std::vector<std::string> cells = {label};
    for (const SolverMeasurements* m : sizes) {
      cells.push_back(formatRatio(ratio(*m)));
      cells.push_back("");
    }
    table.addRow(std::move(cells));
  };
  for (const PrecomputePhase& phase : kPrecomputePhases)
    addRow(phase.name,
           [&phase](const SolverMeasurements& m) { return phaseMs(phase, m.precomputePhases); });
  addRow("**total (ArapDeformer constructor)**",
         [](const SolverMeasurements& m) { return m.precomputePhases.total; });
  addRow("factorization alone (ordering + symbolic + numeric)",
         [](const SolverMeasurements& m) { return factorizationMs(m.precomputePhases); });
  addRow("Eigen SimplicialLDLT compute, same block (reference)",
         [](const SolverMeasurements& m) { return m.eigenFactorMs; });
  addRatio("total / factorization alone", [](const SolverMeasurements& m) {
    return m.precomputePhases.total / factorizationMs(m.precomputePhases);
  });
  addRatio("total / Eigen SimplicialLDLT compute",
           [](const SolverMeasurements& m) { return m.precomputePhases.total / m.eigenFactorMs; });
  return table.toMarkdown();
}

}  // namespace deform::bench

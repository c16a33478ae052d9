/// deform-bench: the ARAP benchmark on the bars of core/mesh/shapes.h (left column
/// held, right column swung 90°). Per bar size it measures precomputation,
/// per-iteration cost against one Eigen SimplicialLDLT back-substitution,
/// energies and time to converge for each iteration scheme, deform calls over
/// HTTP (JSON and binary) and, when built with CGAL, CGAL's ARAP; and prints
/// it all as one markdown table with one column per size and the targets.
///
/// A second table breaks the precomputation down by phase.
///
///   deform-bench [--sizes 16,50,158] [--large] [--repeats 5]
///                [--server PATH] [--no-http] [--precompute]

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <iostream>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "bench/bar_problem.h"
#include "bench/bench_support.h"
#include "bench/http_bench.h"
#include "bench/precompute_table.h"
#include "bench/solver_bench.h"
#include "core/methods/arap.h"

#ifdef DEFORM_BENCH_HAVE_CGAL
#include "bench/cgal_bench.h"
#endif

namespace deform::bench {
namespace {

/// Bar rows measured by default: 976, 9,850 and 99,382 vertices.
const std::vector<int> kDefaultSizes = {16, 50, 158};
/// 401,005 vertices: only with --large or an explicit --sizes.
constexpr int kLargeSize = 317;
constexpr int kDefaultRepeats = 5;
/// Iterations of one timed deform call over HTTP.
constexpr int kHttpIterations = 10;
/// Iterations after which the energy is reported.
constexpr int kEnergyCheckpoints[] = {1, 10, 50, 200};

constexpr const char* kUsage =
    "usage: deform-bench [--sizes 16,50,158] [--large] [--repeats N] [--server PATH] [--no-http]\n"
    "                    [--precompute]\n"
    "  --sizes LIST    bar rows ny (vertices = ny·(4(ny−1)+1)); default 16,50,158\n"
    "  --large         add ny = 317 (401,005 vertices)\n"
    "  --repeats N     repeats of each timing, medians reported; default 5\n"
    "  --server PATH   deform-server binary; default ../server/deform-server next to this one\n"
    "  --no-http       skip the HTTP round trips\n"
    "  --precompute    only the precomputation and its breakdown by phase\n";

struct BenchOptions {
  std::vector<int> sizes = kDefaultSizes;
  int repeats = kDefaultRepeats;
  std::filesystem::path server;
  bool http = true;
  bool precomputeOnly = false;
};

BenchOptions parseArguments(int argc, char** argv) {
  BenchOptions options;
  options.server = defaultServerPath();
  bool large = false;
  parseFlags(argc, argv,
             {listFlag("--sizes", options.sizes, 2),
              switchFlag("--large", large),
              positiveFlag("--repeats", options.repeats),
              {"--server", [&](const std::string& path) { options.server = path; }},
              {"--no-http", [&] { options.http = false; }},
              switchFlag("--precompute", options.precomputeOnly)});
  if (large &&
      std::find(options.sizes.begin(), options.sizes.end(), kLargeSize) == options.sizes.end())
    options.sizes.push_back(kLargeSize);
  return options;
}

/// Everything measured on one bar.
struct SizeResult {
  SolverMeasurements solver;
  std::optional<HttpMeasurements> http;
  std::string httpNote;  // why there is no HTTP figure
#ifdef DEFORM_BENCH_HAVE_CGAL
  std::optional<CgalMeasurements> cgal;
  /// Our elements energy of CGAL's pose.
  double cgalElementsEnergy = NAN;
  int cgalInvertedTriangles = 0;
  std::string cgalNote;
#endif
};

SolverBenchOptions solverOptions(const BenchOptions& options) {
  SolverBenchOptions solver;
  solver.repeats = options.repeats;
  return solver;
}

/// Starts the server once for all sizes; null (with a note) when it cannot.
std::unique_ptr<ServerProcess> startServer(const BenchOptions& options, std::string& note) {
  if (!options.http) {
    note = "skipped (--no-http)";
    return nullptr;
  }
  if (!std::filesystem::exists(options.server)) {
    note = "no server at " + options.server.string();
    return nullptr;
  }
  try {
    return std::make_unique<ServerProcess>(options.server);
  } catch (const std::exception& e) {
    note = std::string("server failed: ") + e.what();
    return nullptr;
  }
}

SizeResult measureSize(int ny, const BenchOptions& options, const ServerProcess* server,
                       const std::string& serverNote) {
  const BarProblem problem = makeBarProblem(ny);
  std::cerr << "bar ny=" << ny << " (" << formatCount(problem.mesh.vertexCount())
            << " vertices): solver..." << std::flush;
  SizeResult result;
  std::unique_ptr<ArapDeformer> deformer;
  const SolverBenchOptions solver = solverOptions(options);
  result.solver = measureSolver(problem, solver, deformer);

  result.httpNote = serverNote;
  if (server) {
    std::cerr << " http..." << std::flush;
    try {
      result.http = measureHttp(*server, problem, {options.repeats, kHttpIterations});
    } catch (const std::exception& e) {
      result.httpNote = e.what();
    }
  }
#ifdef DEFORM_BENCH_HAVE_CGAL
  std::cerr << " cgal..." << std::flush;
  try {
    result.cgal = measureCgal(problem, solver.timedIterations, options.repeats);
    result.cgalElementsEnergy = deformer->energy(result.cgal->pose);
    result.cgalInvertedTriangles = invertedTriangles(problem.mesh, result.cgal->pose);
  } catch (const std::exception& e) {
    result.cgalNote = e.what();
  }
#endif
  std::cerr << " done\n";
  return result;
}

/// The energy after `iterations` iterations; a run that stopped earlier
/// (converged to rounding) keeps its last energy.
double energyAfter(const SchemeMeasurements& scheme, int iterations) {
  if (scheme.energy.empty() || iterations < 1) return NAN;
  const std::size_t k =
      std::min<std::size_t>(static_cast<std::size_t>(iterations), scheme.energy.size());
  return scheme.energy[k - 1];
}

std::string energyCell(const SchemeMeasurements& scheme, int iterations) {
  std::string text = formatEnergy(energyAfter(scheme, iterations));
  const auto run = static_cast<int>(scheme.energy.size());
  if (run > 0 && run < iterations) text += " (stopped at " + std::to_string(run) + ")";
  return text;
}

std::string iterationCount(const SchemeMeasurements& scheme, int limit) {
  return scheme.iterationsToConverge > 0 ? std::to_string(scheme.iterationsToConverge)
                                         : "> " + std::to_string(limit);
}

/// One row of the table: label, target, and the cell of each size.
struct Row {
  std::string label;
  std::string target;
  std::function<std::string(const SizeResult&)> cell;
};

/// "plain", "L-BFGS (default)", ...
std::string schemeLabel(const Scheme& scheme) {
  return std::string(scheme.name) + (isDefault(scheme) ? " (default)" : "");
}

using SchemeCell = std::function<std::string(const SchemeMeasurements&, const SizeResult&)>;

/// One row per scheme, "<label>, <scheme>", with the target `target(scheme)`.
void addSchemeRows(std::vector<Row>& rows, const std::string& label,
                   const std::function<std::string(const Scheme&)>& target,
                   const SchemeCell& cell) {
  for (const Scheme& scheme : kSchemes)
    rows.push_back({label + ", " + schemeLabel(scheme), target(scheme),
                    [acceleration = scheme.acceleration, cell](const SizeResult& r) {
                      return cell(r.solver.of(acceleration), r);
                    }});
}

/// The same, with `target` on the default scheme's row only: the
/// targets are stated for default settings.
void addSchemeRows(std::vector<Row>& rows, const std::string& label, const std::string& target,
                   const SchemeCell& cell) {
  addSchemeRows(
      rows, label, [target](const Scheme& scheme) { return isDefault(scheme) ? target : ""; },
      cell);
}

std::vector<Row> sizeRows() {
  return {
      {"vertices", "", [](const SizeResult& r) { return formatCount(r.solver.vertices); }},
      {"free vertices", "", [](const SizeResult& r) { return formatCount(r.solver.freeVertices); }},
      {"factorization", "", [](const SizeResult& r) { return r.solver.solverName; }},
      {"precompute ms (ArapDeformer)", "≤ 50 / ≤ 400 at 9,850 / 99,382",
       [](const SizeResult& r) { return formatMs(r.solver.precomputeMs); }},
      {"Eigen SimplicialLDLT factorize ms", "",
       [](const SizeResult& r) { return formatMs(r.solver.eigenFactorMs); }},
      {"Eigen SimplicialLDLT 2-column solve ms", "≈ 0.7 / 19 expected",
       [](const SizeResult& r) { return formatMs(r.solver.eigenSolveMs); }},
      {"SpdSolver 2-column solve ms", "",
       [](const SizeResult& r) { return formatMs(r.solver.spdSolveMs); }},
  };
}

std::vector<Row> solverRows(const SolverBenchOptions& o) {
  std::vector<Row> rows = sizeRows();
  addSchemeRows(
      rows, "per-iteration ms", "≤ 1.4 / ≤ 20.5 (½ libigl)",
      [](const SchemeMeasurements& m, const SizeResult&) { return formatMs(m.iterationMs); });
  addSchemeRows(rows, "per-iteration / Eigen solve", "≤ 1.5",
                [](const SchemeMeasurements& m, const SizeResult& r) {
                  return formatRatio(m.iterationMs / r.solver.eigenSolveMs);
                });
  rows.push_back({"cold-start initial guess ms (not in the above)", "", [](const SizeResult& r) {
                    return formatMs(r.solver.ofDefault().initialGuessMs);
                  }});
  for (int k : kEnergyCheckpoints) {
    const std::string target = k == o.referenceIterations ? "≤ 0.15118 at 9,850 (libigl)" : "";
    addSchemeRows(rows, "energy after " + std::to_string(k) + " it.", target,
                  [k](const SchemeMeasurements& m, const SizeResult&) { return energyCell(m, k); });
  }
  rows.push_back({"plain: E10 / E50 − 1", "(libigl: 18% at 9,850)", [](const SizeResult& r) {
                    const SchemeMeasurements& plain = r.solver.of(ArapAcceleration::None);
                    const double ratio = energyAfter(plain, 10) / energyAfter(plain, 50);
                    return std::isfinite(ratio)
                               ? std::to_string(std::lround(100 * (ratio - 1))) + "%"
                               : "–";
                  }});
  addSchemeRows(
      rows, "energy monotone (rejected steps)", [](const Scheme&) { return "monotone"; },
      [](const SchemeMeasurements& m, const SizeResult&) {
        return std::string(m.monotone ? "yes" : "NO") + " (" +
               std::to_string(m.rejectedAccelerations) + ")";
      });
  addSchemeRows(rows, "inverted triangles after " + std::to_string(o.referenceIterations) + " it.",
                "0", [](const SchemeMeasurements& m, const SizeResult&) {
                  return formatCount(m.invertedTriangles);
                });
  const std::string within = "to within 1% of E_ref";
  addSchemeRows(
      rows, "iterations " + within,
      [](const Scheme& scheme) {
        return isDefault(scheme)                               ? "≤ 12 at 9,850"
               : scheme.acceleration == ArapAcceleration::None ? "(libigl ≈ 57 at 9,850)"
                                                               : "";
      },
      [limit = o.referenceIterations](const SchemeMeasurements& m, const SizeResult&) {
        return iterationCount(m, limit);
      });
  addSchemeRows(rows, "wall ms " + within, "", [](const SchemeMeasurements& m, const SizeResult&) {
    return formatMs(m.msToConverge);
  });
  return rows;
}

/// Cell text of an optional measurement: its value, or "–" if absent.
template <class T, class Format>
std::function<std::string(const SizeResult&)> optionalCell(std::optional<T> SizeResult::*member,
                                                           Format format) {
  return [member, format](const SizeResult& r) {
    return (r.*member) ? format(*(r.*member)) : std::string("–");
  };
}

std::vector<Row> httpRows() {
  const auto cell = [](double (*field)(const HttpMeasurements&), std::string (*format)(double)) {
    return optionalCell(&SizeResult::http,
                        [field, format](const HttpMeasurements& h) { return format(field(h)); });
  };
  const auto count = [](double value) {
    return std::isfinite(value) ? formatCount(std::lround(value)) : std::string("–");
  };
  return {
      {"HTTP iterations per deform call", "",
       cell([](const HttpMeasurements& h) { return h.json.iterations; }, count)},
      {"HTTP JSON round trip ms", "",
       cell([](const HttpMeasurements& h) { return h.json.roundTripMs; }, formatMs)},
      {"HTTP JSON server-reported solve ms", "",
       cell([](const HttpMeasurements& h) { return h.json.serverMs; }, formatMs)},
      {"HTTP JSON round trip / solve", "",
       cell([](const HttpMeasurements& h) { return h.json.overhead; }, formatRatio)},
      {"HTTP binary round trip ms", "",
       cell([](const HttpMeasurements& h) { return h.binary.roundTripMs; }, formatMs)},
      {"HTTP binary server-reported solve ms", "",
       cell([](const HttpMeasurements& h) { return h.binary.serverMs; }, formatMs)},
      {"HTTP binary round trip / solve", "≤ 1.2 at 99,382",
       cell([](const HttpMeasurements& h) { return h.binary.overhead; }, formatRatio)},
  };
}

#ifdef DEFORM_BENCH_HAVE_CGAL
std::vector<Row> cgalRows(const SolverBenchOptions& o) {
  const std::string it = std::to_string(o.timedIterations) + " it.";
  return {
      {"CGAL preprocess ms (one run)", "",
       optionalCell(&SizeResult::cgal,
                    [](const CgalMeasurements& c) { return formatMs(c.preprocessMs); })},
      {"CGAL per-iteration ms (" + it + ")", "",
       optionalCell(&SizeResult::cgal,
                    [](const CgalMeasurements& c) { return formatMs(c.iterationMs); })},
      {"CGAL per-iteration / ours (default)", "",
       [](const SizeResult& r) {
         return r.cgal ? formatRatio(r.cgal->iterationMs / r.solver.ofDefault().iterationMs) : "–";
       }},
      {"elements energy of CGAL's pose after " + it, "",
       [](const SizeResult& r) { return formatEnergy(r.cgalElementsEnergy); }},
      {"inverted triangles in CGAL's pose after " + it, "",
       [](const SizeResult& r) { return r.cgal ? formatCount(r.cgalInvertedTriangles) : "–"; }},
  };
}
#endif

std::string tableOf(const std::vector<SizeResult>& results, const SolverBenchOptions& o) {
  std::vector<std::string> header = {"measure", "target"};
  for (const auto& r : results) header.push_back(formatCount(r.solver.vertices));
  Table table(header);
  std::vector<Row> rows = solverRows(o);
  for (Row& row : httpRows()) rows.push_back(std::move(row));
#ifdef DEFORM_BENCH_HAVE_CGAL
  for (Row& row : cgalRows(o)) rows.push_back(std::move(row));
#endif
  for (const Row& row : rows) {
    std::vector<std::string> cells = {row.label, row.target};
    for (const auto& r : results) cells.push_back(row.cell(r));
    table.addRow(std::move(cells));
  }
  return table.toMarkdown();
}

void printHeader(const std::vector<SizeResult>& results) {
  std::cout << "deform-bench: ARAP on the bar [0,4]×[0,1], left column fixed, right column "
               "swung 90° counter-clockwise about (0, 0.5)\n";
  std::cout << machineDescription();
  std::cout << "solver: " << (results.empty() ? "–" : results.front().solver.solverName)
            << " (the project's LDLᵀ); reference: Eigen " << EIGEN_WORLD_VERSION << "."
            << EIGEN_MAJOR_VERSION << "." << EIGEN_MINOR_VERSION
            << " SimplicialLDLT, AMD ordering, on the same free block\n";
#ifdef DEFORM_BENCH_HAVE_CGAL
  std::cout << "CGAL " << cgalVersion()
            << ": Surface_mesh_deformation, default ORIGINAL_ARAP (spokes energy, 3-D rotations, "
               "SparseLU), from the rest pose\n";
#else
  std::cout << "CGAL: not built (install libcgal-dev and reconfigure to compare)\n";
#endif
}

void printNotes(const std::vector<SizeResult>& results, const SolverBenchOptions& o, int repeats) {
  std::cout << "\nTimes are medians of " << repeats << " repeats (two-column solves: at least "
            << kMinSolveSamples << ").\n"
            << "Per-iteration = (timing.total − timing.initialGuess) / iterations of a cold-start "
            << o.timedIterations
            << "-iteration solve with tolerance 0, the schemes interleaved. Wall ms to converge "
               "is a whole cold-start solve, initial guess included.\n"
            << "Energies: elements energy from a cold start (no warm start); E_ref = the lowest "
               "of the schemes' "
            << o.referenceIterations
            << "-iteration energies; \"stopped at k\": converged to rounding after k "
               "iterations.\n"
            << "HTTP: JSON and binary (float64) deform calls of " << kHttpIterations
            << " iterations, tolerance 0, interleaved, alternating 90° and 45° swings so each "
               "starts from the other's pose; ratios divide by the solve time the server "
               "reports (timing_ms.solve, X-Solve-Ms).\n";
  for (const auto& r : results) {
    if (!r.http && !r.httpNote.empty())
      std::cout << "HTTP at " << formatCount(r.solver.vertices) << ": " << r.httpNote << "\n";
#ifdef DEFORM_BENCH_HAVE_CGAL
    if (!r.cgal && !r.cgalNote.empty())
      std::cout << "CGAL at " << formatCount(r.solver.vertices) << ": " << r.cgalNote << "\n";
#endif
  }
}

void printPrecomputeBreakdown(const std::vector<const SolverMeasurements*>& sizes, int repeats) {
  std::cout << "\nPrecomputation by phase (ArapDeformer constructor, what setting pins costs); "
               "medians of "
            << repeats
            << " constructions, each phase's median on its own, shares of the median total:\n\n"
            << precomputeTable(sizes);
}

/// --precompute: the precomputation table alone.
int runPrecompute(const BenchOptions& options) {
  std::vector<SolverMeasurements> results;
  for (int ny : options.sizes) {
    const BarProblem problem = makeBarProblem(ny);
    std::cerr << "bar ny=" << ny << " (" << formatCount(problem.mesh.vertexCount())
              << " vertices): precompute..." << std::flush;
    std::unique_ptr<ArapDeformer> deformer;
    results.push_back(measurePrecompute(problem, options.repeats, deformer));
    std::cerr << " done\n";
  }
  std::cout << "deform-bench --precompute: ARAP's pin precomputation on the bar [0,4]×[0,1], "
               "both end columns pinned\n"
            << machineDescription() << "solver: "
            << (results.empty() ? "–" : results.front().solverName) << "\n";
  std::vector<const SolverMeasurements*> sizes;
  for (const SolverMeasurements& r : results) sizes.push_back(&r);
  printPrecomputeBreakdown(sizes, options.repeats);
  return EXIT_SUCCESS;
}

int run(const BenchOptions& options) {
  if (options.precomputeOnly) return runPrecompute(options);
  std::string serverNote;
  const std::unique_ptr<ServerProcess> server = startServer(options, serverNote);
  std::vector<SizeResult> results;
  for (int ny : options.sizes)
    results.push_back(measureSize(ny, options, server.get(), serverNote));
  const SolverBenchOptions o = solverOptions(options);
  printHeader(results);
  std::cout << "\n" << tableOf(results, o);
  printNotes(results, o, options.repeats);
  std::vector<const SolverMeasurements*> sizes;
  for (const SizeResult& r : results) sizes.push_back(&r.solver);
  printPrecomputeBreakdown(sizes, options.repeats);
  return EXIT_SUCCESS;
}

}  // namespace
}  // namespace deform::bench

int main(int argc, char** argv) {
  using namespace deform::bench;
  return benchMain("deform-bench", kUsage, [&] { return run(parseArguments(argc, argv)); });
}

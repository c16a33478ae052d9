#pragma once
/// The breakdown of ArapDeformer's precomputation (what setting a pin set
/// costs) by phase, as a markdown table.

#include <string>
#include <vector>

#include "bench/solver_bench.h"

namespace deform::bench {

/// One row per phase of kPrecomputePhases, then the total, the factorization
/// proper (ordering + symbolic + numeric), Eigen's SimplicialLDLT on the same
/// free block, and total / each; per size, the median ms and the share of the
/// total. `sizes` holds measurePrecompute's (or measureSolver's) results.
std::string precomputeTable(const std::vector<const SolverMeasurements*>& sizes);

/// The median of the factorization proper: ordering + symbolic + numeric, ms.
double factorizationMs(const PrecomputeTimings& phases);

}  // namespace deform::bench

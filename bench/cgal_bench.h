#pragma once
/// CGAL's Surface_mesh_deformation (its default ORIGINAL_ARAP: one-ring
/// "spokes" energy, cotangent weights, SparseLU with COLAMD ordering) on the
/// same bar at z = 0 with the same pins as control vertices. Built only when
/// CMake finds CGAL (DEFORM_BENCH_HAVE_CGAL); CGAL stays in cgal_bench.cpp.

#include <Eigen/Core>
#include <string>

#include "bench/bar_problem.h"

namespace deform::bench {

struct CgalMeasurements {
  /// One preprocess() (region of solution, Laplacian, factorization), ms.
  double preprocessMs = 0;
  /// Median over repeats of deform(iterations, 0) / iterations, ms.
  double iterationMs = 0;
  /// #V×2 pose after `iterations` iterations from the rest pose (x and y).
  Eigen::MatrixX2d pose;
};

/// "5.5.1".
std::string cgalVersion();

/// @throws std::runtime_error if the mesh cannot be built or preprocess fails
CgalMeasurements measureCgal(const BarProblem& problem, int iterations, int repeats);

}  // namespace deform::bench

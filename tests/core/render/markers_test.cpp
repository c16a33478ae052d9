#include "core/render/markers.h"

#include <catch2/catch.hpp>

#include "core/base/errors.h"

using namespace deform;

namespace {

/// Four vertices on the corners of the unit square.
Eigen::MatrixX2d square() {
  Eigen::MatrixX2d positions(4, 2);
  positions << 0, 0, 1, 0, 1, 1, 0, 1;
  return positions;
}

}  // namespace

TEST_CASE("nearestVertex picks the candidate closest to the point", "[markers]") {
  const Eigen::MatrixX2d positions = square();
  CHECK(nearestVertex(positions, {0, 1, 2, 3}, {0.9, 0.8}) == 2);
  CHECK(nearestVertex(positions, {0, 1, 2, 3}, {-5, 0.1}) == 0);
  // Only the candidates count, not the nearest vertex overall.
  CHECK(nearestVertex(positions, {1, 3}, {0.1, 0.1}) == 1);
  CHECK(nearestVertex(positions, {3}, {1, 0}) == 3);
}

TEST_CASE("nearestVertex gives a tie to the first candidate", "[markers]") {
  const Eigen::MatrixX2d positions = square();
  CHECK(nearestVertex(positions, {1, 0}, {0.5, 0}) == 1);
  CHECK(nearestVertex(positions, {0, 1}, {0.5, 0}) == 0);
}

TEST_CASE("nearestVertex refuses an empty or out-of-range candidate list", "[markers]") {
  const Eigen::MatrixX2d positions = square();
  CHECK_THROWS_AS(nearestVertex(positions, {}, {0, 0}), InvalidInput);
  CHECK_THROWS_AS(nearestVertex(positions, {0, 4}, {0, 0}), InvalidInput);
  CHECK_THROWS_AS(nearestVertex(positions, {-1}, {0, 0}), InvalidInput);
}

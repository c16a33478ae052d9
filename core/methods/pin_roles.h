#pragma once
/// Pieces shared by the pin-driven ARAP deformers (arap.cpp, two_step_arap.cpp):
/// the checked pins, the role they give each vertex by mesh component, the
/// check of a solve's targets and the placing of the vertices that are not
/// solved for. Internal to core.

#include <Eigen/Core>
#include <chrono>
#include <vector>

#include "core/mesh/mesh.h"
#include "core/mesh/pins.h"

namespace deform::pinning {

using Clock = std::chrono::steady_clock;

/// Wall time since `start`, ms.
inline double msSince(Clock::time_point start) {
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

/// Parallel loops pay off only past a few thousand cells.
constexpr int kParallelThreshold = 4096;

/// How a vertex's position is decided in a solve.
enum class Role : char { Free, Pinned, Held, Translated };

/// The pins of one deformer and the role they give each vertex, by mesh
/// component: a component with no pin is held at rest, one with a single pin
/// is translated with that pin (and turned about it, when the pin turns), and
/// one with two or more pins is solved for: its vertices are free but for
/// those of vertex pins (a point pin's corners stay free, held by a
/// constraint). Unreferenced vertices are held unless pinned. Both deformers
/// keep these rules, so that they move the same vertices.
struct PinRoles {
  /// Checks the pins and gives every vertex its role. O(#V + #P).
  /// @param rest    validated rest mesh; kept by address, so it must outlive this
  /// @param report  its validation report (components)
  /// @param pins    #P pins
  /// @throws InvalidInput ("i": pin i is out of range, or on a vertex pinned before)
  PinRoles(const Mesh2& rest, const MeshReport& report, std::vector<MeshPin> pins);

  const Mesh2* rest;
  int nv;                            // #V
  std::vector<MeshPin> pins;         // #P
  std::vector<int> pinOfVertex;      // #V, −1 unless held by a vertex pin
  std::vector<int> component;        // #V component, −1 for an unreferenced vertex
  std::vector<int> pinsInComponent;  // per component, its number of pins
  std::vector<int> firstPin;         // per component, its lowest pin index (−1: none)
  std::vector<Role> role;            // #V
  std::vector<int> anchorPin;        // #V: for Translated vertices, the pin index they follow
  std::vector<int> freeIndex;        // #V, −1 unless free
  std::vector<int> freeVertex;       // free index → vertex

  /// Whether vertex v belongs to a solved component (two or more pins),
  /// pinned or not.
  bool solved(int v) const {
    const int c = component[v];
    return c >= 0 && pinsInComponent[c] >= 2;
  }

  /// Checks the targets of a solve.
  /// @param targets  #P×2 target positions, in pin order
  /// @throws InvalidInput ("targets": wrong row count; "targets/i": not finite)
  void checkTargets(const Eigen::MatrixX2d& targets) const;

  /// Checks the pins' angles of a solve: none, or one per pin (radians, NaN
  /// for a pin that does not turn).
  /// @throws InvalidInput ("targets": wrong count; "targets/i/angle": infinite)
  void checkAngles(const std::vector<double>& angles) const;

  /// Writes into X (#V×2) the positions of every vertex that is not free:
  /// vertex pins on their targets, held vertices at rest, translated ones
  /// moved with their anchor pin (and turned about it by its angle, if it has
  /// one). Free rows are left as they are. O(#V).
  /// @param angles  none, or #P angles as checkAngles takes them
  void placeKnown(const Eigen::MatrixX2d& targets, Eigen::MatrixX2d& X,
                  const std::vector<double>& angles = {}) const;
};

/// Where turning pins hold their rotation: per vertex and per triangle, the
/// pin whose rotation it keeps, or −1. A pin reaches `reach`, or half way to
/// the nearest other pin when that is closer (so neighbouring pins keep
/// their own parts). A vertex of a solved component within a pin's reach of
/// its rest position, reached through the mesh from that pin (so no part
/// across a gap turns with it), goes to its nearest such pin; a
/// triangle goes to the pin it holds (a pinned corner, or the point pin's own
/// triangle), else to the pin of its corner nearest to a pin when its
/// centroid is within reach too. O(#V log #V + #P²).
struct TurnRegions {
  std::vector<int> vertexPin;    // #V
  std::vector<int> trianglePin;  // #F
};
TurnRegions turnRegions(const PinRoles& roles, double reach);

}  // namespace deform::pinning

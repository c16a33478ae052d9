#pragma once
/// The deform methods the service offers, in one table: each one's name on
/// the wire, what drives it, what it costs in memory, which request
/// parameters change its precomputation, and how that precomputation is
/// built. Every other part of the server (and the request parser, through
/// deformMethodSyntax) asks this table instead of testing names.

#include <memory>
#include <string>
#include <vector>

#include "core/mesh/mesh.h"
#include "core/mesh/pins.h"
#include "core/methods/pin_deformer.h"

namespace deform::proto {
struct DeformMethodSyntax;
}

namespace deform::server {

/// What moves the shape for a method.
enum class MethodDriver {
  /// The pins' targets, solved by the session's own ArapDeformer (factored
  /// when the pins are set, warm-started from the current pose).
  SessionArap,
  /// The pins' targets, solved by a PinDeformer that `make` builds on first
  /// use for the current pins and the session keeps until they change.
  Pins,
  /// One transform per skinning handle, blended with the handles' weights.
  Handles,
};

/// The request parameters of the methods that have any.
struct MethodParameters {
  /// MLS weight exponent α.
  double alpha = 1;
  /// Thin-plate spline smoothing λ.
  double regularization = 0;
};

/// Builds a method's precomputation for `pins` on `mesh`. The mesh-free
/// methods use the pins' rest positions as control points and move every
/// vertex, unreferenced ones included.
/// @param mesh  validated rest mesh
/// @param pins  #P distinct pins (vertices or points)
/// @throws InvalidInput from the core: too few pins or pins on a line for the
///         method ("rest"), coincident pin positions ("rest/i"), and the
///         deformers' own errors
using PinDeformerFactory = std::shared_ptr<const PinDeformer> (*)(
    const Mesh2& mesh, const std::vector<MeshPin>& pins, const MethodParameters& parameters);

/// One deform method.
struct DeformMethod {
  /// The request's "method", e.g. "mls-rigid".
  const char* name;
  MethodDriver driver;
  /// Whether its precomputation is a dense #V × #pins table (the mesh-free
  /// methods), which the server's maxDenseEntries limit bounds.
  bool dense = false;
  /// Whether its precomputation depends on "alpha", and on "regularization"
  /// (each such method gets one cached precomputation per value).
  bool readsAlpha = false;
  bool readsRegularization = false;
  /// The precomputation's builder; null unless driver is Pins.
  PinDeformerFactory make = nullptr;
};

/// Every method, in the order the unknown-method error lists them.
const std::vector<DeformMethod>& deformMethods();

/// The method named `name`.
/// @throws std::invalid_argument for a name the table lacks (requests are
///         checked against deformMethodSyntax when they are parsed, so this
///         is a programming error)
const DeformMethod& deformMethod(const std::string& name);

/// The table as the deform request parser needs it (names and what each
/// request carries), in the same order.
const std::vector<proto::DeformMethodSyntax>& deformMethodSyntax();

/// The key under which a session keeps `method`'s precomputation for its
/// pins: the name, with each parameter the precomputation depends on
/// appended ("mls-rigid|alpha=1", "tps|lambda=0.5"), so that a new value
/// gets its own entry.
std::string precomputationKey(const DeformMethod& method, const MethodParameters& parameters);

}  // namespace deform::server

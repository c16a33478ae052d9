#pragma once
/// The skinning state of a session: a handle set, its bounded biharmonic
/// weights and the linear blend built on them.

#include <Eigen/Core>
#include <functional>
#include <memory>
#include <vector>

#include "core/mesh/mesh.h"
#include "core/skinning/handles.h"
#include "core/skinning/lbs.h"
#include "proto/skinning_codec.h"

namespace deform::server {

/// Weights of one handle set and the blend precomputed from them. Immutable:
/// a new handle set means a new object, shared by every deform that uses it.
struct Skinning {
  /// @param rest     the session's rest mesh (#V vertices)
  /// @param handles  #H resolved handles
  /// @param weights  #V×#H
  /// @throws InvalidInput if the sizes disagree
  Skinning(const Mesh2& rest, std::vector<Handle> handles, Eigen::MatrixXd weights,
           proto::WeightsReport report);

  const std::vector<Handle> handles;
  /// #V×#H, rows summing to 1 (0 for vertices that stay at rest).
  const Eigen::MatrixXd weights;
  const proto::WeightsReport report;
  /// Precomputed from `weights`: O(#V·#H) memory, like the weights.
  const LinearBlendSkinning blend;
};

/// Computes bounded biharmonic weights for `handles` and their blend.
/// One sparse factorization per QP pass and handle; see AppOptions::backgroundWeightsWork for times.
/// @param mesh      validated rest mesh
/// @param handles   #H ≥ 1 handles from resolveHandles on `mesh`
/// @param progress  called with the fraction done in [0, 1] (may be empty)
/// @throws NumericalFailure when the system cannot be factored
std::shared_ptr<const Skinning> computeSkinning(const Mesh2& mesh, std::vector<Handle> handles,
                                                const std::function<bool()>& cancelled,
                                                const std::function<void(double)>& progress);

/// Whether two handles are the same: type, vertices and rest ends.
bool sameHandle(const Handle& a, const Handle& b);
/// Whether two handle sets are the same handles in the same order (and so
/// have the same weights).
bool sameHandles(const std::vector<Handle>& a, const std::vector<Handle>& b);

}  // namespace deform::server

#pragma once
/// Linear blend skinning: x′ = Σⱼ wⱼ(x) Tⱼ x.

#include <Eigen/Core>
#include <vector>

#include "core/skinning/handles.h"

namespace deform {

/// A 2×3 affine map [A | t]: x ↦ A x + t.
using Affine2 = Eigen::Matrix<double, 2, 3>;

/// Precomputed blend for one weight set: a frame is one dense product.
/// Immutable; `deform` may be called from several threads.
class LinearBlendSkinning {
 public:
  /// @param rest     #V×2 rest positions
  /// @param weights  #V×#H weights (rows summing to 1, or 0 for vertices that stay)
  /// @throws InvalidInput if the sizes disagree
  LinearBlendSkinning(const Eigen::MatrixX2d& rest, const Eigen::MatrixXd& weights);

  /// @param transforms  #H affine maps, one per handle
  /// @return #V×2 deformed positions; a vertex whose weights sum to s < 1
  ///         keeps (1 − s) of its rest position
  /// @throws InvalidInput ("transforms") on a wrong count or a non-finite entry
  Eigen::MatrixX2d deform(const std::vector<Affine2>& transforms) const;

  int handleCount() const { return static_cast<int>(weights_.cols()); }
  /// The #V×#H weights the blend was built from.
  const Eigen::MatrixXd& weights() const { return weights_; }

 private:
  Eigen::MatrixX2d rest_;
  Eigen::MatrixXd weights_;
  Eigen::MatrixXd blend_;  // #V×3H: [w_j x, w_j y, w_j] per handle
  Eigen::VectorXd remainder_;  // 1 − Σ_j w_j per vertex
};

/// How a client moves one handle, not yet tied to the handle.
struct HandleMotion {
  enum class Form { Matrix, Similarity, Target, Bone };
  Form form = Form::Similarity;
  /// Form::Matrix: [A | t].
  Affine2 matrix = Affine2::Identity();
  /// Form::Similarity: rotation (degrees, counter-clockwise for y up) and
  /// uniform scale about the handle's rest point, then the translation.
  Eigen::Vector2d translate = Eigen::Vector2d::Zero();
  double degrees = 0, scale = 1;
  /// Form::Target: where a point handle goes.
  Eigen::Vector2d target = Eigen::Vector2d::Zero();
  /// Form::Bone: where a bone's ends go, and whether it may change length.
  Eigen::Vector2d from = Eigen::Vector2d::Zero(), to = Eigen::Vector2d::Zero();
  bool stretch = false;
};

/// The affine map of each handle, in handle order.
/// @param motions  #H motions, one per handle
/// @throws InvalidInput, location "" (not one motion per handle) or "i" (a
///         target for a bone, or a bone's ends for a point)
std::vector<Affine2> transformsOf(const std::vector<HandleMotion>& motions,
                                  const std::vector<Handle>& handles);

/// Handle transforms as clients give them.
/// The rotation and translation that carry a bone's rest segment onto the
/// dragged end points; with `stretch`, also the scale along the bone that
/// makes the lengths match.
Affine2 boneTransform(const Handle& handle, const Eigen::Vector2d& from, const Eigen::Vector2d& to,
                      bool stretch);
/// Rotation by `degrees` and uniform scale about the handle's rest point
/// (a bone's `from` end), then a translation.
Affine2 similarityAbout(const Handle& handle, const Eigen::Vector2d& translate, double degrees,
                        double scale);

}  // namespace deform

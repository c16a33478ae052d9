#include "core/skinning/lbs.h"

#include <cmath>
#include <string>

#include "core/base/errors.h"

namespace deform {

LinearBlendSkinning::LinearBlendSkinning(const Eigen::MatrixX2d& rest, const Eigen::MatrixXd& weights)
    : rest_(rest), weights_(weights) {
  if (weights.rows() != rest.rows())
    throw InvalidInput("the weights need one row per vertex", "weights");
  if (!weights.allFinite()) throw InvalidInput("the weights are not finite", "weights");
  const Eigen::Index nv = rest.rows(), nh = weights.cols();
  // One dense product per frame: x′ = B T with B = [w_j x, w_j y, w_j]_j.
  blend_.resize(nv, 3 * nh);
  for (Eigen::Index j = 0; j < nh; ++j) {
    blend_.col(3 * j) = weights.col(j).cwiseProduct(rest.col(0));
    blend_.col(3 * j + 1) = weights.col(j).cwiseProduct(rest.col(1));
    blend_.col(3 * j + 2) = weights.col(j);
  }
  remainder_ = Eigen::VectorXd::Ones(nv) - weights.rowwise().sum();
}

Eigen::MatrixX2d LinearBlendSkinning::deform(const std::vector<Affine2>& transforms) const {
  const Eigen::Index nh = weights_.cols();
  if (static_cast<Eigen::Index>(transforms.size()) != nh)
    throw InvalidInput("expected " + std::to_string(nh) + " transforms (one per handle), got " +
                           std::to_string(transforms.size()),
                       "transforms");
  Eigen::MatrixXd T(3 * nh, 2);
  for (Eigen::Index j = 0; j < nh; ++j) {
    const Affine2& A = transforms[j];
    if (!A.allFinite()) throw InvalidInput("the transform is not finite", "transforms/" + std::to_string(j));
    T.row(3 * j) << A(0, 0), A(1, 0);
    T.row(3 * j + 1) << A(0, 1), A(1, 1);
    T.row(3 * j + 2) << A(0, 2), A(1, 2);
  }
  Eigen::MatrixX2d out = blend_ * T;  // Eigen's product runs on all cores
  out += remainder_.asDiagonal() * rest_;
  return out;
}

Affine2 boneTransform(const Handle& handle, const Eigen::Vector2d& from, const Eigen::Vector2d& to,
                      bool stretch) {
  const Eigen::Vector2d restAxis = handle.restTo - handle.restFrom, axis = to - from;
  Affine2 T = Affine2::Zero();
  Eigen::Matrix2d A = Eigen::Matrix2d::Identity();
  if (restAxis.norm() > 0 && axis.norm() > 0) {
    const double angle = std::atan2(axis.y(), axis.x()) - std::atan2(restAxis.y(), restAxis.x());
    Eigen::Matrix2d R;
    R << std::cos(angle), -std::sin(angle), std::sin(angle), std::cos(angle);
    A = R;
    if (stretch) {
      const Eigen::Vector2d d = restAxis.normalized();
      const double s = axis.norm() / restAxis.norm();
      A = R * (Eigen::Matrix2d::Identity() + (s - 1) * d * d.transpose());
    }
  }
  T.leftCols<2>() = A;
  T.col(2) = from - A * handle.restFrom;
  return T;
}

Affine2 similarityAbout(const Handle& handle, const Eigen::Vector2d& translate, double degrees, double scale) {
  const double angle = degrees * M_PI / 180.0;
  Eigen::Matrix2d A;
  A << std::cos(angle), -std::sin(angle), std::sin(angle), std::cos(angle);
  A *= scale;
  Affine2 T;
  T.leftCols<2>() = A;
  T.col(2) = handle.restFrom + translate - A * handle.restFrom;
  return T;
}

std::vector<Affine2> transformsOf(const std::vector<HandleMotion>& motions,
                                  const std::vector<Handle>& handles) {
  if (motions.size() != handles.size())
    throw InvalidInput("expected " + std::to_string(handles.size()) +
                       " transforms (one per handle), got " + std::to_string(motions.size()));
  std::vector<Affine2> transforms;
  transforms.reserve(motions.size());
  for (std::size_t i = 0; i < motions.size(); ++i) {
    const HandleMotion& motion = motions[i];
    const Handle& handle = handles[i];
    const std::string location = std::to_string(i);
    switch (motion.form) {
      case HandleMotion::Form::Matrix:
        transforms.push_back(motion.matrix);
        break;
      case HandleMotion::Form::Similarity:
        transforms.push_back(similarityAbout(handle, motion.translate, motion.degrees, motion.scale));
        break;
      case HandleMotion::Form::Target:
        if (handle.type != HandleType::Point)
          throw InvalidInput("handle " + location + " is a bone: move it by \"from\" and \"to\"",
                             location);
        transforms.push_back(similarityAbout(handle, motion.target - handle.restFrom, 0, 1));
        break;
      case HandleMotion::Form::Bone:
        if (handle.type != HandleType::Bone)
          throw InvalidInput("handle " + location + " is a point: move it by \"target\"",
                             location);
        transforms.push_back(boneTransform(handle, motion.from, motion.to, motion.stretch));
        break;
    }
  }
  return transforms;
}

}  // namespace deform

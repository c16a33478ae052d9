#include <catch2/catch.hpp>

#include "core/base/errors.h"
#include "core/mesh/shapes.h"
#include "core/skinning/bbw.h"
#include "core/skinning/handles.h"
#include "core/skinning/lbs.h"

using namespace deform;

namespace {

constexpr double kExact = 1e-9;

struct Rig {
  Mesh2 mesh;
  std::vector<Handle> handles;
  Eigen::MatrixXd weights;
};

Rig rig() {
  Rig r{makeGrid(21, 6, 0, 0, 4, 1), {}, {}};
  const MeshReport report = validateMesh(r.mesh);
  HandleSpec left, bone;
  left.point = Eigen::Vector2d(0, 0.4);
  bone.type = HandleType::Bone;
  bone.from = {2.0, 0.6};
  bone.to = {3.8, 0.6};
  r.handles = resolveHandles(r.mesh, report, {left, bone});
  r.weights = boundedBiharmonicWeights(r.mesh, r.handles).weights;
  return r;
}

Affine2 rigid(double angle, double tx, double ty) {
  Affine2 T;
  T << std::cos(angle), -std::sin(angle), tx, std::sin(angle), std::cos(angle), ty;
  return T;
}

}  // namespace

TEST_CASE("LBS with identity transforms returns the rest shape", "[lbs]") {
  const Rig r = rig();
  const LinearBlendSkinning lbs(r.mesh.vertices, r.weights);
  const Affine2 I = rigid(0, 0, 0);
  CHECK((lbs.deform({I, I}) - r.mesh.vertices).cwiseAbs().maxCoeff() <= kExact);
}

TEST_CASE("LBS with one rigid transform for all handles moves the shape rigidly", "[lbs]") {
  const Rig r = rig();
  const LinearBlendSkinning lbs(r.mesh.vertices, r.weights);
  const Affine2 T = rigid(1.1, 3, -2);
  const Eigen::MatrixX2d expected = (r.mesh.vertices * T.leftCols<2>().transpose()).rowwise() + T.col(2).transpose();
  CHECK((lbs.deform({T, T}) - expected).cwiseAbs().maxCoeff() <= kExact);
}

TEST_CASE("A bone dragged by its end points moves its own vertices rigidly", "[lbs]") {
  const Rig r = rig();
  const LinearBlendSkinning lbs(r.mesh.vertices, r.weights);
  const Handle& bone = r.handles[1];
  const Eigen::Vector2d from(2.5, 1.5), to = from + Eigen::Vector2d(0, 1.8);  // same length, turned 90°
  const Affine2 T = boneTransform(bone, from, to, false);
  CHECK((T.leftCols<2>() * bone.restFrom + T.col(2) - from).norm() <= kExact);
  CHECK((T.leftCols<2>() * bone.restTo + T.col(2) - to).norm() <= kExact);
  const Eigen::MatrixX2d X = lbs.deform({rigid(0, 0, 0), T});
  for (int v : bone.vertices) {
    const Eigen::Vector2d expected = T.leftCols<2>() * r.mesh.vertices.row(v).transpose() + T.col(2);
    CHECK((X.row(v).transpose() - expected).norm() <= kExact);
  }
  // Stretch scales along the bone so both ends land.
  const Affine2 S = boneTransform(bone, from, from + Eigen::Vector2d(0, 3.6), true);
  CHECK((S.leftCols<2>() * bone.restTo + S.col(2) - (from + Eigen::Vector2d(0, 3.6))).norm() <= kExact);
}

TEST_CASE("Similarity transforms turn about the handle's rest point", "[lbs]") {
  const Rig r = rig();
  const Affine2 T = similarityAbout(r.handles[0], {1, 2}, 90, 2);
  const Eigen::Vector2d p = r.handles[0].restFrom;
  CHECK((T.leftCols<2>() * p + T.col(2) - (p + Eigen::Vector2d(1, 2))).norm() <= kExact);
  CHECK((T.leftCols<2>() * Eigen::Vector2d(1, 0) - Eigen::Vector2d(0, 2)).norm() <= kExact);
}

TEST_CASE("LBS rejects a wrong number of transforms or non-finite ones", "[lbs]") {
  const Rig r = rig();
  const LinearBlendSkinning lbs(r.mesh.vertices, r.weights);
  CHECK_THROWS_AS(lbs.deform({rigid(0, 0, 0)}), InvalidInput);
  Affine2 bad = rigid(0, 0, 0);
  bad(0, 2) = std::nan("");
  CHECK_THROWS_AS(lbs.deform({bad, bad}), InvalidInput);
}

TEST_CASE("Handle motions become one affine map per handle, in handle order", "[lbs]") {
  Handle point;
  point.type = HandleType::Point;
  point.restFrom = point.restTo = Eigen::Vector2d(1, 2);
  Handle bone;
  bone.type = HandleType::Bone;
  bone.restFrom = Eigen::Vector2d(0, 0);
  bone.restTo = Eigen::Vector2d(1, 0);
  HandleMotion target;
  target.form = HandleMotion::Form::Target;
  target.target = Eigen::Vector2d(4, 6);
  HandleMotion turn;
  turn.form = HandleMotion::Form::Bone;
  turn.from = Eigen::Vector2d(0, 0);
  turn.to = Eigen::Vector2d(0, 1);
  const std::vector<Affine2> maps = transformsOf({target, turn}, {point, bone});
  REQUIRE(maps.size() == 2);
  // The point handle is carried onto its target; the bone turned by 90°.
  CHECK((maps[0] * Eigen::Vector3d(1, 2, 1) - Eigen::Vector2d(4, 6)).norm() < 1e-12);
  CHECK((maps[1] * Eigen::Vector3d(1, 0, 1) - Eigen::Vector2d(0, 1)).norm() < 1e-12);

  // A motion of the other kind names its handle; a wrong count names none.
  try {
    transformsOf({turn, turn}, {point, bone});
    FAIL("a bone's ends were accepted for a point handle");
  } catch (const InvalidInput& e) {
    CHECK(e.location() == "0");
  }
  try {
    transformsOf({target, target}, {point, bone});
    FAIL("a target was accepted for a bone");
  } catch (const InvalidInput& e) {
    CHECK(e.location() == "1");
  }
  try {
    transformsOf({target}, {point, bone});
    FAIL("one motion for two handles was accepted");
  } catch (const InvalidInput& e) {
    CHECK(e.location().empty());
  }
}

#include "server/methods.h"

#include <cstdio>
#include <stdexcept>

#include "core/methods/baselines.h"
#include "core/methods/mls.h"
#include "core/methods/two_step_arap.h"
#include "proto/codec.h"

namespace deform::server {

namespace {

/// #P×2 rest positions of the pins, in pin order: the mesh-free methods'
/// control points.
Eigen::MatrixX2d restOfPins(const Mesh2& mesh, const std::vector<MeshPin>& pins) {
  Eigen::MatrixX2d rest(static_cast<Eigen::Index>(pins.size()), 2);
  for (std::size_t p = 0; p < pins.size(); ++p)
    rest.row(static_cast<Eigen::Index>(p)) = pins[p].rest(mesh).transpose();
  return rest;
}

std::shared_ptr<const PinDeformer> makeTwoStep(const Mesh2& mesh, const std::vector<MeshPin>& pins,
                                               const MethodParameters&) {
  return std::make_shared<const TwoStepArapDeformer>(mesh, pins);
}

template <MlsVariant variant>
std::shared_ptr<const PinDeformer> makeMls(const Mesh2& mesh, const std::vector<MeshPin>& pins,
                                           const MethodParameters& parameters) {
  return std::make_shared<const MlsDeformer>(restOfPins(mesh, pins), mesh.vertices,
                                             MlsOptions{variant, parameters.alpha});
}

std::shared_ptr<const PinDeformer> makeAffine(const Mesh2& mesh, const std::vector<MeshPin>& pins,
                                              const MethodParameters&) {
  return std::make_shared<const AffineInterpolant>(restOfPins(mesh, pins), mesh.vertices);
}

std::shared_ptr<const PinDeformer> makeTps(const Mesh2& mesh, const std::vector<MeshPin>& pins,
                                           const MethodParameters& parameters) {
  return std::make_shared<const ThinPlateSpline>(restOfPins(mesh, pins), mesh.vertices,
                                                 parameters.regularization);
}

}  // namespace

const std::vector<DeformMethod>& deformMethods() {
  using D = MethodDriver;
  // name, driver, dense, reads alpha, reads regularization, factory
  static const std::vector<DeformMethod> methods = {
      {"arap", D::SessionArap},
      {"arap-two-step", D::Pins, false, false, false, makeTwoStep},
      {"lbs", D::Handles},
      {"mls-rigid", D::Pins, true, true, false, makeMls<MlsVariant::Rigid>},
      {"mls-similarity", D::Pins, true, true, false, makeMls<MlsVariant::Similarity>},
      {"mls-affine", D::Pins, true, true, false, makeMls<MlsVariant::Affine>},
      {"affine", D::Pins, false, false, false, makeAffine},
      {"tps", D::Pins, true, false, true, makeTps},
  };
  return methods;
}

const DeformMethod& deformMethod(const std::string& name) {
  for (const DeformMethod& method : deformMethods())
    if (name == method.name) return method;
  throw std::invalid_argument("unknown method " + name);
}

const std::vector<proto::DeformMethodSyntax>& deformMethodSyntax() {
  static const std::vector<proto::DeformMethodSyntax> syntax = [] {
    std::vector<proto::DeformMethodSyntax> list;
    for (const DeformMethod& method : deformMethods())
      list.push_back({method.name, method.driver == MethodDriver::Handles});
    return list;
  }();
  return syntax;
}

std::string precomputationKey(const DeformMethod& method, const MethodParameters& parameters) {
  std::string key = method.name;
  char text[64];
  if (method.readsAlpha) {
    std::snprintf(text, sizeof text, "|alpha=%.17g", parameters.alpha);
    key += text;
  }
  if (method.readsRegularization) {
    std::snprintf(text, sizeof text, "|lambda=%.17g", parameters.regularization);
    key += text;
  }
  return key;
}

}  // namespace deform::server

#include "server/pin_methods.h"

#include <chrono>
#include <cstdio>
#include <stdexcept>
#include <type_traits>

#include "core/methods/baselines.h"
#include "core/methods/mls.h"
#include "core/methods/two_step_arap.h"

namespace deform::server {

namespace {

using Clock = std::chrono::steady_clock;

/// A method object built from a core deformer `D`, timed.
template <class D>
class Wrapped final : public PinMethod {
 public:
  template <class Make>
  explicit Wrapped(Make&& make) {
    const Clock::time_point start = Clock::now();
    deformer_ = make();
    precomputeMs_ = std::chrono::duration<double, std::milli>(Clock::now() - start).count();
  }
  Eigen::MatrixX2d deform(const Eigen::MatrixX2d& targets) const override {
    if constexpr (std::is_same_v<D, TwoStepArapDeformer>)
      return deformer_->solve(targets);
    else
      return deformer_->deform(targets);
  }

 private:
  std::unique_ptr<const D> deformer_;
};

Eigen::MatrixX2d restOfPins(const Mesh2& mesh, const std::vector<int>& pins) {
  Eigen::MatrixX2d rest(static_cast<Eigen::Index>(pins.size()), 2);
  for (std::size_t p = 0; p < pins.size(); ++p)
    rest.row(static_cast<Eigen::Index>(p)) = mesh.vertices.row(pins[p]);
  return rest;
}

}  // namespace

std::string pinMethodKey(const std::string& method, const PinMethodParameters& parameters) {
  char text[64];
  if (method.rfind("mls-", 0) == 0) {
    std::snprintf(text, sizeof text, "|alpha=%.17g", parameters.alpha);
    return method + text;
  }
  if (method == "tps") {
    std::snprintf(text, sizeof text, "|lambda=%.17g", parameters.regularization);
    return method + text;
  }
  return method;
}

std::shared_ptr<const PinMethod> makePinMethod(const std::string& method,
                                               const PinMethodParameters& parameters,
                                               const Mesh2& mesh, const std::vector<int>& pins) {
  if (method == "arap-two-step")
    return std::make_shared<const Wrapped<TwoStepArapDeformer>>(
        [&] { return std::make_unique<const TwoStepArapDeformer>(mesh, pins); });
  const Eigen::MatrixX2d rest = restOfPins(mesh, pins);
  if (method.rfind("mls-", 0) == 0) {
    MlsOptions options;
    options.alpha = parameters.alpha;
    if (method == "mls-rigid")
      options.variant = MlsVariant::Rigid;
    else if (method == "mls-similarity")
      options.variant = MlsVariant::Similarity;
    else if (method == "mls-affine")
      options.variant = MlsVariant::Affine;
    else
      throw std::invalid_argument("unknown method " + method);
    return std::make_shared<const Wrapped<MlsDeformer>>(
        [&] { return std::make_unique<const MlsDeformer>(rest, mesh.vertices, options); });
  }
  if (method == "affine")
    return std::make_shared<const Wrapped<AffineInterpolant>>(
        [&] { return std::make_unique<const AffineInterpolant>(rest, mesh.vertices); });
  if (method == "tps")
    return std::make_shared<const Wrapped<ThinPlateSpline>>([&] {
      return std::make_unique<const ThinPlateSpline>(rest, mesh.vertices,
                                                     parameters.regularization);
    });
  throw std::invalid_argument("unknown method " + method);
}

}  // namespace deform::server

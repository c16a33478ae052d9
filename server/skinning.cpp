#include "server/skinning.h"

#include <algorithm>

#include "core/skinning/bbw.h"

namespace deform::server {

Skinning::Skinning(const Mesh2& rest, std::vector<Handle> handles, Eigen::MatrixXd weights,
                   proto::WeightsReport report)
    : handles(std::move(handles)),
      weights(std::move(weights)),
      report(report),
      blend(rest.vertices, this->weights) {}

std::shared_ptr<const Skinning> computeSkinning(const Mesh2& mesh, std::vector<Handle> handles,
                                                const std::function<bool()>& cancelled,
                                                const std::function<void(double)>& progress) {
  BbwOptions options;
  options.progress = progress;
  options.cancelled = cancelled;
  BbwResult result = boundedBiharmonicWeights(mesh, handles, options);
  const proto::WeightsReport report{result.kktResidual, result.iterations, result.converged,
                                    result.milliseconds};
  return std::make_shared<const Skinning>(mesh, std::move(handles), std::move(result.weights),
                                          report);
}

bool sameHandle(const Handle& a, const Handle& b) {
  return a.type == b.type && a.vertices == b.vertices && a.restFrom == b.restFrom &&
         a.restTo == b.restTo;
}

bool sameHandles(const std::vector<Handle>& a, const std::vector<Handle>& b) {
  return std::equal(a.begin(), a.end(), b.begin(), b.end(), sameHandle);
}

}  // namespace deform::server

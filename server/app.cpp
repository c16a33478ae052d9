#include "server/app.h"

#include "core/mesh/mesh.h"
#include "core/mesh/shapes.h"
#include "server/http/replies.h"

namespace deform::server {

App::App(AppOptions options)
    : options_(std::move(options)),
      store_(std::make_unique<SessionStore>(storeOptions())),
      jobs_(std::make_unique<JobRegistry>(options_.jobs)),
      web_(options_.webDir),
      weights_(*store_, *jobs_, metrics_),
      guard_(options_),
      context_{options_, options_.limits, *store_, *jobs_, metrics_, weights_, guard_, {}, nullptr},
      meta_(context_),
      shapes_(context_),
      deform_(context_),
      skinning_(context_),
      poses_(context_),
      render_(context_) {
  registerRoutes();
  // Handles stored without weights get their job back when their session
  // is first read (nothing is read at start-up).
  store_->setLoadHook([this](const std::shared_ptr<Session>& session) { weights_.resume(session); });
  if (options_.createSample) ensureSample();
}

App::~App() {
  store_->setLoadHook({});
  weights_.stop();
  jobs_.reset();
}

void App::registerRoutes() {
  const auto route = [this](const char* method, const char* pattern, const auto& api, auto member) {
    router_.add(method, pattern, [&api, member](const Request& r) { return (api.*member)(r); });
  };
  route("GET", "/healthz", meta_, &MetaApi::health);
  route("GET", "/metrics", meta_, &MetaApi::metrics);
  route("GET", "/v1/openapi.json", meta_, &MetaApi::openApi);
  route("GET", "/v1/schemas/{name}", meta_, &MetaApi::schema);
  route("POST", "/v1/shapes", shapes_, &ShapesApi::create);
  route("GET", "/v1/shapes", shapes_, &ShapesApi::list);
  route("GET", "/v1/sample", shapes_, &ShapesApi::sample);
  route("GET", "/v1/shapes/{id}", shapes_, &ShapesApi::get);
  route("DELETE", "/v1/shapes/{id}", shapes_, &ShapesApi::remove);
  route("PUT", "/v1/shapes/{id}/pins", deform_, &DeformApi::setPins);
  route("POST", "/v1/shapes/{id}/deform", deform_, &DeformApi::deform);
  route("PUT", "/v1/shapes/{id}/handles", skinning_, &SkinningApi::setHandles);
  route("GET", "/v1/shapes/{id}/weights", skinning_, &SkinningApi::getWeights);
  route("GET", "/v1/shapes/{id}/weights/{j}.png", skinning_, &SkinningApi::weightsImage);
  route("GET", "/v1/shapes/{id}/image", shapes_, &ShapesApi::sourceImage);
  route("POST", "/v1/shapes/{id}/remesh", shapes_, &ShapesApi::remesh);
  route("POST", "/v1/shapes/{id}/poses", poses_, &PosesApi::store);
  route("GET", "/v1/shapes/{id}/poses", poses_, &PosesApi::list);
  route("GET", "/v1/shapes/{id}/poses/{name}", poses_, &PosesApi::get);
  route("DELETE", "/v1/shapes/{id}/poses/{name}", poses_, &PosesApi::remove);
  route("POST", "/v1/shapes/{id}/interpolate", poses_, &PosesApi::interpolate);
  route("POST", "/v1/warp", render_, &RenderApi::warp);
  route("POST", "/v1/shapes/{id}/render", render_, &RenderApi::render);
  route("GET", "/v1/shapes/{id}/render.png", render_, &RenderApi::renderCurrent);
  route("GET", "/v1/jobs/{id}", skinning_, &SkinningApi::getJob);
  router_.setFallback([this](const Request& r) { return web_.serve(r); });
  router_.setMiddleware([this](const Request& r, const Handler& next) {
    return guard_.admit(r, [&](const Request& admitted) { return accounted(admitted, next); });
  });
}

Response App::accounted(const Request& request, const Handler& next) const {
  const Clock::time_point start = Clock::now();
  Response response = next(request);
  metrics_.observeRequest(response.route, request.method, response.status,
                          millisecondsSince(start) / 1000);
  // What a request builds is dropped from others once memory is over budget.
  if (request.method != "GET" && request.method != "HEAD") store_->trimToBudget();
  return response;
}

SessionStoreOptions App::storeOptions() const {
  SessionStoreOptions store;
  store.dataDir = options_.dataDir;
  store.url = options_.storeUrl;
  store.flushInterval = options_.flushInterval;
  store.memoryBudgetBytes = options_.memoryBudgetBytes;
  store.idleExpiry = options_.idleExpiry;
  store.writeFile = options_.writeFile;
  return store;
}

void App::ensureSample() {
  // The sample's id is a setting of the store, so that a start reads no
  // other session and replicas sharing a store agree on one sample.
  const std::string recorded = store_->claim(kSampleKey, "");
  if (!recorded.empty())
    if (const auto session = store_->find(recorded)) {
      context_.sampleId = session->id();
      return;
    }
  // A 400×100 bar in pixel units with 10-pixel cells, placed to show in an
  // 800×600 view (y down).
  Mesh2 bar = makeGrid(41, 11, 200, 250, 600, 350);
  MeshReport report = validateMesh(bar);
  auto sample = store_->create(kSampleShapeName, std::move(bar), std::move(report), nullptr, {},
                               /*keep=*/true);
  const std::string winner = store_->claim(kSampleKey, sample->id(), recorded);
  if (winner != sample->id())
    if (auto theirs = store_->find(winner)) {
      // Another replica made one at the same time.
      store_->remove(sample->id());
      sample = std::move(theirs);
    }
  context_.sampleId = sample->id();
}

}  // namespace deform::server

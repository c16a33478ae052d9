#pragma once
/// The API: every route, registered in one place, with thin handlers that
/// parse with proto, call the core and the session store, and serialize.

#include <atomic>
#include <chrono>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "proto/image_codec.h"
#include "proto/pose_codec.h"
#include "server/http.h"
#include "server/jobs.h"
#include "server/metrics.h"
#include "server/session_store.h"
#include "server/static_files.h"

namespace deform::server {

/// Limits on what a client may ask for.
struct ApiLimits {
  /// Largest mesh accepted, in vertices.
  int maxVertices = 2'000'000;
  /// Most pins in one pin set.
  int maxPins = 100'000;
  /// Largest weight table, in vertices × handles (8 bytes each, in memory
  /// and on disk: 32M is 256 MB; 390,625 vertices × 256 handles, 100M,
  /// made no progress in 75 s). The handle count itself is limited by the
  /// request parser (proto::kMaxHandles).
  std::int64_t maxWeightEntries = 32'000'000;
  /// Largest mesh accepted, in triangles.
  int maxTriangles = 4'000'000;
  /// Most background jobs queued or running at once; a handle set that
  /// would need one more is answered 429 with Retry-After.
  int maxJobs = 32;
  /// Largest uploaded picture, in pixels (at most deform::kMaxImagePixels).
  long long maxImagePixels = 64'000'000;
  /// Range of interpolation times and most frames per request.
  proto::InterpolationLimits interpolation;
  /// Largest dense precomputation of a mesh-free method (MLS, tps), in
  /// vertices × pins (8 doubles each at most: 20M is about 1.3 GB).
  std::int64_t maxDenseEntries = 20'000'000;
  /// Largest answer of an interpolation, in frames × vertices (JSON or
  /// binary), and in frames × pixels for its pictures.
  std::int64_t maxFrameVertices = 20'000'000;
  /// The same for a JSON answer (about 40 bytes of text a vertex: 2M is
  /// 80 MB).
  std::int64_t maxJsonFrameVertices = 2'000'000;
  std::int64_t maxFramePixels = 64'000'000;
  /// Largest per-pin depth assignment, in triangles × pins (the nearest pin
  /// of each triangle is found by a scan).
  std::int64_t maxPinDepthWork = 200'000'000;
  /// Largest total size of a session's stored poses, in vertices.
  std::int64_t maxPoseVertices = 16'000'000;
  /// Most control points of an image warp, and its largest work: grid
  /// nodes ((width / cell + 1) × (height / cell + 1)) × control points.
  /// 400M is a 16-megapixel picture at cell 8 with 1,600 points, or
  /// 1,000 points at cell 4: seconds, not minutes.
  int maxWarpPoints = 1'000;
  std::int64_t maxWarpWork = 400'000'000;
};

struct AppOptions {
  /// Session store root; empty keeps sessions in memory.
  std::filesystem::path dataDir;
  /// Directory served at "/"; a missing one serves nothing.
  std::filesystem::path webDir;
  ApiLimits limits;
  /// Create the "sample-bar" session when the store has none of that name.
  bool createSample = true;
  std::chrono::milliseconds flushInterval{1000};
  /// Handle sets whose weights cost more than this, in vertices × handles,
  /// are computed by a background job (PUT handles answers 202 with the job);
  /// smaller ones are computed in the request (200). Measured on two cores
  /// (deform-skinning-bench): 976 vertices × 4 handles take about 0.04 s,
  /// 9,850 × 4 about 0.45 s and × 16 a few seconds; 5,000 keeps requests far
  /// under a second even on a loaded machine, and shows progress for the rest.
  /// 0 sends every handle set to a job.
  std::int64_t backgroundWeightsWork = 5'000;
  /// The job threads.
  JobRegistryOptions jobs;
  /// When not empty, every /v1 request must carry `Authorization: Bearer
  /// <apiKey>` (401 otherwise); /healthz and the page stay open.
  std::string apiKey;
  /// Browser origins allowed to call the API (CORS); "*" allows any.
  std::vector<std::string> corsOrigins;
  /// Whether GET /v1/shapes lists every session (403 forbidden otherwise):
  /// ids are the only secret of a session on a server without an API key.
  bool listShapes = true;
  /// Resident memory above which the least recently used sessions'
  /// precomputations are dropped (SessionStore::trimToBudget); 0: none.
  std::size_t memoryBudgetBytes = 0;
  /// Sessions unused for this long are deleted; 0: never. The sample shape
  /// is kept.
  std::chrono::seconds idleExpiry{0};
  /// Host names (the Host header without its port) answered; "*" any. When
  /// empty and `loopbackOnly`, only loopback names are (DNS rebinding: a page
  /// on a name resolving to 127.0.0.1 would otherwise reach the server as
  /// its own origin). Other names get 403.
  std::vector<std::string> allowedHosts;
  /// The server listens on a loopback address only.
  bool loopbackOnly = false;
  /// The listing is for this machine's own clients only: a request that a
  /// proxy forwarded (X-Forwarded-For or Forwarded naming a client that is
  /// not the loopback) gets 403 (--list-shapes auto on a loopback address
  /// without a key, behind nginx).
  bool listShapesLocalOnly = false;
  /// SessionStoreOptions::writeFile: how the store writes its files (empty:
  /// atomically to disk); a seam for tests of a full or failing disk.
  std::function<void(const std::filesystem::path&, const std::string&)> writeFile;
};

/// Name of the sample shape created at start-up.
inline constexpr const char* kSampleShapeName = "sample-bar";
/// Version reported by /healthz.
extern const char* const kServiceVersion;

class App {
 public:
  /// Opens the store (loading stored sessions) and creates the sample shape.
  explicit App(AppOptions options);
  /// Stops the weight jobs: queued ones are dropped, running ones stop at
  /// their next cancellation check. Their handles are on disk without
  /// weights, and the next start computes them again (resumeWeights).
  ~App();
  App(const App&) = delete;
  App& operator=(const App&) = delete;

  /// Routes of the API, for an HttpServer or for calling directly in tests.
  const Router& router() const { return router_; }
  SessionStore& store() { return *store_; }
  /// Background jobs (weight computations).
  JobRegistry& jobs() { return *jobs_; }
  /// Id of the "sample-bar" session ("" when none was created or found).
  const std::string& sampleShapeId() const { return sampleId_; }
  /// The HTTP server's queue counters, reported by /metrics (none by default).
  void setHttpQueueStats(const HttpQueueStats* stats) { httpStats_ = stats; }

 private:
  Response health(const Request& request) const;
  Response openApi(const Request& request) const;
  Response schema(const Request& request) const;
  Response createShape(const Request& request);
  Response listShapes(const Request& request) const;
  Response sampleShape(const Request& request) const;
  Response getShape(const Request& request) const;
  Response deleteShape(const Request& request);
  Response setPins(const Request& request);
  Response deform(const Request& request);
  Response setHandles(const Request& request);
  Response getJob(const Request& request) const;
  Response getWeights(const Request& request) const;
  Response weightsImage(const Request& request) const;
  Response sourceImage(const Request& request) const;
  Response storePose(const Request& request);
  Response listPoses(const Request& request) const;
  Response getPose(const Request& request) const;
  Response deletePose(const Request& request);
  Response interpolate(const Request& request) const;
  Response warp(const Request& request) const;
  Response metrics(const Request& request) const;
  Response render(const Request& request) const;
  Response renderCurrent(const Request& request) const;

  /// A session from an uploaded picture: decoded, traced, meshed, stored
  /// with the picture's bytes.
  /// @param bytes   the picture as uploaded
  /// @param params  the mesher's parameters (proto::parseCutoutParameters)
  Response createCutout(const std::string& bytes, const proto::Json& params);
  Response renderPng(Session& session, const proto::RenderRequest& input) const;

  Response deformLbs(const Request& request, Session& session,
                     const std::vector<proto::TransformSpec>& transforms,
                     std::chrono::steady_clock::time_point start);
  /// Computes the weights of handle set `generation` and installs them in
  /// the session, if it is still there and the set still current.
  /// @return the handles response
  /// @throws proto::ApiError 404 not_found (the shape was deleted meanwhile),
  ///         409 superseded (a newer handle set replaced it); NumericalFailure
  proto::Json computeWeights(const std::shared_ptr<Session>& session, std::vector<Handle> handles,
                             std::uint64_t generation,
                             const JobRegistry::Progress& progress) const;
  /// Starts a job computing the weights of handle set `generation`; returns its id.
  std::string startWeightsJob(const std::shared_ptr<Session>& session, std::vector<Handle> handles,
                              std::uint64_t generation) const;

  /// Host, origin, authorization and CORS around every route.
  Response guard(const Request& request, const Handler& next) const;
  /// Whether the request's Host is one this server answers to.
  bool hostAllowed(const Request& request) const;
  /// Whether a proxy forwarded the request for a client that is not on this
  /// machine (the last X-Forwarded-For entry, or Forwarded's last for=).
  static bool forwardedFromElsewhere(const Request& request);

  SessionStoreOptions storeOptions();
  void ensureSample();
  /// Starts jobs for restored handles whose weights were not stored.
  void resumeWeights();
  /// Starts the job for handles without weights and without a job here (the
  /// weights were not stored, or another server sharing the store was
  /// computing them when this one read the session).
  void resumeWeights(const std::shared_ptr<Session>& session) const;
  /// The session's weights (Session::skinning), restarting their job first
  /// when no one here is computing them.
  std::shared_ptr<const Skinning> weightsOf(Session& session) const;

  AppOptions options_;
  std::unique_ptr<SessionStore> store_;
  // After store_, so that it goes first: running jobs use the store.
  std::unique_ptr<JobRegistry> jobs_;
  StaticFiles web_;
  /// Request and precomputation timings for GET /metrics.
  mutable Metrics metrics_;
  Router router_;
  std::string sampleId_;
  /// Set by the destructor: running weight computations give up.
  std::atomic<bool> stopping_{false};
  const HttpQueueStats* httpStats_ = nullptr;
};

}  // namespace deform::server

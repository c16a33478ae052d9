#pragma once
/// What an App is started with: the limits on requests, the store, the
/// access policy and the background jobs.

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "proto/pose_codec.h"
#include "server/jobs.h"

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
  /// A PostgreSQL connection URI: sessions are kept there instead of dataDir.
  std::string storeUrl;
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

}  // namespace deform::server

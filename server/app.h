#pragma once
/// The API: every route, registered in one place, with thin handlers that
/// parse with proto, call the core and the session store, and serialize.

#include <filesystem>
#include <memory>
#include <string>

#include "server/http.h"
#include "server/session_store.h"
#include "server/static_files.h"

namespace deform::server {

/// Limits on what a client may ask for.
struct ApiLimits {
  /// Largest mesh accepted, in vertices.
  int maxVertices = 2'000'000;
  /// Most pins in one pin set.
  int maxPins = 100'000;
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
};

/// Name of the sample shape created at start-up.
inline constexpr const char* kSampleShapeName = "sample-bar";
/// Version reported by /healthz.
extern const char* const kServiceVersion;

class App {
 public:
  /// Opens the store (loading stored sessions) and creates the sample shape.
  explicit App(AppOptions options);

  /// Routes of the API, for an HttpServer or for calling directly in tests.
  const Router& router() const { return router_; }
  SessionStore& store() { return *store_; }
  /// Id of the "sample-bar" session ("" when none was created or found).
  const std::string& sampleShapeId() const { return sampleId_; }

 private:
  Response health(const Request& request) const;
  Response openApi(const Request& request) const;
  Response schema(const Request& request) const;
  Response createShape(const Request& request);
  Response listShapes(const Request& request) const;
  Response getShape(const Request& request) const;
  Response deleteShape(const Request& request);
  Response setPins(const Request& request);
  Response deform(const Request& request);

  void ensureSample();

  AppOptions options_;
  std::unique_ptr<SessionStore> store_;
  StaticFiles web_;
  Router router_;
  std::string sampleId_;
};

}  // namespace deform::server

// deform-server: the shape-deformation HTTP service.
#include <pthread.h>
#include <spdlog/spdlog.h>

#include <csignal>
#include <cstdio>
#include <cstdlib>

#include "server/app.h"
#include "server/config.h"
#include "server/http.h"
#include "server/logging.h"

namespace {

/// Blocks SIGINT and SIGTERM before any thread exists. Libraries start
/// threads from their initializers, before main (OpenBLAS its pool); a stop
/// signal delivered to one of those while main is not in sigwait (loading
/// the store, or shutting down) would end the process at once, unflushed.
/// Run from .preinit_array, ahead of every shared library's initializer;
/// every thread inherits the mask.
void blockStopSignals(int, char**, char**) {
  sigset_t stopSignals;
  sigemptyset(&stopSignals);
  sigaddset(&stopSignals, SIGINT);
  sigaddset(&stopSignals, SIGTERM);
  sigprocmask(SIG_BLOCK, &stopSignals, nullptr);
}

using InitFunction = void (*)(int, char**, char**);
[[gnu::section(".preinit_array"), gnu::used]] InitFunction blockStopSignalsEarly = blockStopSignals;

/// The App's options from the command line and environment.
deform::server::AppOptions appOptionsOf(const deform::server::ServerConfig& config) {
  using namespace deform::server;
  AppOptions appOptions;
  appOptions.dataDir = config.dataDir;
  appOptions.storeUrl = config.storeUrl;
  appOptions.webDir = config.webDir;
  appOptions.limits.maxImagePixels = config.maxImageMegapixels * 1'000'000ll;
  appOptions.apiKey = config.apiKey;
  appOptions.corsOrigins = config.corsOrigins;
  appOptions.listShapes = listsShapes(config);
  appOptions.loopbackOnly = isLoopbackHost(config.host);
  appOptions.allowedHosts = config.allowedHosts;
  appOptions.listShapesLocalOnly =
      config.listShapes == ListShapes::Auto && config.apiKey.empty() && appOptions.loopbackOnly;
  appOptions.memoryBudgetBytes = config.memoryBudgetMb << 20;
  appOptions.idleExpiry = std::chrono::seconds(config.idleExpirySeconds);
  return appOptions;
}

/// The HTTP front's options from the command line and environment.
deform::server::HttpServerOptions httpOptionsOf(const deform::server::ServerConfig& config) {
  using namespace deform::server;
  HttpServerOptions httpOptions;
  httpOptions.host = config.host;
  httpOptions.port = config.port;
  httpOptions.threads = config.threads;
  httpOptions.maxBodyBytes = config.maxBodyMb << 20;
  httpOptions.maxQueued = config.maxQueue;
  httpOptions.maxQueueWait = std::chrono::seconds(config.queueWaitSeconds);
  httpOptions.ioTimeout = std::chrono::seconds(config.ioTimeoutSeconds);
  return httpOptions;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace deform::server;
  ConfigResult parsed;
  try {
    parsed =
        parseConfig({argv + 1, argv + argc}, [](const char* name) { return std::getenv(name); });
  } catch (const ConfigError& e) {
    std::fprintf(stderr, "deform-server: %s\n", e.what());
    return 2;
  }
  if (parsed.help) {
    std::fputs(helpText().c_str(), stdout);
    return 0;
  }
  const ServerConfig& config = parsed.config;
  configureLogging(config.jsonLogs ? LogFormat::Json : LogFormat::Text);

  // Blocked in every thread since before main (blockStopSignals; again here
  // at no cost); main takes the first with sigwait and shuts down in order.
  // Those that come before, or during the shutdown, stay pending.
  sigset_t stopSignals;
  sigemptyset(&stopSignals);
  sigaddset(&stopSignals, SIGINT);
  sigaddset(&stopSignals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &stopSignals, nullptr);

  try {
    App app(appOptionsOf(config));
    HttpServer server(app.router(), httpOptionsOf(config));
    app.setHttpQueueStats(&server.queueStats());
    server.start();
    std::printf("deform-server listening on http://%s:%d/%s\n", config.host.c_str(), server.port(),
                config.apiKey.empty() ? "" : "#key=<the API key>");
    std::printf("sample shape: %s (GET /v1/shapes/%s)\n", app.sampleShapeId().c_str(),
                app.sampleShapeId().c_str());
    std::fflush(stdout);

    int signal = 0;
    sigwait(&stopSignals, &signal);
    spdlog::info("signal {}: stopping", signal);
    server.stop();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "deform-server: %s\n", e.what());
    return 1;
  }
  return 0;
}

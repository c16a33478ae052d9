#pragma once
/// Command-line and environment configuration of deform-server.

#include <cstddef>
#include <filesystem>
#include <functional>
#include <stdexcept>
#include <string>
#include <vector>

namespace deform::server {

/// When GET /v1/shapes lists every session.
enum class ListShapes {
  /// When an API key is required (the lister is then authenticated), or when
  /// the server listens on a loopback address only (its one user's machine).
  Auto,
  On,
  Off,
};

struct ServerConfig {
  std::string host = "127.0.0.1";
  int port = 8080;
  std::filesystem::path dataDir = "./data";
  /// A PostgreSQL URL; empty: sessions are kept in dataDir.
  std::string storeUrl;
  int threads = 32;
  /// The web page's directory; by default the source tree's web/ folder.
  std::filesystem::path webDir = defaultWebDir();
  /// Request body limit, MiB.
  std::size_t maxBodyMb = 256;
  /// Largest uploaded picture, in megapixels (10⁶ pixels).
  int maxImageMegapixels = 64;
  /// When set, every /v1 request needs `Authorization: Bearer <apiKey>`.
  std::string apiKey;
  /// Origins whose pages may call the API from a browser (CORS), e.g.
  /// "https://app.example.com"; "*" allows any. Empty: same origin only.
  std::vector<std::string> corsOrigins;
  /// Log lines as text (default) or as JSON objects.
  bool jsonLogs = false;
  /// Connections that may wait for a worker thread (then 503).
  std::size_t maxQueue = 256;
  /// Longest wait for a worker before a 503, seconds.
  int queueWaitSeconds = 10;
  /// Socket read/write timeout, seconds.
  int ioTimeoutSeconds = 30;
  /// Resident memory budget, MiB; 0: none.
  std::size_t memoryBudgetMb = 0;
  /// Idle-session expiry, seconds; 0: never.
  long long idleExpirySeconds = 0;
  ListShapes listShapes = ListShapes::Auto;
  /// Host names (the Host header without its port) the server answers to;
  /// "*" any. Empty: any when it listens on all addresses, and only
  /// loopback names (localhost, 127.x.y.z, ::1) when it listens on a
  /// loopback address, so that a page on another name resolving to
  /// 127.0.0.1 (DNS rebinding) cannot use it.
  std::vector<std::string> allowedHosts;

  static std::filesystem::path defaultWebDir();
};

/// A bad flag or value; main prints it and exits with status 2.
struct ConfigError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

/// What the command line asks for.
struct ConfigResult {
  ServerConfig config;
  /// --help was given: print helpText() and exit 0.
  bool help = false;
};

/// Reads the configuration: each setting from its flag (`--port 9000` or
/// `--port=9000`), else its environment variable (DEFORM_PORT), else the
/// default. Flags: --host, --port, --data-dir, --threads, --web-dir,
/// --max-body-mb, --max-image-mpx, --api-key, --cors-origins, --log-format,
/// --max-queue, --queue-wait, --io-timeout, --memory-budget-mb, --idle-expiry,
/// --list-shapes, --allowed-hosts, --help.
/// @param args    the arguments after the program name
/// @param getenv  environment lookup (returns null when unset)
/// @throws ConfigError on an unknown flag, a missing or malformed value, or a
///         value out of range (port 0–65535, threads 1–256, max body 1–16384 MiB, images 1–64 Mpx)
ConfigResult parseConfig(const std::vector<std::string>& args,
                         const std::function<const char*(const char*)>& getenv);

/// Whether GET /v1/shapes lists sessions under this configuration
/// (ListShapes::Auto resolved: an API key, or a loopback host).
bool listsShapes(const ServerConfig& config);

/// Whether a host name or address is the loopback: localhost (and names
/// under .localhost), 127.0.0.0/8, ::1 (with or without brackets).
bool isLoopbackHost(const std::string& host);

/// Usage text listing every flag, its variable and its default.
std::string helpText();

}  // namespace deform::server

#include "server/config.h"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <iterator>
#include <map>

namespace deform::server {
namespace {

struct Setting {
  const char* flag;
  const char* variable;
  const char* valueName;
  const char* description;
};

const Setting kSettings[] = {
    {"--host", "DEFORM_HOST", "ADDRESS", "address to listen on"},
    {"--port", "DEFORM_PORT", "PORT", "port to listen on (0 picks a free one)"},
    {"--data-dir", "DEFORM_DATA_DIR", "DIR", "where sessions are stored (without --store)"},
    {"--store", "DEFORM_STORE", "URL",
     "keep sessions in PostgreSQL instead: postgres://user@host/db (prefer the variable when "
     "the URL has a password)"},
    {"--threads", "DEFORM_THREADS", "N", "request worker threads"},
    {"--web-dir", "DEFORM_WEB_DIR", "DIR", "directory of the web page served at /"},
    {"--max-body-mb", "DEFORM_MAX_BODY_MB", "MIB", "largest accepted request body, MiB"},
    {"--max-image-mpx", "DEFORM_MAX_IMAGE_MPX", "MPX", "largest uploaded picture, megapixels"},
    {"--api-key", "DEFORM_API_KEY", "KEY",
     "require Authorization: Bearer KEY on /v1 (prefer the variable)"},
    {"--cors-origins", "DEFORM_CORS_ORIGINS", "LIST",
     "origins allowed to call from browsers, comma-separated, or *"},
    {"--log-format", "DEFORM_LOG_FORMAT", "FORMAT", "text, or json for one JSON object per line"},
    {"--max-queue", "DEFORM_MAX_QUEUE", "N",
     "complete requests that may wait for a worker; more are answered 503"},
    {"--queue-wait", "DEFORM_QUEUE_WAIT", "SECONDS",
     "a request that waited longer for a worker is answered 503"},
    {"--io-timeout", "DEFORM_IO_TIMEOUT", "SECONDS",
     "disconnect a client that reads nothing of its answer for this long (a request's head "
     "must arrive within 10 s, its body within 20 s plus 1 s per 16 KiB)"},
    {"--memory-budget-mb", "DEFORM_MEMORY_BUDGET_MB", "MIB",
     "resident memory above which the least recently used sessions' factorizations are "
     "dropped (0: none)"},
    {"--idle-expiry", "DEFORM_IDLE_EXPIRY", "SECONDS",
     "delete sessions unused for this long, files and all (0: never)"},
    {"--list-shapes", "DEFORM_LIST_SHAPES", "WHEN",
     "GET /v1/shapes lists every session: on, off, or auto (with an API key, or on a loopback "
     "host to a client that is not behind a proxy)"},
    {"--allowed-hosts", "DEFORM_ALLOWED_HOSTS", "NAMES",
     "comma-separated host names the server answers to (the Host header), * for any; by "
     "default loopback names only when listening on a loopback address, else any"},
};

long long parseInteger(const std::string& text, const std::string& name, long long low,
                       long long high) {
  long long value = 0;
  const char* end = text.data() + text.size();
  const auto [ptr, error] = std::from_chars(text.data(), end, value);
  if (text.empty() || error != std::errc() || ptr != end)
    throw ConfigError(name + ": \"" + text + "\" is not an integer");
  if (value < low || value > high)
    throw ConfigError(name + ": " + text + " is outside [" + std::to_string(low) + ", " +
                      std::to_string(high) + "]");
  return value;
}

/// "a, b,c" → {"a", "b", "c"}, blanks around the items dropped.
std::vector<std::string> commaList(const std::string& value) {
  std::vector<std::string> items;
  std::size_t begin = 0;
  while (begin <= value.size()) {
    const std::size_t end = std::min(value.find(',', begin), value.size());
    std::string item = value.substr(begin, end - begin);
    item.erase(0, item.find_first_not_of(' '));
    item.erase(item.find_last_not_of(' ') + 1);
    if (!item.empty()) items.push_back(item);
    begin = end + 1;
  }
  return items;
}

void apply(ServerConfig& config, const std::string& flag, const std::string& name,
           const std::string& value) {
  if (flag == "--host") {
    if (value.empty()) throw ConfigError(name + ": the host is empty");
    config.host = value;
  } else if (flag == "--port") {
    config.port = static_cast<int>(parseInteger(value, name, 0, 65535));
  } else if (flag == "--data-dir") {
    if (value.empty()) throw ConfigError(name + ": the directory is empty");
    config.dataDir = value;
  } else if (flag == "--store") {
    if (value.rfind("postgres://", 0) != 0 && value.rfind("postgresql://", 0) != 0)
      throw ConfigError(name + ": \"" + value.substr(0, value.find(':')) +
                        "\" is not a store: give a postgres:// or postgresql:// URL");
    config.storeUrl = value;
  } else if (flag == "--threads") {
    config.threads = static_cast<int>(parseInteger(value, name, 1, 256));
  } else if (flag == "--web-dir") {
    if (value.empty()) throw ConfigError(name + ": the directory is empty");
    config.webDir = value;
  } else if (flag == "--max-body-mb") {
    config.maxBodyMb = static_cast<std::size_t>(parseInteger(value, name, 1, 16384));
  } else if (flag == "--max-image-mpx") {
    config.maxImageMegapixels = static_cast<int>(parseInteger(value, name, 1, 64));
  } else if (flag == "--api-key") {
    if (value.size() < 16) throw ConfigError(name + ": an API key needs at least 16 characters");
    config.apiKey = value;
  } else if (flag == "--log-format") {
    if (value != "text" && value != "json")
      throw ConfigError(name + ": \"" + value + "\" is not text or json");
    config.jsonLogs = value == "json";
  } else if (flag == "--max-queue") {
    config.maxQueue = static_cast<std::size_t>(parseInteger(value, name, 1, 1'000'000));
  } else if (flag == "--queue-wait") {
    config.queueWaitSeconds = static_cast<int>(parseInteger(value, name, 1, 3600));
  } else if (flag == "--io-timeout") {
    config.ioTimeoutSeconds = static_cast<int>(parseInteger(value, name, 1, 3600));
  } else if (flag == "--memory-budget-mb") {
    config.memoryBudgetMb = static_cast<std::size_t>(parseInteger(value, name, 0, 1 << 24));
  } else if (flag == "--idle-expiry") {
    config.idleExpirySeconds = parseInteger(value, name, 0, 10ll * 365 * 24 * 3600);
  } else if (flag == "--list-shapes") {
    if (value == "auto")
      config.listShapes = ListShapes::Auto;
    else if (value == "on")
      config.listShapes = ListShapes::On;
    else if (value == "off")
      config.listShapes = ListShapes::Off;
    else
      throw ConfigError(name + ": \"" + value + "\" is not auto, on or off");
  } else if (flag == "--allowed-hosts") {
    config.allowedHosts = commaList(value);
  } else if (flag == "--cors-origins") {
    config.corsOrigins = commaList(value);
  }
}

std::string defaultValue(const ServerConfig& defaults, const std::string& flag) {
  if (flag == "--host") return defaults.host;
  if (flag == "--port") return std::to_string(defaults.port);
  if (flag == "--data-dir") return defaults.dataDir.string();
  if (flag == "--store") return "none: the data directory";
  if (flag == "--threads") return std::to_string(defaults.threads);
  if (flag == "--web-dir") return defaults.webDir.string();
  if (flag == "--max-image-mpx") return std::to_string(defaults.maxImageMegapixels);
  if (flag == "--api-key") return "none";
  if (flag == "--log-format") return defaults.jsonLogs ? "json" : "text";
  if (flag == "--cors-origins") return "none";
  if (flag == "--max-queue") return std::to_string(defaults.maxQueue);
  if (flag == "--queue-wait") return std::to_string(defaults.queueWaitSeconds);
  if (flag == "--io-timeout") return std::to_string(defaults.ioTimeoutSeconds);
  if (flag == "--memory-budget-mb") return std::to_string(defaults.memoryBudgetMb);
  if (flag == "--idle-expiry") return std::to_string(defaults.idleExpirySeconds);
  if (flag == "--list-shapes") return "auto";
  if (flag == "--allowed-hosts") return "auto";
  return std::to_string(defaults.maxBodyMb);
}

}  // namespace

std::filesystem::path ServerConfig::defaultWebDir() { return DEFORM_DEFAULT_WEB_DIR; }

ConfigResult parseConfig(const std::vector<std::string>& args,
                         const std::function<const char*(const char*)>& getenv) {
  ConfigResult result;
  std::map<std::string, std::string> flags;  // flag → value, the last occurrence wins
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& arg = args[i];
    if (arg == "--help" || arg == "-h") {
      result.help = true;
      continue;
    }
    const std::size_t equals = arg.find('=');
    const std::string flag = arg.substr(0, equals);
    const bool known = std::any_of(std::begin(kSettings), std::end(kSettings),
                                   [&](const Setting& s) { return flag == s.flag; });
    if (!known) throw ConfigError("unknown option " + arg + " (see --help)");
    if (equals != std::string::npos)
      flags[flag] = arg.substr(equals + 1);
    else if (i + 1 < args.size())
      flags[flag] = args[++i];
    else
      throw ConfigError(flag + " needs a value");
  }

  // A variable is only read (and checked) when its flag is absent.
  for (const Setting& setting : kSettings) {
    if (const auto it = flags.find(setting.flag); it != flags.end())
      apply(result.config, setting.flag, setting.flag, it->second);
    else if (const char* value = getenv(setting.variable))
      apply(result.config, setting.flag, setting.variable, value);
  }
  return result;
}

bool listsShapes(const ServerConfig& config) {
  switch (config.listShapes) {
    case ListShapes::On:
      return true;
    case ListShapes::Off:
      return false;
    case ListShapes::Auto:
      break;
  }
  return !config.apiKey.empty() || isLoopbackHost(config.host);
}

bool isLoopbackHost(const std::string& host) {
  std::string name = host;
  if (name.size() >= 2 && name.front() == '[' && name.back() == ']')
    name = name.substr(1, name.size() - 2);
  std::transform(name.begin(), name.end(), name.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  if (name == "localhost" || name == "::1" || name == "0:0:0:0:0:0:0:1") return true;
  if (name.size() > 10 && name.compare(name.size() - 10, 10, ".localhost") == 0) return true;
  // 127.0.0.0/8 as a dotted quad.
  if (name.rfind("127.", 0) != 0) return false;
  int dots = 0;
  for (const char c : name) {
    if (c == '.')
      ++dots;
    else if (c < '0' || c > '9')
      return false;
  }
  return dots == 3;
}

std::string helpText() {
  const ServerConfig defaults;
  std::string text =
      "Usage: deform-server [OPTIONS]\n"
      "\n"
      "Serves shape-preserving 2-D deformation over HTTP. Each option may also be\n"
      "set by its environment variable; the flag wins.\n"
      "\n";
  for (const Setting& setting : kSettings) {
    std::string left = std::string("  ") + setting.flag + " " + setting.valueName;
    left.resize(std::max<std::size_t>(left.size() + 1, 26), ' ');
    text += left + setting.description + " [" + setting.variable +
            ", default: " + defaultValue(defaults, setting.flag) + "]\n";
  }
  text += "  --help                  print this text\n";
  return text;
}

}  // namespace deform::server

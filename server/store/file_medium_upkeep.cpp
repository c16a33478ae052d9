#include "server/store/file_medium.h"
/// FileMedium across sessions: listing, expiry, settings and leases.

#include <spdlog/spdlog.h>
#include <unistd.h>

#include <cerrno>
#include <system_error>

#include "server/store/legacy_sessions.h"

namespace deform::server {

std::set<std::string> FileMedium::ids() {
  std::set<std::string> ids;
  std::error_code error;
  for (const auto& entry : std::filesystem::directory_iterator(shapes_, error)) {
    const std::string name = entry.path().filename().string();
    std::error_code ignored;
    if (name.front() != '.' && entry.is_directory(ignored)) ids.insert(name);
  }
  if (error) throw storageError("cannot list", shapes_, error.value());
  legacy::collectIds(shapes_, ids);
  return ids;
}

std::vector<std::string> FileMedium::expire(std::chrono::seconds idle) {
  using Clock = std::filesystem::file_time_type::clock;
  const auto now = Clock::now();
  std::error_code error;
  // Left by a creation or removal that never finished.
  for (const auto& entry : std::filesystem::directory_iterator(shapes_, error)) {
    const std::string name = entry.path().filename().string();
    const bool leftover = name.rfind(".new-", 0) == 0 || name.rfind(".gone-", 0) == 0;
    std::error_code ignored;
    if (leftover &&
        now - std::filesystem::last_write_time(entry.path(), ignored) > std::chrono::hours(1))
      std::filesystem::remove_all(entry.path(), ignored);
  }
  std::vector<std::string> expired;
  for (const std::string& id : ids()) {
    const std::filesystem::path directory = directoryOf(id);
    if (identityOf(directory / kKeep)) continue;
    // Checked again under the session's lock, so that a use meanwhile keeps it.
    const auto idleNow = [&] {
      std::error_code missing;
      for (const std::filesystem::path& file :
           {directory / kUsed, directory / kManifest, shapes_ / (id + ".json")}) {
        const auto used = std::filesystem::last_write_time(file, missing);
        if (!missing) return now - used > idle;
      }
      return false;
    };
    if (idleNow() && removeSession(id, idleNow)) expired.push_back(id);
  }
  return expired;
}

SummaryPage FileMedium::list(std::size_t limit, const std::string& after) {
  SummaryPage page;
  if (limit == 0) return page;
  const std::set<std::string> all = ids();
  for (auto it = all.upper_bound(after); it != all.end(); ++it) {
    if (page.sessions.size() == limit) {
      page.next = page.sessions.back().id;
      break;
    }
    if (std::optional<SessionSummary> summary = listedSummary(*it))
      page.sessions.push_back(std::move(*summary));
  }
  return page;
}

std::size_t FileMedium::count() { return ids().size(); }

namespace {

std::int64_t nowMs() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

/// A lease file: "<owner>\n<expiry, ms since the epoch>".
struct LeaseHolder {
  std::string owner;
  std::int64_t expiresMs = 0;
};

std::optional<LeaseHolder> holderOf(const std::filesystem::path& file) {
  const std::optional<std::string> text = readIfExists(file);
  if (!text) return std::nullopt;
  const std::size_t newline = text->rfind('\n');
  if (newline == std::string::npos) return std::nullopt;
  try {
    return LeaseHolder{text->substr(0, newline), std::stoll(text->substr(newline + 1))};
  } catch (const std::exception&) {
    return std::nullopt;  // unreadable: as if free
  }
}

std::filesystem::path lockOf(std::filesystem::path file) { return file += ".lock"; }

}  // namespace

std::string FileMedium::claim(const std::string& key, const std::string& value,
                              const std::string& expected) {
  const std::filesystem::path file = dataDir_ / "settings" / fileNameOf(key);
  if (value.empty()) return readIfExists(file).value_or("");
  FileLock lock(lockOf(file), true);
  std::optional<std::string> stored = readIfExists(file);
  if (stored && (expected.empty() || *stored != expected)) return *stored;
  writeFile(file, value);
  return value;
}

bool FileMedium::lease(const std::string& key, const std::string& owner, std::chrono::seconds ttl) {
  const std::filesystem::path file = dataDir_ / "leases" / fileNameOf(key);
  FileLock lock(lockOf(file), true);
  const std::int64_t now = nowMs();
  const std::optional<LeaseHolder> holder = holderOf(file);
  if (holder && holder->owner != owner && holder->expiresMs > now) return false;
  const auto until = now + std::chrono::duration_cast<std::chrono::milliseconds>(ttl).count();
  writeFile(file, owner + "\n" + std::to_string(until));
  return true;
}

void FileMedium::release(const std::string& key, const std::string& owner) {
  const std::filesystem::path file = dataDir_ / "leases" / fileNameOf(key);
  FileLock lock(lockOf(file), true);
  const std::optional<LeaseHolder> holder = holderOf(file);
  if (holder && holder->owner == owner && ::unlink(file.c_str()) != 0 && errno != ENOENT)
    throw storageError("cannot remove", file, errno);
}

}  // namespace deform::server

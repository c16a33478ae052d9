#include "server/store/expiry.h"

#include <spdlog/spdlog.h>

#include <string>
#include <vector>

namespace deform::server {

std::size_t IdleExpiry::expire(Store& store) {
  if (idleExpiry_.count() == 0) return 0;
  const auto now = std::chrono::steady_clock::now();
  std::vector<std::string> idle;
  for (const auto& session : store.list())
    if (!session->kept() && now - session->lastUsed() > idleExpiry_) idle.push_back(session->id());
  std::size_t expired = 0;
  for (const std::string& id : idle) {
    if (store.usedElsewhereWithin(id, idleExpiry_)) continue;
    if (store.remove(id)) {
      ++expired;
      ++expirations_;
      spdlog::info("session {}: expired after {} s unused", id, idleExpiry_.count());
    }
  }
  return expired;
}

}  // namespace deform::server

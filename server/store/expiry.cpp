#include "server/store/expiry.h"

#include <spdlog/spdlog.h>

#include <string>
#include <vector>

namespace deform::server {

std::size_t IdleExpiry::expire(Store& store) {
  if (idleExpiry_.count() == 0) return 0;
  const std::size_t expired = store.expireIdle();
  expirations_ += expired;
  return expired;
}

}  // namespace deform::server

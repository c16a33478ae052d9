#pragma once
/// Deleting sessions no one has used for a while.

#include <atomic>
#include <chrono>
#include <cstddef>
#include <cstdint>

#include "server/store/store.h"

namespace deform::server {

class IdleExpiry {
 public:
  /// @param idleExpiry  how long a session may go unused; 0: forever
  explicit IdleExpiry(std::chrono::seconds idleExpiry) : idleExpiry_(idleExpiry) {}

  /// Store::expireIdle: removes the sessions no replica used within the
  /// expiry, except the kept ones (Session::kept).
  /// @return how many were removed
  std::size_t expire(Store& store);

  /// Sessions expire removed so far.
  std::uint64_t expirations() const { return expirations_; }

 private:
  const std::chrono::seconds idleExpiry_;
  std::atomic<std::uint64_t> expirations_{0};
};

}  // namespace deform::server

#pragma once
/// Keeping resident memory under a budget by dropping what sessions can
/// rebuild.

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <functional>

#include "server/store/store.h"

namespace deform::server {

class MemoryBudget {
 public:
  /// @param budgetBytes    resident memory to stay under; 0: no budget
  /// @param residentBytes  the process's resident memory in bytes;
  ///                       /proc/self/statm when empty
  MemoryBudget(std::size_t budgetBytes, std::function<std::size_t()> residentBytes);

  /// When resident memory is over the budget: drops the precomputations
  /// (Session::dropPrecomputed) of the least recently used sessions of
  /// `store`, one session at a time, until it is under or only the most
  /// recently used session holds any. O(#sessions log #sessions).
  /// @return how many sessions' precomputations were dropped
  std::size_t trim(const Store& store);

  /// Sessions whose precomputations trim dropped so far.
  std::uint64_t evictions() const { return evictions_; }

 private:
  std::size_t resident() const;

  const std::size_t budgetBytes_;
  const std::function<std::size_t()> residentBytes_;
  std::atomic<std::uint64_t> evictions_{0};
};

}  // namespace deform::server

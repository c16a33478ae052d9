#include "server/store/memory_budget.h"

#include <malloc.h>
#include <spdlog/spdlog.h>

#include <algorithm>

#include "server/metrics.h"

namespace deform::server {

MemoryBudget::MemoryBudget(std::size_t budgetBytes, std::function<std::size_t()> residentBytes)
    : budgetBytes_(budgetBytes), residentBytes_(std::move(residentBytes)) {}

std::size_t MemoryBudget::resident() const {
  return residentBytes_ ? residentBytes_() : static_cast<std::size_t>(residentBytes());
}

std::size_t MemoryBudget::trim(const Store& store) {
  if (budgetBytes_ == 0 || resident() <= budgetBytes_) return 0;
  std::vector<std::shared_ptr<Session>> sessions = store.list();
  std::sort(sessions.begin(), sessions.end(),
            [](const auto& a, const auto& b) { return a->lastUsed() < b->lastUsed(); });
  std::size_t dropped = 0;
  // The most recently used session keeps its precomputations: it is being
  // dragged, and dropping them would rebuild them on every request.
  for (std::size_t i = 0; i + 1 < sessions.size(); ++i) {
    if (!sessions[i]->dropPrecomputed()) continue;
    ++dropped;
    ++evictions_;
    // Freed blocks go back to the system only when the heap is trimmed.
    ::malloc_trim(0);
    if (resident() <= budgetBytes_) break;
  }
  if (dropped)
    spdlog::info("memory budget: dropped the precomputations of {} session(s), {} MiB resident",
                 dropped, resident() >> 20);
  return dropped;
}

}  // namespace deform::server

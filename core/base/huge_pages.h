#pragma once
/// Asking the kernel to back large, freshly allocated arrays with huge pages.
///
/// A pin set's precomputation fills about 10⁸ bytes of new memory at 10⁵
/// vertices. In 4 KiB pages that is some 25,000 page faults, and where faults
/// are costly (virtual machines: measured at about 2.5 ms per MB on the
/// bench's 2-core KVM guests) they cost more than the factorization itself.
/// With transparent huge pages in "madvise" mode (a common default), only
/// memory advised with MADV_HUGEPAGE gets 2 MiB pages: 512 times fewer faults.

#include <cstddef>
#include <cstdint>

#if defined(__linux__)
#include <sys/mman.h>
#endif

namespace deform {

/// Huge pages are 2 MiB on x86-64 and most arm64 kernels; smaller arrays gain nothing.
inline constexpr std::size_t kHugePageBytes = std::size_t{2} << 20;

/// Advises the whole huge pages inside [data, data + bytes) as huge-page
/// candidates. Call it after allocating and before the first write, so that
/// the first touch maps huge pages. Only a hint: it changes no value, and
/// failure (no THP, another OS) is ignored. O(1).
inline void adviseHugePages(const void* data, std::size_t bytes) {
#if defined(__linux__) && defined(MADV_HUGEPAGE)
  if (bytes < 2 * kHugePageBytes) return;
  const auto begin = reinterpret_cast<std::uintptr_t>(data);
  const std::uintptr_t first = (begin + kHugePageBytes - 1) & ~(kHugePageBytes - 1);
  const std::uintptr_t last = (begin + bytes) & ~(kHugePageBytes - 1);
  if (last > first)
    (void)madvise(reinterpret_cast<void*>(first), last - first, MADV_HUGEPAGE);
#else
  (void)data;
  (void)bytes;
#endif
}

/// The same for the index and value arrays of a compressed sparse matrix
/// holding `nonZeros` entries, after resizeNonZeros and before they are filled.
template <class Sparse>
void adviseSparseHugePages(const Sparse& matrix, std::ptrdiff_t nonZeros) {
  const auto nnz = static_cast<std::size_t>(nonZeros);
  adviseHugePages(matrix.innerIndexPtr(), nnz * sizeof(*matrix.innerIndexPtr()));
  adviseHugePages(matrix.valuePtr(), nnz * sizeof(*matrix.valuePtr()));
}

}  // namespace deform

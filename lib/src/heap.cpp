#include "layerscope/heap.hpp"

#include <malloc.h>
#include <sys/mman.h>

#include <cstdint>
#include <cstdlib>

namespace layerscope {

void tune_heap_for_large_buffers() {
  mallopt(M_MMAP_THRESHOLD, 512 << 20);
  mallopt(M_TRIM_THRESHOLD, 1024 << 20);
  // A block below the mmap threshold extends the heap untouched; once freed it stays the heap's
  // top (below the trim threshold), and later buffers are carved from the marked range.
  constexpr std::size_t kReserve = 448 << 20;
  constexpr std::uintptr_t kHuge = 2 << 20;
  void* p = std::malloc(kReserve);
  if (!p) return;
  const auto lo = (reinterpret_cast<std::uintptr_t>(p) + kHuge - 1) & ~(kHuge - 1);
  const auto hi = (reinterpret_cast<std::uintptr_t>(p) + kReserve) & ~(kHuge - 1);
  if (hi > lo) ::madvise(reinterpret_cast<void*>(lo), hi - lo, MADV_HUGEPAGE);
  std::free(p);
}

}  // namespace layerscope

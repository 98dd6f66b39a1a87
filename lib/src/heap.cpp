#include "layerscope/heap.hpp"

#include <malloc.h>
#include <sys/mman.h>

#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <cstring>

#include <omp.h>

namespace layerscope {

namespace {
constexpr std::size_t kReserve = 448 << 20;  // the heap range marked for huge pages
constexpr std::size_t kHugePage = 2 << 20;   // a transparent huge page (x86-64)
bool tuned = false;                          // tune_heap_for_large_buffers ran
}  // namespace

void tune_heap_for_large_buffers() {
  tuned = true;
  mallopt(M_MMAP_THRESHOLD, 512 << 20);
  mallopt(M_TRIM_THRESHOLD, 1024 << 20);
  // A block below the mmap threshold extends the heap untouched; once freed it stays the heap's
  // top (below the trim threshold), and later buffers are carved from the marked range.
  void* p = std::malloc(kReserve);
  if (!p) return;
  constexpr std::uintptr_t kMask = ~std::uintptr_t{kHugePage - 1};
  const auto lo = (reinterpret_cast<std::uintptr_t>(p) + kHugePage - 1) & kMask;
  const auto hi = (reinterpret_cast<std::uintptr_t>(p) + kReserve) & kMask;
  if (hi > lo) ::madvise(reinterpret_cast<void*>(lo), hi - lo, MADV_HUGEPAGE);
  std::free(p);
}

void prefault_heap(std::size_t bytes) {
  bytes = std::min(bytes, kReserve);
  if (!tuned || bytes == 0) return;
  void* p = std::malloc(bytes);
  if (!p) return;
  // One 2 MB page of the address space per iteration (a huge page is faulted in by one thread).
  const auto a = reinterpret_cast<std::uintptr_t>(p), e = a + bytes;
  const auto first = static_cast<long>(a / kHugePage),
             last = static_cast<long>((e - 1) / kHugePage);
#pragma omp parallel for schedule(static)
  for (long k = first; k <= last; ++k) {
    const std::uintptr_t lo = std::max(a, static_cast<std::uintptr_t>(k) * kHugePage);
    const std::uintptr_t hi = std::min(e, static_cast<std::uintptr_t>(k + 1) * kHugePage);
    std::memset(reinterpret_cast<void*>(lo), 0, hi - lo);
  }
  std::free(p);
}

}  // namespace layerscope

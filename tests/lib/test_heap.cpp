#include <gtest/gtest.h>
#include <sys/resource.h>

#include <cstring>
#include <memory>

#include "layerscope/heap.hpp"

#if defined(__SANITIZE_ADDRESS__)
#define LAYERSCOPE_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define LAYERSCOPE_ASAN 1
#endif
#endif

namespace layerscope {
namespace {

long minor_faults() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_minflt;
}

/// Page faults while `bytes` are allocated and written (the buffer stays alive in `keep`).
long faults_writing(std::size_t bytes, std::unique_ptr<char[]>& keep) {
  const long before = minor_faults();
  keep.reset(new char[bytes]);
  std::memset(keep.get(), 1, bytes);
  return minor_faults() - before;
}

// The kernel counts the faults: buffers carved from a prefaulted heap take none; the same
// buffer beyond the prefaulted range takes at least one per 2 MB page.
TEST(Heap, BuffersFromThePrefaultedHeapFaultNoPageAndThoseBeyondItDo) {
#ifdef LAYERSCOPE_ASAN
  GTEST_SKIP() << "AddressSanitizer's allocator replaces glibc's: it ignores mallopt and holds "
                  "freed blocks in quarantine";
#endif
  tune_heap_for_large_buffers();
  prefault_heap(96 << 20);
  std::unique_ptr<char[]> a, b, c;
  EXPECT_LE(faults_writing(32 << 20, a), 4);
  EXPECT_LE(faults_writing(32 << 20, b), 4);
  EXPECT_GE(faults_writing(64 << 20, c), 16);  // 96 MB are taken: this one is fresh
}

}  // namespace
}  // namespace layerscope

#pragma once
/// Helpers shared by the simulation's phases (internal to dem_core): the pair-sum records' SIMD
/// loads and stores, history prefetches, a growing resize, a permutation, the phase timer, and
/// the work-stealing split of a parallel loop.
#include <emmintrin.h>

#include <atomic>
#include <chrono>
#include <cstdint>
#include <memory>
#include <stdexcept>
#include <vector>

#include "layerscope/dem/contact/law.hpp"

namespace layerscope::dem {

// A pair-sum record (Simulation::Acc: fx, fy, fz, tx, ty, tz) as three pairs of doubles.
static_assert(sizeof(double) * 6 == 48);
template <class A>
[[gnu::always_inline]] inline void load_acc(const A* r, __m128d& a0, __m128d& a1, __m128d& a2) {
  static_assert(sizeof(A) == 48);
  const auto* d = reinterpret_cast<const double*>(r);
  a0 = _mm_loadu_pd(d), a1 = _mm_loadu_pd(d + 2), a2 = _mm_loadu_pd(d + 4);
}
template <class A>
[[gnu::always_inline]] inline void store_acc(A* r, __m128d a0, __m128d a1, __m128d a2) {
  static_assert(sizeof(A) == 48);
  auto* d = reinterpret_cast<double*>(r);
  _mm_storeu_pd(d, a0), _mm_storeu_pd(d + 2, a1), _mm_storeu_pd(d + 4, a2);
}

/// A contact history's lines (56 bytes: one line or two), for reading and writing.
inline void prefetch_history(const ContactHistory* h) {
  static_assert(sizeof(ContactHistory) <= 64);
  __builtin_prefetch(h, 1);
  __builtin_prefetch(reinterpret_cast<const char*>(h) + sizeof(ContactHistory) - 1, 1);
}

/// v.resize(n), with a quarter more capacity when it must grow: the pair list's length changes a
/// little at every build, and an exact fit would be reallocated at most builds (fresh pages
/// faulted in and zeroed, the old contents copied).
template <class V>
void grow(V& v, std::size_t n) {
  if (n > v.capacity()) v.reserve(n + n / 4);
  v.resize(n);
}

template <class T>
void permute(std::vector<T>& v, const std::vector<std::uint32_t>& perm) {
  if (v.size() != perm.size()) return;
  std::vector<T> out(v.size());
  for (std::size_t k = 0; k < perm.size(); ++k)
    out[k] = v[perm[k]];
  v.swap(out);
}

using Clock = std::chrono::steady_clock;
inline double since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

/// Items of a parallel loop shared out with stealing: thread t starts with its own range and
/// takes items from its front; when it has none left it takes the last item of the thread with
/// the most left. Cost models are approximate, and a core of a shared machine can run slower than
/// the other for a while (measured: one thread's pair phase 40 % longer than the other's, in turn).
/// Only for items whose results do not depend on the thread that runs them. Written here: OpenMP's
/// schedules split either statically or in arrival order, not a static split that rebalances.
class Stealing {
 public:
  /// For `items` items (indices packed in 32 bits) and up to `threads` threads.
  Stealing(std::size_t threads, std::size_t items)
      : r_(std::make_unique<Slot[]>(threads)), n_(threads) {
    if (items > kLow) throw std::length_error("Stealing: more than 2^32 - 1 items");
  }
  /// Called by every thread of the team: thread t's own items [lo, hi) (hi ≤ items), then a
  /// barrier (no thread takes from a range not yet set).
  void start(int t, std::size_t lo, std::size_t hi) {
    r_[static_cast<std::size_t>(t)].v.store(lo << 32 | hi, std::memory_order_relaxed);
#pragma omp barrier
  }
  /// start() with an even split of `items` (thread t's share of a team of nt).
  void start_even(int t, int nt, std::size_t items) {
    const auto ut = static_cast<std::size_t>(t), unt = static_cast<std::size_t>(nt);
    start(t, items * ut / unt, items * (ut + 1) / unt);
  }
  /// The next item for thread t of a team of nt, or −1 when none is left. (Out of line: inlined
  /// into the pair phase it made the phase about 5 % slower on one thread.)
  [[gnu::noinline]] std::ptrdiff_t next(int t, int nt) {
    auto& own = r_[static_cast<std::size_t>(t)].v;
    for (std::uint64_t r = own.load(std::memory_order_relaxed);;) {
      const std::uint64_t lo = r >> 32, hi = r & kLow;
      if (lo >= hi) break;
      if (own.compare_exchange_weak(r, (lo + 1) << 32 | hi, std::memory_order_relaxed))
        return static_cast<std::ptrdiff_t>(lo);
    }
    for (;;) {
      std::size_t victim = n_;
      std::uint64_t most = 0;
      for (std::size_t u = 0; u < static_cast<std::size_t>(nt) && u < n_; ++u) {
        const std::uint64_t r = r_[u].v.load(std::memory_order_relaxed);
        const std::uint64_t lo = r >> 32, hi = r & kLow;
        if (hi > lo && hi - lo > most) victim = u, most = hi - lo;
      }
      if (victim == n_) return -1;
      auto& other = r_[victim].v;
      std::uint64_t r = other.load(std::memory_order_relaxed);
      const std::uint64_t lo = r >> 32, hi = r & kLow;
      if (lo < hi && other.compare_exchange_weak(r, lo << 32 | (hi - 1), std::memory_order_relaxed))
        return static_cast<std::ptrdiff_t>(hi - 1);
    }
  }

 private:
  static constexpr std::uint64_t kLow = 0xffffffffu;
  struct alignas(64) Slot {  // one cache line per thread
    std::atomic<std::uint64_t> v{0};
  };
  std::unique_ptr<Slot[]> r_;
  std::size_t n_;
};

}  // namespace layerscope::dem

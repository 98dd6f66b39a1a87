#pragma once
// Deterministic parallel reduction: the range is cut into blocks of a fixed size (independent of
// the thread count), blocks are reduced in parallel and merged in block order, so results are
// bit-identical for any OMP_NUM_THREADS.
#include <cstddef>
#include <vector>

namespace layerscope::detail {

template <class Acc, class Body, class Merge>
Acc block_reduce(std::ptrdiff_t n, std::ptrdiff_t block, const Acc& init, Body body, Merge merge) {
  const std::ptrdiff_t nblocks = (n + block - 1) / block;
  std::vector<Acc> parts(static_cast<std::size_t>(nblocks), init);
#pragma omp parallel for schedule(static)
  for (std::ptrdiff_t b = 0; b < nblocks; ++b) {
    const std::ptrdiff_t lo = b * block;
    const std::ptrdiff_t hi = lo + block < n ? lo + block : n;
    body(parts[static_cast<std::size_t>(b)], lo, hi);
  }
  Acc total = init;
  for (const auto& p : parts)
    merge(total, p);
  return total;
}

}  // namespace layerscope::detail

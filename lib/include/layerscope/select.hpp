#pragma once
// Exact medians of large arrays in about one parallel pass, instead of a serial nth_element over
// a copy (std::nth_element does the last, small step): a strided sample of the kept values
// brackets the median's rank between two sample values; one pass over the array counts the kept
// values below the bracket and gathers those inside it; nth_element picks the rank among the
// gathered few. A bracket that misses the rank (an adversarial order) falls back to nth_element
// over every kept value, so the result is always the exact order statistic.
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <vector>

namespace layerscope {

/// The element of rank m / 2 (0-based; the upper median for even m) among value(i) for the i in
/// [0, n) with keep(i), m being their number; 0 when m = 0. Values must not be NaN.
template <class Value, class Keep>
double median_where(std::size_t n, Value value, Keep keep) {
  constexpr std::size_t kSample = 4096;
  const std::size_t stride = std::max<std::size_t>(1, n / kSample);
  std::vector<double> sample;
  for (std::size_t i = 0; i < n; i += stride)
    if (keep(i)) sample.push_back(value(i));
  std::sort(sample.begin(), sample.end());
  double lo = -std::numeric_limits<double>::infinity(), hi = -lo;
  if (!sample.empty()) {
    // The sample's rank of the median is S/2 ± √S/2 (1 σ); ±4√S + 8 leaves a miss very unlikely.
    const double s = static_cast<double>(sample.size());
    const double d = 4.0 * std::sqrt(s) + 8.0;
    const auto a = static_cast<long>(std::floor(0.5 * s - d));
    const auto b = static_cast<long>(std::ceil(0.5 * s + d));
    if (a >= 0) lo = sample[static_cast<std::size_t>(a)];
    if (b < static_cast<long>(sample.size())) hi = sample[static_cast<std::size_t>(b)];
  }
  std::vector<std::vector<double>> parts(static_cast<std::size_t>(omp_get_max_threads()));
  std::size_t below = 0, kept = 0;
  const auto nn = static_cast<std::ptrdiff_t>(n);
#pragma omp parallel reduction(+ : below, kept)
  {
    auto& mine = parts[static_cast<std::size_t>(omp_get_thread_num())];
#pragma omp for schedule(static)
    for (std::ptrdiff_t ii = 0; ii < nn; ++ii) {
      const auto i = static_cast<std::size_t>(ii);
      if (!keep(i)) continue;
      ++kept;
      const double x = value(i);
      if (x < lo)
        ++below;
      else if (x <= hi)
        mine.push_back(x);
    }
  }
  if (kept == 0) return 0.0;
  const std::size_t k = kept / 2;
  std::vector<double> g;
  for (auto& p : parts)
    g.insert(g.end(), p.begin(), p.end());
  if (k < below || k >= below + g.size()) {  // the bracket missed: every kept value
    g.clear();
    below = 0;
    for (std::size_t i = 0; i < n; ++i)
      if (keep(i)) g.push_back(value(i));
  }
  const auto mid = g.begin() + static_cast<std::ptrdiff_t>(k - below);
  std::nth_element(g.begin(), mid, g.end());
  return *mid;
}

}  // namespace layerscope

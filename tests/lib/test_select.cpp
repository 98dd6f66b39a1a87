// median_where against std::nth_element over a copy of the kept values (the standard library's
// selection, not the code under test): random values with a mask, ties, a sorted array, and an
// order whose strided sample misleads the bracket (the exact fallback).
#include <gtest/gtest.h>

#include <algorithm>
#include <random>
#include <vector>

#include "layerscope/select.hpp"

namespace {

double reference_median(const std::vector<double>& v, const std::vector<char>& keep) {
  std::vector<double> x;
  for (std::size_t i = 0; i < v.size(); ++i)
    if (keep[i]) x.push_back(v[i]);
  if (x.empty()) return 0.0;
  std::nth_element(x.begin(), x.begin() + static_cast<long>(x.size() / 2), x.end());
  return x[x.size() / 2];
}

double ours(const std::vector<double>& v, const std::vector<char>& keep) {
  return layerscope::median_where(
      v.size(), [&](std::size_t i) { return v[i]; }, [&](std::size_t i) { return keep[i] != 0; });
}

}  // namespace

TEST(MedianWhere, EqualsNthElementOnRandomMaskedTiedSortedAndAdversarialArrays) {
  std::mt19937_64 rng(7);
  std::normal_distribution<double> normal(100.0, 5.0);
  std::bernoulli_distribution kept(0.97);
  for (std::size_t n : {0UL, 1UL, 2UL, 7UL, 4095UL, 100000UL, 1327104UL}) {
    std::vector<double> v(n);
    std::vector<char> keep(n), all(n, 1);
    for (std::size_t i = 0; i < n; ++i) {
      v[i] = normal(rng);
      if (i % 1000 == 3) v[i] = 65535.0;  // hot pixels far above the rest
      keep[i] = kept(rng);
    }
    EXPECT_EQ(ours(v, keep), reference_median(v, keep)) << n;
    EXPECT_EQ(ours(v, all), reference_median(v, all)) << n;
    std::vector<double> ties(n);
    for (std::size_t i = 0; i < n; ++i)
      ties[i] = static_cast<double>(rng() % 4);
    EXPECT_EQ(ours(ties, keep), reference_median(ties, keep)) << n;
    std::sort(v.begin(), v.end());
    EXPECT_EQ(ours(v, all), reference_median(v, all)) << n;
  }
  // Every value the strided sample sees is large, every other one small: the bracket lies among
  // the large values, misses the median, and the fallback still gives it exactly.
  const std::size_t n = 1 << 20, stride = n / 4096;
  std::vector<double> v(n);
  std::vector<char> all(n, 1);
  for (std::size_t i = 0; i < n; ++i)
    v[i] = i % stride == 0 ? 1e6 + static_cast<double>(i) : static_cast<double>(i % 977);
  EXPECT_EQ(ours(v, all), reference_median(v, all));
  EXPECT_EQ(ours({}, {}), 0.0);
}

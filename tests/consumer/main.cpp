// Consumer of the installed layerscope package: summary statistics of a 4×4 map made in memory,
// checked against closed forms. Exit 0 when they agree, 1 otherwise.
#include <algorithm>
#include <cmath>
#include <cstdio>

#include "layerscope/layer_map.hpp"
#include "layerscope/stats.hpp"

namespace {

bool close(const char* what, double got, double want) {
  const bool ok = std::abs(got - want) <= 1e-12 * std::max(1.0, std::abs(want));
  std::printf("%-20s %.15g (expected %.15g)%s\n", what, got, want, ok ? "" : "  <-- WRONG");
  return ok;
}

}  // namespace

int main() {
  // Depths 1, 2, ..., 16 µm, row-major: a uniform set of N = 16 consecutive integers, so
  // mean = (N + 1) / 2 and the population variance m2 = (N² − 1) / 12; the skewness is 0.
  constexpr int kSide = 4;
  constexpr double kN = kSide * kSide;
  layerscope::LayerMap map;
  map.pixel_size_um = 10.0;
  map.depth_um.resize(kSide, kSide);
  for (int r = 0; r < kSide; ++r)
    for (int c = 0; c < kSide; ++c) map.depth_um(r, c) = static_cast<float>(r * kSide + c + 1);
  layerscope::validate_layer_map(map, "consumer map");

  const layerscope::Summary s = layerscope::summarize(map);
  bool ok = s.valid_pixels == 16 && s.total_pixels == 16;
  std::printf("valid pixels         %zu of %zu\n", s.valid_pixels, s.total_pixels);
  ok = close("mean_um", s.mean_um, (kN + 1) / 2) && ok;
  ok = close("variance_um2", s.variance_um2, (kN * kN - 1) / 12) && ok;
  ok = close("sample_variance_um2", s.sample_variance_um2, kN * (kN + 1) / 12) && ok;
  ok = close("skewness_g1", s.skewness_g1, 0.0) && ok;
  ok = close("min_um", s.min_um, 1.0) && ok;
  ok = close("max_um", s.max_um, kN) && ok;
  std::puts(ok ? "consumer: OK" : "consumer: FAILED");
  return ok ? 0 : 1;
}

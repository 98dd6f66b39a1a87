#pragma once
// A detector full frame (1536 × 864 px at 15.5 µm) of gamma-distributed depths (mean 50 µm,
// skewed like a powder layer), seeded: the map the metrics and reports benchmarks work on.
#include <random>

#include "layerscope/layer_map.hpp"

namespace layerscope::bench {

inline LayerMap full_frame() {
  LayerMap m;
  m.depth_um.resize(864, 1536);
  m.pixel_size_um = 15.5;
  m.valid = MaskGrid::Ones(864, 1536);
  std::mt19937_64 rng(1);
  std::gamma_distribution<float> g(4.0f, 12.5f);
  for (Eigen::Index i = 0; i < m.depth_um.size(); ++i)
    m.depth_um.data()[i] = g(rng);
  return m;
}

}  // namespace layerscope::bench

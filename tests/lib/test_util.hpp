#pragma once
// Small builders for test maps (no expectations live here).
#include <cmath>
#include <numbers>
#include <random>

#include "layerscope/layer_map.hpp"

namespace layerscope::test {

inline LayerMap make_map(Eigen::Index ny, Eigen::Index nx, double pixel_um = 15.5) {
  LayerMap m;
  m.depth_um = DepthGrid::Zero(ny, nx);
  m.pixel_size_um = pixel_um;
  m.valid = MaskGrid::Ones(ny, nx);
  return m;
}

inline LayerMap white_noise(Eigen::Index ny, Eigen::Index nx, unsigned seed, double mean = 50.0,
                            double sd = 10.0) {
  auto m = make_map(ny, nx);
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> d(mean, sd);
  for (Eigen::Index i = 0; i < m.depth_um.size(); ++i)
    m.depth_um.data()[i] = static_cast<float>(d(rng));
  return m;
}

/// t = offset + A cos(2π (kx x/L_x + ky y/L_y)) sampled at pixel indices: integer (kx, ky) give an
/// integer number of periods across the map.
/// Maps hold float32: with offset 0 the stored wave is exact to ~1e-7 relative, so band variances
/// match A²/2 to ~1e-6 relative (the tests' tolerance), not to double precision.
inline LayerMap plane_wave(Eigen::Index ny, Eigen::Index nx, int kx, int ky, double amp,
                           double offset = 0.0, double pixel_um = 15.5) {
  auto m = make_map(ny, nx, pixel_um);
  for (Eigen::Index r = 0; r < ny; ++r) {
    for (Eigen::Index c = 0; c < nx; ++c) {
      const double ph = 2.0 * std::numbers::pi *
                        (static_cast<double>(kx * c) / static_cast<double>(nx) +
                         static_cast<double>(ky * r) / static_cast<double>(ny));
      m.depth_um(r, c) = static_cast<float>(offset + amp * std::cos(ph));
    }
  }
  return m;
}

}  // namespace layerscope::test

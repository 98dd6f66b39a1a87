#pragma once
// The hopper's release (scenario "hopper", HopperConfig in spread.hpp): which of the dose's
// particles leave the slot with each layer, and where. Internal to dem_core.
#include <cstdint>
#include <vector>

#include "layerscope/dem/particles.hpp"
#include "layerscope/dem/spread.hpp"

namespace layerscope::dem {

class HopperSource {
 public:
  /// The dose's radii are drawn as for a heap (radii seeded with the config's seed), particle i
  /// getting radius i and id i.
  explicit HopperSource(const SpreadConfig& c);
  std::size_t dose() const { return radii_.size(); }
  /// L: the layers released while the hopper moves, floor(T / (steps per layer · dt)), ≥ 1.
  std::uint64_t layers() const { return layers_; }
  /// C_k = min(N, ceil(N (k + 1) / L)): the particles released up to and with layer k.
  std::size_t target(std::uint64_t k) const;
  /// Layer k at time t: particles first, first + 1, … up to C_k on the slot's lattice sites at
  /// x_h = start_x + traverse · min(t, T), z = height (sites in an order drawn from seed and k,
  /// each jittered within its cell), velocity (traverse while moving, 0, −exit speed). A site
  /// within r + r_j + range + R_max / 10 of a particle j of `existing` (minimum image in y) is
  /// skipped: its particle waits for the next layer.
  Particles layer(std::uint64_t k, std::size_t first, double t, const Particles& existing) const;

 private:
  const SpreadConfig& c_;
  std::vector<double> radii_;
  std::uint64_t layers_ = 1;
};

}  // namespace layerscope::dem

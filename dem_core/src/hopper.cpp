#include "hopper.hpp"

#include <algorithm>
#include <cmath>
#include <random>

namespace layerscope::dem {

namespace {
/// Mixed into the seed with the layer index for each layer's site order and jitter.
constexpr std::uint64_t kHopperSeedMix = 0xd1b54a32d192ed03ULL;
}  // namespace

HopperSource::HopperSource(const SpreadConfig& c)
    : c_(c), radii_(c.radii.sample(c.particle_count(), c.seed)) {
  const double interval = static_cast<double>(c.hopper_steps_per_layer()) * c.time_step_s();
  layers_ =
      static_cast<std::uint64_t>(std::max(1.0, std::floor(c.hopper.release_time_s() / interval)));
}

std::size_t HopperSource::target(std::uint64_t k) const {
  const double n = static_cast<double>(radii_.size());
  const double c = std::ceil(n * static_cast<double>(k + 1) / static_cast<double>(layers_));
  return static_cast<std::size_t>(std::min(n, c));
}

Particles HopperSource::layer(std::uint64_t k, std::size_t first, double t,
                              const Particles& existing) const {
  const HopperConfig& h = c_.hopper;
  const double a = c_.hopper_pitch_m(), range = c_.law.interaction_range_m();
  const double rmax = c_.radii.max_m, ly = c_.width_m;
  const auto nx = static_cast<std::size_t>(std::floor(h.slot_width_m / a));
  const auto ny = static_cast<std::size_t>(std::floor(ly / a));
  const double ax = h.slot_width_m / static_cast<double>(nx), ay = ly / static_cast<double>(ny);
  const double T = h.release_time_s();
  const double xh = h.start_x_m + h.traverse_m_s * std::min(t, T);
  const double vx = t < T ? h.traverse_m_s : 0.0;
  // The particles that may be near the exit (within two pitches of its height).
  std::vector<std::size_t> near;
  for (std::size_t j = 0; j < existing.size(); ++j)
    if (existing.z[j] > h.height_m - 2.0 * a) near.push_back(j);
  std::vector<std::size_t> sites(nx * ny);
  for (std::size_t s = 0; s < sites.size(); ++s)
    sites[s] = s;
  std::mt19937_64 rng(c_.seed ^ kHopperSeedMix ^ (k * 0x9e3779b97f4a7c15ULL));
  std::shuffle(sites.begin(), sites.end(), rng);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const std::size_t last = target(k);
  Particles out;
  std::size_t i = first;
  for (const std::size_t s : sites) {
    if (i >= last) break;
    const double r = radii_[i];
    const double jx = 0.45 * (ax - 2 * r - range), jy = 0.45 * (ay - 2 * r - range);
    const double ux = u(rng), uy = u(rng);
    const Vec3 q{xh - 0.5 * h.slot_width_m + (static_cast<double>(s % nx) + 0.5) * ax + jx * ux,
                 (static_cast<double>(s / nx) + 0.5) * ay + jy * uy, h.height_m};
    const bool clear = std::none_of(near.begin(), near.end(), [&](std::size_t j) {
      double dy = existing.y[j] - q.y;
      dy -= ly * std::nearbyint(dy / ly);
      const double dx = existing.x[j] - q.x, dz = existing.z[j] - q.z;
      const double reach = r + existing.radius[j] + range + 0.1 * rmax;
      return dx * dx + dy * dy + dz * dz < reach * reach;
    });
    if (!clear) continue;
    out.add(q, r, c_.density_kg_m3, {vx, 0.0, -h.exit_speed_m_s});
    out.id.back() = static_cast<std::int64_t>(i);
    ++i;
  }
  return out;
}

}  // namespace layerscope::dem

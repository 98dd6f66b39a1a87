// The hopper scenario's parts: particles added between steps fall freely (velocity Verlet under a
// constant force is exact: z = z0 + v t + g t²/2) and leave the others as they were; the hopper
// releases the whole dose along its path, on sites of its slot clear of each other and of what is
// already there.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "dem_test_util.hpp"
#include "hopper.hpp"
#include "layerscope/dem/simulation.hpp"
#include "layerscope/dem/spread.hpp"
#include "layerscope/error.hpp"

namespace layerscope::dem {
namespace {

using namespace test;

/// 150 spheres of 10–16 µm jittered on a lattice above the substrate, falling onto it.
Particles settling_bed() {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Particles p;
  for (int k = 0; k < 150; ++k) {
    const double r = 10e-6 + 6e-6 * u(rng);
    p.add({(k % 10 + 0.5) * 36e-6 + 2e-6 * u(rng), ((k / 10) % 5 + 0.5) * 36e-6,
           20e-6 + (k / 50) * 36e-6 + 2e-6 * u(rng)},
          r, kRho);
  }
  return p;
}

Simulation bed_simulation(Particles p) {
  SimulationSettings set;
  set.force_chunk_particles = 64;  // the bed's summation order whatever is added after it
  Domain d;
  d.period_y_m = 180e-6;
  Simulation sim(std::move(p), seed_law(), d, set);
  sim.add_wall(PlaneWall{{0, 0, 0}, {0, 0, 1}, {}, "substrate"});
  return sim;
}

TEST(Hopper, AddedParticlesFallFreelyAndLeaveTheOthersAsTheyWere) {
  Simulation a = bed_simulation(settling_bed()), b = bed_simulation(settling_bed());
  a.run(1500), b.run(1500);
  Particles q;  // far above the bed, far apart: nothing but their weight acts on them
  for (int k = 0; k < 12; ++k)
    q.add({(k + 0.5) * 30e-6, 90e-6, 3e-3}, 12e-6, kRho, {0.05, 0, -0.1});
  for (std::size_t k = 0; k < q.size(); ++k)
    q.id[k] = 1000 + static_cast<std::int64_t>(k);
  const double t0 = a.time_s();
  a.add_particles(q);
  ASSERT_EQ(a.particles().size(), 162u);
  a.run(2000), b.run(2000);
  const double t = a.time_s() - t0, g = -9.81;
  const Particles& pa = a.particles();
  const Particles& pb = b.particles();
  for (std::size_t i = 0; i < pa.size(); ++i) {
    if (pa.id[i] >= 1000) {
      const auto k = static_cast<std::size_t>(pa.id[i] - 1000);
      EXPECT_NEAR(pa.x[i], q.x[k] + 0.05 * t, 1e-12);
      EXPECT_NEAR(pa.z[i], q.z[k] - 0.1 * t + 0.5 * g * t * t, 1e-12);
      EXPECT_NEAR(pa.vz[i], -0.1 + g * t, 1e-9);
      EXPECT_EQ(pa.wx[i], 0.0);
      continue;
    }
    // The bed's particles, found by id in the run without the additions.
    std::size_t j = 0;
    while (pb.id[j] != pa.id[i])
      ++j;
    EXPECT_NEAR(pa.x[i], pb.x[j], 1e-12) << "particle " << pa.id[i];
    EXPECT_NEAR(pa.z[i], pb.z[j], 1e-12) << "particle " << pa.id[i];
  }
}

SpreadConfig hopper_config() {
  SpreadConfig c = spread_preset("quick");
  c.scenario = "hopper";
  c.count = 600;
  c.radii.median_m = 6.774e-6, c.radii.sigma = 0.2808;  // 0–20 µm Ti-6Al-4V (Table 1, fitted)
  c.radii.min_m = 4e-6, c.radii.max_m = 11e-6;
  c.bed_length_m = 1.5e-3, c.width_m = 0.15e-3;
  c.hopper.slot_width_m = 0.3e-3, c.hopper.height_m = 0.6e-3;
  c.hopper.start_x_m = 0.3e-3, c.hopper.end_x_m = 1.2e-3;
  c.hopper.traverse_m_s = 0.05, c.hopper.exit_speed_m_s = 0.1;
  c.resolve();
  return c;
}

TEST(Hopper, ReleasesTheDoseAlongItsPathOnClearSites) {
  const SpreadConfig c = hopper_config();
  const HopperSource src(c);
  const double range = c.law.interaction_range_m(), ly = c.width_m;
  const double interval = static_cast<double>(c.hopper_steps_per_layer()) * c.time_step_s();
  ASSERT_GT(src.layers(), 10u);
  EXPECT_EQ(src.target(src.layers() - 1), 600u);
  Particles all;
  for (std::uint64_t k = 0; k < src.layers(); ++k) {
    const double t = static_cast<double>(k) * interval;
    const Particles none;
    const Particles p = src.layer(k, all.size(), t, none);
    EXPECT_EQ(all.size() + p.size(), src.target(k)) << "layer " << k;
    const double xh = c.hopper.start_x_m + c.hopper.traverse_m_s * t;
    for (std::size_t i = 0; i < p.size(); ++i) {
      EXPECT_EQ(p.id[i], static_cast<std::int64_t>(all.size() + i));
      EXPECT_LE(std::abs(p.x[i] - xh), 0.5 * c.hopper.slot_width_m);
      EXPECT_GE(p.y[i], 0.0);
      EXPECT_LT(p.y[i], ly);
      EXPECT_EQ(p.z[i], c.hopper.height_m);
      EXPECT_EQ(p.vx[i], c.hopper.traverse_m_s);
      EXPECT_EQ(p.vz[i], -c.hopper.exit_speed_m_s);
      for (std::size_t j = 0; j < i; ++j) {  // no two within reach (minimum image in y)
        double dy = p.y[j] - p.y[i];
        dy -= ly * std::nearbyint(dy / ly);
        EXPECT_GE(std::hypot(p.x[j] - p.x[i], dy), p.radius[i] + p.radius[j] + range);
      }
    }
    all.append(p);
  }
  EXPECT_EQ(all.size(), 600u);
  // The dose's volume is the sum of the released spheres' (closed form per sphere).
  const auto radii = c.radii.sample(600, c.seed);
  for (std::size_t i = 0; i < all.size(); ++i)
    EXPECT_EQ(all.radius[i], radii[static_cast<std::size_t>(all.id[i])]);
}

TEST(Hopper, ASiteNearAParticleAlreadyThereWaits) {
  const SpreadConfig c = hopper_config();
  const HopperSource src(c);
  const Particles none;
  const Particles first = src.layer(0, 0, 0.0, none);
  ASSERT_GT(first.size(), 0u);
  // The same layer again with the first still at the exit: the others' sites, clear of them.
  const double range = c.law.interaction_range_m(), ly = c.width_m;
  const Particles again = src.layer(0, 0, 0.0, first);
  EXPECT_EQ(again.size(), first.size());
  for (std::size_t i = 0; i < again.size(); ++i) {
    for (std::size_t j = 0; j < first.size(); ++j) {
      double dy = first.y[j] - again.y[i];
      dy -= ly * std::nearbyint(dy / ly);
      EXPECT_GE(std::hypot(first.x[j] - again.x[i], dy), again.radius[i] + first.radius[j] + range);
    }
  }
  // A sheet of particles across the whole exit blocks every site.
  Particles sheet;
  const double xh = c.hopper.start_x_m, w = c.hopper.slot_width_m;
  for (double x = xh - w; x <= xh + w; x += 10e-6)
    for (double y = 0; y < ly; y += 10e-6)
      sheet.add({x, y, c.hopper.height_m}, 4e-6, kRho);
  EXPECT_EQ(src.layer(0, 0, 0.0, sheet).size(), 0u);
  // Moved one pitch down (as after a layer's interval), none is.
  Particles below = first;
  for (auto& z : below.z)
    z -= c.hopper_pitch_m();
  EXPECT_EQ(src.layer(0, 0, 0.0, below).size(), first.size());
}

TEST(Hopper, ADoseTheSlotCannotHoldIsRefusedNamingTheKeys) {
  SpreadConfig c = hopper_config();
  c.count = 200000;
  try {
    c.resolve();
    FAIL() << "no error";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("hopper.slot_width_mm"), std::string::npos) << e.what();
  }
  c = hopper_config();
  c.hopper.end_x_m = 2e-3;  // beyond the bed
  EXPECT_THROW(c.resolve(), ConfigError);
}

}  // namespace
}  // namespace layerscope::dem

// Particle storage and neighbour lists: compaction keeps ids, adaptive skins keep every
// interacting pair listed, and re-sorting by cell keeps trajectories and springs.
#include <gtest/gtest.h>

#include <cstddef>
#include <cstdint>
#include <random>
#include <set>
#include <utility>
#include <vector>

#include "dem_test_util.hpp"
#include "layerscope/dem/simulation.hpp"

namespace layerscope::dem {
namespace {

using namespace test;

TEST(Particles, CompactKeepsOrderIdsAndMassOfTheSurvivors) {
  Particles p;
  for (int i = 0; i < 5; ++i)
    p.add({i * 1e-4, 0, 0}, (10 + i) * 1e-6, kRho);
  p.compact({1, 0, 1, 0, 1});
  ASSERT_EQ(p.size(), 3U);
  EXPECT_EQ(p.id, (std::vector<std::int64_t>{0, 2, 4}));
  EXPECT_DOUBLE_EQ(p.x[1], 2e-4);
  EXPECT_DOUBLE_EQ(p.mass[2], sphere_mass(14e-6));
  EXPECT_EQ(p.add({}, 1e-5, kRho), 5);  // ids are never reused
}

// Re-sorting particles by cell renumbers them; with a few particles (one contact each, so the
// summation order cannot change) the trajectories by id must not change at all. A pair whose
// index order flips keeps its tangential spring with the sign of the new relative velocity: a
// sign error would show as a different trajectory.
TEST(Neighbours, AdaptiveSkinsKeepEveryInteractingPairListed) {
  // A granular gas in a box (no gravity, e = 0.9, cohesive range 2.5 µm): 300 spheres at
  // 0.15 m/s and ten at 0.4 m/s, so pairs keep arriving from beyond their skins. Adaptive skins
  // give the fast ones wide skins and the rest narrow ones. After every step each pair within
  // the interaction range (brute force over all pairs) must be in the list; the list must be
  // rebuilt less often than with a uniform skin.
  auto run = [](double max_factor, bool check) {
    ContactLaw law = seed_law();
    law.normal.restitution = 0.9;
    law.adhesion = AdhesionVdWDMT{};
    Particles p;
    std::mt19937 rng(23);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    const double a = 4.0 * kR, box = 10 * a;
    for (int i = 0; i < 300; ++i) {
      const double v = i % 30 == 7 ? 0.4 : 0.15;
      p.add({(i % 10 + 0.5) * a, ((i / 10) % 3 + 0.5) * a, (i / 30 + 0.5) * a}, kR, kRho,
            {v * u(rng), v * u(rng), v * u(rng)});
    }
    Domain dom{3 * a, {0, 0, 0}};
    SimulationSettings set;
    set.skin_max_factor = max_factor;
    Simulation sim(p, law, dom, set);
    sim.add_wall({{0, 0, 0}, {0, 0, 1}, {}, "floor"});
    sim.add_wall({{0, 0, box}, {0, 0, -1}, {}, "lid"});
    sim.add_wall({{0, 0, 0}, {1, 0, 0}, {}, "x_lo"});
    sim.add_wall({{box, 0, 0}, {-1, 0, 0}, {}, "x_hi"});
    std::size_t missing = 0, interacting = 0;
    for (int s = 0; s < 1500; ++s) {
      sim.run(1);
      if (!check) continue;
      std::set<std::pair<std::uint32_t, std::uint32_t>> listed;
      for (const auto& pc : sim.pairs())
        listed.insert({pc.i, pc.j});
      const auto& q = sim.particles();
      for (std::uint32_t i = 0; i < q.size(); ++i) {
        for (std::uint32_t j = i + 1; j < q.size(); ++j) {
          if (norm(sim.separation(i, j)) - q.radius[i] - q.radius[j] >= law.interaction_range_m())
            continue;
          ++interacting;
          missing += !listed.count({i, j});
        }
      }
    }
    if (check) {
      EXPECT_EQ(missing, 0u);
      EXPECT_GT(interacting, 10000u);  // about 55 000 pair-steps
    }
    return sim.neighbour_builds();
  };
  const std::size_t adaptive = run(4, true), uniform = run(1, false);
  EXPECT_LT(2 * adaptive, uniform);    // about 166 against 539: the fast spheres set it no more
  EXPECT_LE(run(16, true), adaptive);  // the default: still exact, and no more builds
}

TEST(Resort, RenumberingKeepsTrajectoriesAndSprings) {
  auto run = [](int resort_every) {
    Particles p;
    // A touching pair on the floor, right member first, and a lone sphere at x = 0: the cells
    // (by x) order them lone, left, right, which reverses the pair's index order.
    // The left one spins slowly, so the contact sticks and its spring turns in the y–z plane.
    p.add({0.30e-3 + 2 * kR - 25e-9, 0.5e-3, kR}, kR, kRho);  // overlap ≈ F_po / k_N
    p.add({0.30e-3, 0.5e-3, kR}, kR, kRho);
    p.wy[1] = 3.0, p.wz[1] = 4.0;  // rad/s: 68 µm/s at the contact, below the slip speed
    p.add({0.0, 0.5e-3, kR}, kR, kRho);
    Domain dom;
    SimulationSettings set;
    set.skin_m = 2e-8;        // rebuild (and re-sort) often
    set.skin_max_factor = 1;  // a uniform skin
    set.resort_every_builds = resort_every;
    set.resort_min_particles = 1;
    ContactLaw law = seed_law();
    law.adhesion = AdhesionVdWDMT{};  // 0.1 mJ/m²: the pair stays together while it twists
    Simulation sim(std::move(p), law, dom, set);
    sim.add_wall({{0, 0, 0}, {0, 0, 1}, {}, "floor"});
    sim.run(4000);
    EXPECT_GT(sim.neighbour_builds(), 5u);
    return sim;
  };
  const Simulation a = run(0), b = run(1);
  const auto& pa = a.particles();
  const auto& pb = b.particles();
  ASSERT_EQ(pa.size(), pb.size());
  EXPECT_NE(pb.id[0], pa.id[0]) << "the re-sort did not renumber";
  for (std::size_t i = 0; i < pa.size(); ++i) {
    std::size_t k = 0;
    while (k < pb.size() && pb.id[k] != pa.id[i])
      ++k;
    ASSERT_LT(k, pb.size());
    EXPECT_EQ(pb.x[k], pa.x[i]);
    EXPECT_EQ(pb.z[k], pa.z[i]);
    EXPECT_EQ(pb.vx[k], pa.vx[i]);
    EXPECT_EQ(pb.wy[k], pa.wy[i]);
  }
  ASSERT_EQ(a.pairs().size(), 1u);
  ASSERT_EQ(b.pairs().size(), 1u);
  const auto ha = a.pairs()[0].history.tangential_spring,
             hb = b.pairs()[0].history.tangential_spring;
  EXPECT_GT(norm(ha), 0.0);
  EXPECT_EQ(ha.x, -hb.x);  // the pair's index order is reversed in b
  EXPECT_EQ(ha.y, -hb.y);
}

TEST(Resort, StripsAcrossAWidePeriodOrderParticlesStripByStripAndKeepTheDynamics) {
  // Touching pairs settling on the floor of a 3 mm periodic width, each pair in the middle of a
  // third of the width, in a random order along x. With 1 mm strips the re-sort puts the pairs
  // of y in [0, 1) mm first, then [1, 2), then [2, 3); the motion is the same as with one strip
  // to rounding (the sums' order differs).
  auto run = [](double strip_m) {
    Particles p;
    std::mt19937_64 rng(3);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    for (int k = 0; k < 24; ++k) {
      const double y = (0.5 + k % 3) * 1e-3 + 0.3e-3 * (u(rng) - 0.5);
      const double x = 0.1e-3 + 2.5e-3 * u(rng) + 1e-7 * k;
      p.add({x, y, kR + 1e-6}, kR, kRho);
      p.add({x + 2 * kR - 25e-9, y, kR + 1e-6}, kR, kRho);
    }
    Domain dom;
    dom.period_y_m = 3e-3;
    SimulationSettings set;
    set.skin_m = 2e-8;
    set.skin_max_factor = 1;
    set.resort_every_builds = 1;
    set.resort_min_particles = 1;
    set.resort_strip_m = strip_m;
    Simulation sim(std::move(p), seed_law(), dom, set);
    sim.add_wall({{0, 0, 0}, {0, 0, 1}, {}, "floor"});
    sim.run(3000);
    EXPECT_GT(sim.neighbour_builds(), 3u);
    return sim;
  };
  const Simulation striped = run(1e-3), one = run(0);
  const auto& ps = striped.particles();
  const auto& po = one.particles();
  int last = 0;
  for (std::size_t i = 0; i < ps.size(); ++i) {
    const int strip = static_cast<int>(ps.y[i] / 1e-3);
    EXPECT_GE(strip, last) << "particle " << i;
    last = strip;
  }
  EXPECT_EQ(last, 2);
  bool renumbered = false;
  for (std::size_t i = 0; i < ps.size(); ++i) {
    renumbered = renumbered || ps.id[i] != po.id[i];
    std::size_t k = 0;
    while (k < po.size() && po.id[k] != ps.id[i])
      ++k;
    ASSERT_LT(k, po.size());
    EXPECT_NEAR(ps.z[i], po.z[k], 1e-15);
    EXPECT_NEAR(ps.x[i], po.x[k], 1e-15);
    EXPECT_NEAR(ps.vz[i], po.vz[k], 1e-12);
  }
  EXPECT_TRUE(renumbered) << "one strip orders the particles by x alone";
}

}  // namespace
}  // namespace layerscope::dem

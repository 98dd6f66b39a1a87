// The force plan's re-split of contacts into the dense lanes: once for a bed at rest, the same for
// any thread count and across a checkpoint.
#include <gtest/gtest.h>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <random>
#include <vector>

#include "dem_test_util.hpp"
#include "layerscope/dem/simulation.hpp"

namespace layerscope::dem {
namespace {

using namespace test;

// The bed at rest's lattice spacing, walls, domain and settings (also for loading its
// checkpoints).
constexpr double kBedSpacing = 1.98 * kR;
const std::vector<PlaneWall> kBedWalls = {{{0, 0, 0}, {0, 0, 1}, {}, "substrate"}};
Domain bed_domain() {
  Domain dom;
  dom.period_y_m = 10 * kBedSpacing;
  return dom;
}
SimulationSettings bed_settings(SimulationSettings set = {}) {
  set.force_chunk_particles = 16;  // 50 chunks
  return set;
}

/// 800 cohesive spheres of radii kR ± 3 % on a simple cubic lattice of spacing 1.98 kR (2 220
/// listed neighbours: x, periodic y and z, and the bottom layer on the substrate; most of them in
/// contact, the rest across small gaps), with small random velocities: a bed at rest whose
/// contacts all have fresh histories at the first build.
Simulation bed_at_rest(SimulationSettings set) {
  ContactLaw law = seed_law();
  law.adhesion = AdhesionVdWDMT{};
  const double a = kBedSpacing;
  Particles p;
  std::mt19937 rng(23);
  std::uniform_real_distribution<double> u(-1e-3, 1e-3), size(0.97 * kR, 1.03 * kR);
  for (int i = 0; i < 800; ++i) {
    const double r = size(rng);
    p.add({(i % 10) * a, ((i / 10) % 10 + 0.5) * a, 0.99 * r + (i / 100) * a}, r, kRho,
          {u(rng), u(rng), u(rng)});
  }
  Simulation sim(p, law, bed_domain(), bed_settings(set));
  for (const auto& w : kBedWalls)
    sim.add_wall(w);
  return sim;
}

TEST(Plan, ContactsOfABedAtRestJoinTheDenseLanesOnce) {
  // At the first build every history is fresh, so every contact is in the sparse parts; the first
  // evaluation moves them to the dense parts, once. The reference: the same run without re-splits
  // (the plan of the build kept until the next build), equal up to the order of the sums (the
  // differences grow from 1e-16 after a step to 1e-12 of the largest spin after 100 steps).
  Simulation a = bed_at_rest({});
  a.run(1);
  EXPECT_EQ(a.plan_resplits(), 1u);
  std::size_t contacts = 0, apart = 0;
  for (const auto& pc : a.pairs()) {
    const bool touching =
        norm(a.separation(pc.i, pc.j)) < a.particles().radius[pc.i] + a.particles().radius[pc.j];
    contacts += touching, apart += !touching;
  }
  EXPECT_GT(contacts, 1000u);
  EXPECT_GT(apart, 200u);  // (listed pairs not in contact stay in the sparse parts)
  a.run(99);
  EXPECT_EQ(a.plan_resplits(), 1u);  // few contacts made since: no further re-split
  SimulationSettings keep;
  keep.resplit_min_contacts = SIZE_MAX;
  Simulation b = bed_at_rest(keep);
  b.run(100);
  EXPECT_EQ(b.plan_resplits(), 0u);
  const auto &pa = a.particles(), &pb = b.particles();
  const double spin_max = std::abs(*std::max_element(
      pb.wy.begin(), pb.wy.end(), [](double u, double v) { return std::abs(u) < std::abs(v); }));
  EXPECT_GT(spin_max, 0.0);
  for (std::size_t i = 0; i < pa.size(); ++i) {
    ASSERT_NEAR(pa.x[i], pb.x[i], 1e-9 * kR) << "particle " << i;
    ASSERT_NEAR(pa.z[i], pb.z[i], 1e-9 * kR) << "particle " << i;
    ASSERT_NEAR(pa.wy[i], pb.wy[i], 1e-9 * spin_max) << "particle " << i;
  }
  // The histories travelled with their pairs.
  const auto ha = a.pairs(), hb = b.pairs();
  ASSERT_EQ(ha.size(), hb.size());
  double spring_max = 0.0;
  for (const auto& pc : hb)
    spring_max = std::max(spring_max, norm(pc.history.tangential_spring));
  EXPECT_GT(spring_max, 0.0);
  for (std::size_t k = 0; k < ha.size(); ++k) {
    ASSERT_EQ(ha[k].i, hb[k].i);
    ASSERT_EQ(ha[k].j, hb[k].j);
    ASSERT_LE(norm(ha[k].history.tangential_spring - hb[k].history.tangential_spring),
              1e-9 * spring_max)
        << "pair " << k;
    ASSERT_EQ(ha[k].history.tangential_stick, hb[k].history.tangential_stick) << "pair " << k;
  }
}

TEST(Plan, ReSplitIsTheSameForAnyThreadCountAndAcrossACheckpoint) {
  auto run = [](int threads) {
    omp_set_num_threads(threads);
    Simulation sim = bed_at_rest({});
    sim.run(150);
    return sim.particles();
  };
  const auto one = run(1), two = run(2), three = run(3);
  omp_set_num_threads(2);
  for (const auto* o : {&two, &three}) {
    EXPECT_EQ(one.x, o->x);
    EXPECT_EQ(one.z, o->z);
    EXPECT_EQ(one.wy, o->wy);
    EXPECT_EQ(one.fz, o->fz);
  }
  // Saved right after the re-split (the saved pair order is the new split) and resumed.
  Simulation sim = bed_at_rest({});
  sim.run(1);
  ASSERT_EQ(sim.plan_resplits(), 1u);
  const auto file =
      (std::filesystem::temp_directory_path() / "layerscope-dem-ckpt-resplit.h5").string();
  std::filesystem::remove(file);
  sim.save_checkpoint(file, "# test config", false);
  sim.run(149);
  Simulation b = Simulation::load_checkpoint(file, sim.law(), bed_domain(), bed_settings(),
                                             kBedWalls, std::nullopt);
  EXPECT_EQ(b.plan_resplits(), 1u);
  b.run(149);
  EXPECT_EQ(sim.particles().x, b.particles().x);
  EXPECT_EQ(sim.particles().z, b.particles().z);
  EXPECT_EQ(sim.particles().wy, b.particles().wy);
  EXPECT_EQ(one.x, b.particles().x);
  std::filesystem::remove(file);
}

}  // namespace
}  // namespace layerscope::dem

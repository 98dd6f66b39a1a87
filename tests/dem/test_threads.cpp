// Determinism of the parallel engine: bit-identical results for any thread count, with work
// stealing, and for run(n) against single steps.
#include <gtest/gtest.h>
#include <omp.h>

#include <algorithm>
#include <cstddef>
#include <random>

#include "dem_test_util.hpp"
#include "layerscope/dem/simulation.hpp"
#include "layerscope/dem/size_distribution.hpp"

namespace layerscope::dem {
namespace {

using namespace test;

/// `count` cohesive spheres on a tight lattice (10 × 5 per layer) with random velocities (seed
/// `seed`) above a substrate, periodic in y: many collisions, particles with several contacts at
/// once.
Simulation cohesive_lattice(unsigned seed, SimulationSettings set = {}, int count = 200) {
  ContactLaw law = seed_law();
  law.adhesion = AdhesionVdWDMT{};
  Particles p;
  LogNormalRadius dist;
  const auto r = dist.sample(static_cast<std::size_t>(count), 5);
  const double a = 2.05 * *std::max_element(r.begin(), r.end());
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-0.1, 0.1);
  for (int i = 0; i < count; ++i) {
    const Vec3 v{u(rng), u(rng), u(rng)};
    p.add({(i % 10) * a, ((i / 10) % 5 + 0.5) * a, (i / 50 + 0.5) * a},
          r[static_cast<std::size_t>(i)], kRho, v);
  }
  Domain dom;
  dom.period_y_m = 5 * a;
  Simulation sim(p, law, dom, set);
  sim.add_wall({{0, 0, 0}, {0, 0, 1}, {}, "substrate"});
  return sim;
}

TEST(Threads, ResultsAreBitIdenticalForOneTwoAndThreeThreads) {
  // 200 cohesive spheres on a tight lattice with random velocities (many collisions, particles
  // with several contacts at once) and force chunks of 16 particles: 13 chunks, many pairs
  // across chunks.
  std::size_t contacts = 0;
  auto run = [&contacts](int threads) {
    omp_set_num_threads(threads);
    SimulationSettings set;
    set.force_chunk_particles = 16;  // 13 chunks, many pairs across chunks
    Simulation sim = cohesive_lattice(11, set);
    for (int s = 0; s < 60; ++s) {
      sim.run(50);
      for (const auto& pc : sim.pairs())
        contacts += norm(sim.separation(pc.i, pc.j)) <
                    sim.particles().radius[pc.i] + sim.particles().radius[pc.j];
    }
    return sim.particles();
  };
  const auto a = run(1), b = run(2), c = run(3);
  omp_set_num_threads(2);
  EXPECT_GT(contacts / 3, 500u);  // contacts summed over 60 samples (about 1 100)
  EXPECT_EQ(a.x, b.x);
  EXPECT_EQ(a.z, b.z);
  EXPECT_EQ(a.wy, b.wy);
  EXPECT_EQ(a.x, c.x);
  EXPECT_EQ(a.fz, c.fz);
  EXPECT_EQ(a.wy, c.wy);
}

TEST(Threads, WorkTakenFromSlowerThreadsGivesTheSameBits) {
  // 2 000 spheres: 4 blocks of the walls phase and of the kicks and 125 force chunks, and more
  // threads than this machine's cores, so threads fall behind and the others take their chunks
  // and blocks (Stealing): the results must not change.
  auto run = [](int threads) {
    omp_set_num_threads(threads);
    SimulationSettings set;
    set.force_chunk_particles = 16;
    Simulation sim = cohesive_lattice(13, set, 2000);
    sim.run(150);
    return sim.particles();
  };
  const auto a = run(1), b = run(5), c = run(7);
  omp_set_num_threads(2);
  for (const auto* o : {&b, &c}) {
    EXPECT_EQ(a.x, o->x);
    EXPECT_EQ(a.vz, o->vz);
    EXPECT_EQ(a.fz, o->fz);
    EXPECT_EQ(a.wy, o->wy);
    EXPECT_EQ(a.tx, o->tx);
  }
  EXPECT_NE(a.vx, cohesive_lattice(13, {}, 2000).particles().vx);  // the run moved
}

TEST(Threads, RunIsBitIdenticalToSingleSteps) {
  // run(n) fuses each step's second half kick with the next step's first one; the same cohesive
  // lattice, 400 steps by run(), by run() in uneven batches, and one step() at a time.
  auto make = [] { return cohesive_lattice(12); };
  Simulation a = make(), b = make(), c = make();
  a.run(400);
  for (std::size_t n : {1, 7, 150, 242})
    b.run(n);
  for (int s = 0; s < 400; ++s)
    c.step();
  EXPECT_EQ(a.steps_done(), 400u);
  EXPECT_EQ(b.steps_done(), 400u);
  EXPECT_GT(a.neighbour_builds(), 1u);
  for (const Simulation* o : {&b, &c}) {
    EXPECT_EQ(a.particles().x, o->particles().x);
    EXPECT_EQ(a.particles().vz, o->particles().vz);
    EXPECT_EQ(a.particles().wx, o->particles().wx);
    EXPECT_EQ(a.particles().fy, o->particles().fy);
    EXPECT_EQ(a.time_s(), o->time_s());
  }
  // And the run moved: the velocities are not the initial ones.
  EXPECT_NE(a.particles().vx, make().particles().vx);
}

}  // namespace
}  // namespace layerscope::dem

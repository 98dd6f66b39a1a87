// The critical time step (docs/physics.md A.10) and the step a simulation takes by default.
#include <gtest/gtest.h>

#include <cmath>

#include "dem_test_util.hpp"
#include "layerscope/dem/contact/law.hpp"
#include "layerscope/dem/simulation.hpp"

namespace layerscope::dem {
namespace {

using namespace test;

TEST(TimeStep, CriticalStepOfTheSeedCase) {
  // docs/physics.md A.10: Ti-6Al-4V, R_min 10.1117 µm → 1.24 µs with tangential contact.
  EXPECT_NEAR(critical_time_step(seed_law(), sphere_mass(10.1117e-6)), 1.24e-6, 0.01e-6);
}

TEST(TimeStep, SimulationTakesTheCriticalStepOfItsLightestParticleUnlessGiven) {
  // docs/physics.md A.10: 0.75 · 0.22 · √(m_min / k_N) with tangential contact.
  Particles p;
  p.add({0, 0.5e-3, 0}, 10.1117e-6, kRho);
  p.add({1e-3, 0.5e-3, 0}, kR, kRho);
  const Simulation sim(p, seed_law(), Domain{});
  EXPECT_NEAR(sim.dt_s(), 0.75 * 0.22 * std::sqrt(sphere_mass(10.1117e-6) / 0.34), 1e-15);
  EXPECT_NEAR(sim.dt_s(), 1.24e-6, 0.01e-6);
  SimulationSettings set;
  set.dt_s = 0.8e-6;
  EXPECT_EQ(Simulation(p, seed_law(), Domain{}, set).dt_s(), 0.8e-6);
}

}  // namespace
}  // namespace layerscope::dem

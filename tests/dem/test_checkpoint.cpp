// Checkpoints: a resumed run is bit-identical to the uninterrupted one, with the roller's load,
// before the first step and while contacts change.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstddef>
#include <filesystem>
#include <optional>
#include <random>
#include <vector>

#include "dem_test_util.hpp"
#include "layerscope/dem/simulation.hpp"
#include "layerscope/dem/size_distribution.hpp"
#include "layerscope/error.hpp"

namespace layerscope::dem {
namespace {

using namespace test;

Simulation small_heap(unsigned seed, std::vector<PlaneWall>& walls, std::optional<Roller>& roller) {
  ContactLaw law = seed_law();
  law.adhesion = AdhesionVdWDMT{};
  Particles p;
  const auto r = LogNormalRadius{}.sample(300, seed);
  for (std::size_t k = 0; k < r.size(); ++k) {
    p.add({(k % 15) * 46e-6 + 30e-6, 0.05e-3 + ((k / 15) % 4) * 46e-6, 30e-6 + (k / 60) * 46e-6},
          r[k], kRho);
  }
  Domain dom;
  dom.period_y_m = 0.2e-3;
  Simulation sim(p, law, dom);
  walls = {{{0, 0, 0}, {0, 0, 1}, {}, "substrate"}};
  Roller ro;
  ro.centre_x0_m = -5e-3 + 0.1e-3;
  ro.centre_z_m = 5e-3 + 60e-6;
  ro.traverse_m_s = 0.05;
  ro.omega_rad_s = -52.36;
  roller = ro;
  for (const auto& w : walls)
    sim.add_wall(w);
  sim.set_roller(ro);
  return sim;
}

/// small_heap's state `a` saved to a temporary checkpoint `name` and loaded back.
Simulation reloaded(const Simulation& a, const char* name, const std::vector<PlaneWall>& walls,
                    const std::optional<Roller>& roller) {
  const auto file = (std::filesystem::temp_directory_path() / name).string();
  std::filesystem::remove(file);
  a.save_checkpoint(file, "# test config", false);
  Simulation b =
      Simulation::load_checkpoint(file, a.law(), Domain{0.2e-3, {0, 0, -9.81}}, {}, walls, roller);
  std::filesystem::remove(file);
  return b;
}

TEST(Checkpoint, ResumedRunIsBitIdenticalToTheUninterruptedRun) {
  std::vector<PlaneWall> walls;
  std::optional<Roller> roller;
  Simulation a = small_heap(3, walls, roller);
  a.run(4000);
  const auto file = (std::filesystem::temp_directory_path() / "layerscope-dem-ckpt.h5").string();
  std::filesystem::remove(file);
  a.save_checkpoint(file, "# test config", false);
  EXPECT_THROW(a.save_checkpoint(file, "", false), OutputError);  // no silent overwrite
  a.run(4000);
  Simulation b =
      Simulation::load_checkpoint(file, a.law(), Domain{0.2e-3, {0, 0, -9.81}}, {}, walls, roller);
  EXPECT_EQ(b.steps_done(), 4000U);
  b.run(4000);
  EXPECT_EQ(a.particles().x, b.particles().x);
  EXPECT_EQ(a.particles().z, b.particles().z);
  EXPECT_EQ(a.particles().wy, b.particles().wy);
  EXPECT_EQ(a.roller_force().x, b.roller_force().x);
  EXPECT_GT(a.pairs().size(), 0U);
  std::filesystem::remove(file);
}

TEST(Checkpoint, KeepsTheRollerLoadOfTheSavedState) {
  std::vector<PlaneWall> walls;
  std::optional<Roller> roller;
  Simulation a = small_heap(3, walls, roller);
  roller->centre_x0_m = -1.3e-3;  // its front 15 µm before the heap at the heap's top
  a.set_roller(*roller);
  for (int k = 0; k < 40 && norm(a.roller_force()) == 0.0; ++k)
    a.run(1000);
  ASSERT_GT(norm(a.roller_force()), 0.0);  // the roller is in the heap
  const Simulation b = reloaded(a, "layerscope-dem-ckpt-roller.h5", walls, roller);
  // Before any step, the loaded state reports the saved state's load.
  EXPECT_EQ(b.roller_force().x, a.roller_force().x);
  EXPECT_EQ(b.roller_force().z, a.roller_force().z);
  EXPECT_EQ(b.roller_torque().y, a.roller_torque().y);
}

TEST(Checkpoint, SavedBeforeTheFirstStepLoads) {
  // No neighbour list yet: the reference positions and skins are saved empty.
  std::vector<PlaneWall> walls;
  std::optional<Roller> roller;
  Simulation a = small_heap(3, walls, roller);
  Simulation b = reloaded(a, "layerscope-dem-ckpt-first.h5", walls, roller);
  a.run(200), b.run(200);
  EXPECT_EQ(a.particles().x, b.particles().x);
  EXPECT_EQ(a.particles().z, b.particles().z);
}

TEST(Checkpoint, ResumeIsBitIdenticalWhileContactsChange) {
  // Cohesive spheres on a tight lattice with random velocities, chunks of 16: contacts form and
  // break between the last neighbour build and the checkpoint, so the saved pair order (each
  // chunk's pairs in contact at the build first) differs from what the checkpoint's histories
  // alone would give; the resumed run must still sum in the same order.
  ContactLaw law = seed_law();
  law.adhesion = AdhesionVdWDMT{};
  Particles p;
  const auto r = LogNormalRadius{}.sample(200, 5);
  const double a = 2.05 * *std::max_element(r.begin(), r.end());
  std::mt19937 rng(17);
  std::uniform_real_distribution<double> u(-0.1, 0.1);
  for (int i = 0; i < 200; ++i) {
    p.add({(i % 10) * a, ((i / 10) % 5 + 0.5) * a, (i / 50 + 0.5) * a},
          r[static_cast<std::size_t>(i)], kRho, {u(rng), u(rng), u(rng)});
  }
  Domain dom;
  dom.period_y_m = 5 * a;
  SimulationSettings set;
  set.force_chunk_particles = 16;
  set.skin_m = 15e-6;  // few builds: many contacts change between a build and the checkpoint
  const std::vector<PlaneWall> walls = {{{0, 0, 0}, {0, 0, 1}, {}, "substrate"}};
  Simulation sim(p, law, dom, set);
  sim.add_wall(walls[0]);
  const auto file =
      (std::filesystem::temp_directory_path() / "layerscope-dem-ckpt-contacts.h5").string();
  std::filesystem::remove(file);
  // The checkpoint 25 steps after a build (after the first 200 steps).
  std::size_t since = 0, builds = sim.neighbour_builds();
  bool saved = false;
  for (int s = 0; s < 3000 && !saved; ++s) {
    sim.run(1);
    since = sim.neighbour_builds() != builds ? 0 : since + 1;
    builds = sim.neighbour_builds();
    if (s > 200 && since == 25) sim.save_checkpoint(file, "# test config", false), saved = true;
  }
  ASSERT_TRUE(saved);
  const auto saved_pairs = sim.pairs();
  sim.run(500);
  Simulation b = Simulation::load_checkpoint(file, law, dom, set, walls, std::nullopt);
  b.run(500);
  EXPECT_EQ(sim.particles().x, b.particles().x);
  EXPECT_EQ(sim.particles().z, b.particles().z);
  EXPECT_EQ(sim.particles().wy, b.particles().wy);
  // Loaded with another chunk size, the saved split does not apply: the same pairs and
  // histories, split anew.
  SimulationSettings other = set;
  other.force_chunk_particles = 24;
  Simulation c = Simulation::load_checkpoint(file, law, dom, other, walls, std::nullopt);
  const auto loaded = c.pairs();
  ASSERT_EQ(loaded.size(), saved_pairs.size());
  for (std::size_t k = 0; k < loaded.size(); ++k) {
    ASSERT_EQ(loaded[k].i, saved_pairs[k].i);
    ASSERT_EQ(loaded[k].j, saved_pairs[k].j);
    ASSERT_EQ(loaded[k].history.tangential_spring.x, saved_pairs[k].history.tangential_spring.x);
    ASSERT_EQ(loaded[k].history.rolling_stick, saved_pairs[k].history.rolling_stick);
  }
  // Split anew, the sums run in another order: the same motion to rounding.
  Simulation d = Simulation::load_checkpoint(file, law, dom, set, walls, std::nullopt);
  c.run(100), d.run(100);
  for (std::size_t i = 0; i < c.particles().size(); ++i) {
    ASSERT_NEAR(c.particles().x[i], d.particles().x[i], 1e-12) << i;
    ASSERT_NEAR(c.particles().z[i], d.particles().z[i], 1e-12) << i;
  }
  std::filesystem::remove(file);
}

}  // namespace
}  // namespace layerscope::dem

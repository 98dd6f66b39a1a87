// The step guard: runaway pair and wall overlaps and non-finite motion, spin, forces or positions
// stop the run with the step, particles and wall named.
#include <gtest/gtest.h>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <functional>
#include <limits>
#include <string>

#include "dem_test_util.hpp"
#include "layerscope/dem/simulation.hpp"
#include "layerscope/error.hpp"

namespace layerscope::dem {
namespace {

using namespace test;

TEST(Guard, RunawayOverlapStopsWithParticlesNamed) {
  ContactLaw law = seed_law();
  Particles p;
  p.add({0, 0.5e-3, 0}, kR, kRho);
  p.add({0.5 * kR, 0.5e-3, 0}, kR, kRho);  // 75 % overlap
  Domain dom;
  Simulation sim(p, law, dom);
  try {
    sim.step();
    FAIL();
  } catch (const AnalysisError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("DEM step 1 "), std::string::npos) << what;
    EXPECT_NE(what.find("particles 0 and 1"), std::string::npos) << what;
    const auto at = what.find("overlap by ");
    ASSERT_NE(at, std::string::npos) << what;
    // The overlap where the step stopped (about 1.5 R: the first drift moved them a little).
    const auto& q = sim.particles();
    const double d = std::hypot(q.x[1] - q.x[0], q.y[1] - q.y[0], q.z[1] - q.z[0]);
    EXPECT_NEAR(2 * kR - d, 1.5 * kR, 0.05 * kR);
    EXPECT_NEAR(std::stod(what.substr(at + 11)), 2 * kR - d, 0.001 * (2 * kR - d)) << what;
  }
}

/// run(steps) stops with an AnalysisError whose message holds both texts.
static void expect_stop(Simulation& sim, std::size_t steps, const std::string& a,
                        const std::string& b) {
  try {
    sim.run(steps);
    FAIL() << "no error";
  } catch (const AnalysisError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(a), std::string::npos) << what;
    EXPECT_NE(what.find(b), std::string::npos) << what;
  }
}

TEST(Guard, NonFiniteMotionStopsWithTheParticleNamed) {
  // 1 200 spheres apart above a substrate (several blocks of the walls phase, whose kicks run
  // with it); one of them gets a NaN velocity after a few steps.
  ContactLaw law = seed_law();
  Particles p;
  for (int k = 0; k < 1200; ++k)
    p.add({3 * kR * (k % 40), 3 * kR * (k / 40 % 30) + kR, 4 * kR}, kR, kRho);
  Domain dom;
  dom.period_y_m = 0;
  Simulation sim(p, law, dom);
  sim.add_wall(PlaneWall{{0, 0, 0}, {0, 0, 1}, {}, "substrate"});
  sim.run(3);
  sim.particles().vx[777] = std::numeric_limits<double>::quiet_NaN();
  expect_stop(sim, 4, "DEM step 4 ", "particle 777 has a non-finite");
}

TEST(Guard, NonFiniteSpinStopsWithTheParticleNamed) {
  // A NaN angular velocity changes no force or position until the particle's next contact; the
  // guard names it at once: a particle away from the walls (no candidate), and one resting on
  // the substrate (a wall candidate).
  ContactLaw law = seed_law();
  Domain dom;
  dom.period_y_m = 0;
  for (const double z : {4 * kR, kR}) {
    SCOPED_TRACE(z / kR);
    Particles p;
    for (int k = 0; k < 1200; ++k)
      p.add({3 * kR * (k % 40), 3 * kR * (k / 40 % 30) + kR, z}, kR, kRho);
    Simulation sim(p, law, dom);
    sim.add_wall(PlaneWall{{0, 0, 0}, {0, 0, 1}, {}, "substrate"});
    sim.run(3);
    sim.particles().wy[777] = std::numeric_limits<double>::quiet_NaN();
    expect_stop(sim, 4, "DEM step 4 ", "particle 777 has a non-finite");
  }
}

TEST(Guard, NonFiniteForceAwayFromWallsStopsWithTheParticleNamed) {
  // Two spheres 0.5 µm apart (attracting), no wall: a NaN radius gives both a NaN force while
  // their positions are finite (the guard of the particles that are no wall candidates).
  ContactLaw law = seed_law();
  Particles p;
  p.add({0, 0.5e-3, 0}, kR, kRho);
  p.add({2 * kR + 0.5e-6, 0.5e-3, 0}, kR, kRho);
  Domain dom;
  dom.gravity = {};
  Simulation sim(p, law, dom);
  sim.run(2);
  sim.particles().radius[1] = std::numeric_limits<double>::quiet_NaN();
  expect_stop(sim, 2, "DEM step 3 ", "particle 0 has a non-finite");
}

/// The overlap the guard's message gives ("... by X m").
double stated_overlap(const std::string& what) {
  const auto at = what.find(" by ");
  return at == std::string::npos ? -1.0 : std::stod(what.substr(at + 4));
}

TEST(Guard, WallOverlapBeyondTheLimitStopsWithParticleAndWallNamed) {
  ContactLaw law = seed_law();
  // One particle at `start`, the wall added by `add`; the stated overlap is the one found with
  // the forces of step 1, between the start's (`overlap(x, z)` there) and the stopped state's
  // (the kicks after the forces moved the particle on).
  const auto run_one = [&](Vec3 start, const std::function<void(Simulation&)>& add,
                           const std::string& wall,
                           const std::function<double(double, double)>& overlap) {
    Particles p;
    p.add(start, kR, kRho);
    Simulation sim(p, law, Domain{});
    add(sim);
    try {
      sim.run(5);
      FAIL() << "no error: " << wall;
    } catch (const AnalysisError& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find("DEM step 1 "), std::string::npos) << what;
      EXPECT_NE(what.find("particle 0 overlaps the " + wall + " by"), std::string::npos) << what;
      const double o0 = overlap(start.x, start.z);
      const double o2 = overlap(sim.particles().x[0], sim.particles().z[0]);
      const double stated = stated_overlap(what), tol = 0.005 * o0;  // (stated to 3 digits)
      EXPECT_GE(stated, std::min(o0, o2) - tol) << what << " " << o0 << " " << o2;
      EXPECT_LE(stated, std::max(o0, o2) + tol) << what << " " << o0 << " " << o2;
      EXPECT_GT(stated, 0.5 * kR) << what;
    }
  };
  const Vec3 low{0.1e-3, 0.5e-3, 0.3 * kR};  // 0.7 R into the substrate z = 0
  // The plane's signed gap: 0.7 R deep, beyond 0.5 R.
  run_one(
      low,
      [](Simulation& s) {
        s.add_wall({{0, 0, 0}, {0, 0, 1}, {}, "substrate"});
      },
      "wall 'substrate'", [](double, double z) { return kR - z; });
  // A centre inside the roller has no facet contact at all (it is past the surface): the
  // particle is 0.5 mm inside a 5 mm roller.
  run_one(
      low,
      [](Simulation& s) {
        Roller ro;
        ro.traverse_m_s = 0.0, ro.centre_x0_m = 0.1e-3, ro.centre_z_m = 4.5e-3;
        s.set_roller(ro);
      },
      "roller (its centre is inside the roller)",
      [](double x, double z) {
        // R + the depth below the facets' inscribed circle (radius 5 mm · cos(π/125))
        return kR + (5e-3 * std::cos(kPi / 125) - std::hypot(x - 0.1e-3, z - 4.5e-3));
      });
  // From outside, 0.7 R into the roller's facet below the centre.
  Roller ro;
  ro.traverse_m_s = 0.0, ro.centre_x0_m = 0.1e-3, ro.centre_z_m = 5e-3;
  const double below = roller_contacts(ro, {0.1e-3, 0.5e-3, -kR}, kR, 5e-6, 0.0).at(0).gap;
  run_one(
      {0.1e-3, 0.5e-3, -kR + below + 0.7 * kR}, [&](Simulation& s) { s.set_roller(ro); }, "roller",
      [&](double x, double z) {
        return -roller_contacts(ro, {x, 0.5e-3, z}, kR, 5e-6, 0.0).at(0).gap;
      });
  // A centre inside the blade's box (x ∈ [0, 0.2] mm, z ∈ [0, 5] mm): R + its depth.
  Blade b;
  b.z_min_m = 0.0, b.traverse_m_s = 0.0;
  run_one(
      low, [&](Simulation& s) { s.set_blade(b); }, "blade (its centre is inside the blade)",
      [](double x, double z) {
        return kR + std::min({x, 0.2e-3 - x, z});
      });
  // From outside, 0.7 R into the blade's front face x = 0.2 mm.
  run_one(
      {0.2e-3 + 0.3 * kR, 0.5e-3, 1e-3}, [&](Simulation& s) { s.set_blade(b); }, "blade",
      [](double x, double) { return kR - (x - 0.2e-3); });
}

TEST(Guard, WallOverlapNamesTheFirstParticleForAnyThreadCount) {
  // 1 200 spheres apart above the substrate (three blocks of the walls phase); particles 100 and
  // 900 start 0.7 R into it.
  const int threads = omp_get_max_threads();
  for (const int t : {1, 2}) {
    omp_set_num_threads(t);
    Particles p;
    for (int k = 0; k < 1200; ++k) {
      const double z = k == 100 || k == 900 ? 0.3 * kR : 4 * kR;
      p.add({3 * kR * (k % 40), 3 * kR * (k / 40 % 30) + kR, z}, kR, kRho);
    }
    Domain dom;
    dom.period_y_m = 0;
    Simulation sim(p, seed_law(), dom);
    sim.add_wall(PlaneWall{{0, 0, 0}, {0, 0, 1}, {}, "substrate"});
    expect_stop(sim, 3, "DEM step 1 ", "particle 100 overlaps the wall 'substrate'");
  }
  omp_set_num_threads(threads);
}

TEST(Guard, NonFinitePositionStopsTheNeighbourBuild) {
  Particles p;
  p.add({0, 0.5e-3, 0}, kR, kRho);
  p.add({std::numeric_limits<double>::quiet_NaN(), 0.5e-3, 0}, kR, kRho);
  Simulation sim(p, seed_law(), Domain{});
  expect_stop(sim, 1, "neighbour build at t = 0 s", "particle 1 has a non-finite position");
}

}  // namespace
}  // namespace layerscope::dem

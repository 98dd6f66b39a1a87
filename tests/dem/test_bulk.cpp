// Bulk behaviour of many spheres: energy conserved without damping, contacts across the periodic
// boundary, the packing fraction of a poured bed and the heap angle against surface energy.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "dem_test_util.hpp"
#include "layerscope/dem/simulation.hpp"
#include "layerscope/dem/size_distribution.hpp"

namespace layerscope::dem {
namespace {

using namespace test;

TEST(Energy, ConservedWithoutDampingOver10000Steps) {
  ContactLaw law;
  law.normal.restitution = 1.0;  // d_N = 0
  law.normal.tension_cutoff = false;
  law.tangential.friction = 0.0;
  law.rolling = std::monostate{};
  Particles p;
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-0.02, 0.02);
  for (int a = 0; a < 3; ++a) {
    for (int b = 0; b < 3; ++b) {
      for (int c = 0; c < 3; ++c) {
        p.add({a * 2.05 * kR, 0.1e-3 + b * 2.05 * kR, c * 2.05 * kR},
              kR * (1 + 0.05 * ((a + b + c) % 3)), kRho, {u(rng), u(rng), u(rng)});
      }
    }
  }
  Domain dom;
  dom.gravity = {0, 0, 0};
  SimulationSettings set;
  // Velocity Verlet: the energy error during a contact scales as (ω dt)²; dt = t_c/2000 keeps it
  // near 3e-7 of the total.
  set.dt_s = contact_time(law.normal, 0.5 * sphere_mass(kR)) / 2000.0;
  Simulation sim(p, law, dom, set);
  sim.compute_forces();
  const double e0 = sim.kinetic_energy() + sim.spring_energy();
  double worst = 0.0, most_spring = 0.0;
  for (int s = 0; s < 10000; ++s) {
    sim.step();
    const double spring = sim.spring_energy();
    most_spring = std::max(most_spring, spring);
    worst = std::max(worst, std::abs(sim.kinetic_energy() + spring - e0) / e0);
  }
  EXPECT_GT(most_spring, 1e-3 * e0);  // collisions did happen
  EXPECT_LT(worst, 1e-6);
}

TEST(Periodic, ContactsAcrossTheYBoundaryUseTheMinimumImage) {
  ContactLaw law = seed_law();
  Particles p;
  const double ly = 1e-3;
  p.add({0, 0.4 * kR, 0}, kR, kRho);
  p.add({0, ly - 1.4 * kR, 0}, kR, kRho);  // image at y = −1.4 R: overlap 0.2 R
  Domain dom;
  dom.period_y_m = ly;
  dom.gravity = {0, 0, 0};
  Simulation sim(p, law, dom);
  sim.compute_forces();
  const double expected = law.normal.stiffness_n_m * 0.2 * kR;
  EXPECT_NEAR(sim.particles().fy[0], expected, 1e-9 * expected);  // pushed to +y
  EXPECT_NEAR(sim.particles().fy[1], -expected, 1e-9 * expected);
  EXPECT_NEAR(sim.separation(0, 1).y, -1.8 * kR, 1e-15);
}

/// Spheres of the seed distribution rained onto the substrate from a loose lattice inside a box
/// (x walls, periodic y) and settled; returns the simulation.
Simulation settle(double surface_energy, double box_x_m, double column_x_m, int n, unsigned seed,
                  int steps) {
  ContactLaw law = seed_law();
  if (surface_energy > 0) law.adhesion = AdhesionVdWDMT{surface_energy, 4e-19, 2.5e-6, true};
  const auto r = LogNormalRadius{}.sample(static_cast<std::size_t>(n), seed);
  Particles p;
  const double a = 2.1 * 22e-6;
  const int nx = std::max(1, static_cast<int>(column_x_m / a)), ny = 4;
  const double x0 = 0.5 * (box_x_m - nx * a);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> jitter(-1e-6, 1e-6);
  // Alternate layers are offset by half a cell (one column fewer) so that spheres fall into the
  // gaps below instead of stacking into friction-held columns.
  int k = 0;
  for (int l = 0; k < n; ++l) {
    const double off = (l % 2) * 0.5 * a;
    for (int j = 0; j < ny && k < n; ++j) {
      for (int i = 0; i < nx - (l % 2) && k < n; ++i, ++k) {
        p.add({x0 + (i + 0.5) * a + off + jitter(rng), (j + 0.5) * a + off + jitter(rng),
               (l + 0.5) * a + 1e-6},
              r[static_cast<std::size_t>(k)], kRho, {jitter(rng) * 1e4, jitter(rng) * 1e4, 0.0});
      }
    }
  }
  Domain dom;
  dom.period_y_m = ny * a;
  Simulation sim(p, law, dom);
  sim.add_wall({{0, 0, 0}, {0, 0, 1}, {}, "substrate"});
  sim.add_wall({{0, 0, 0}, {1, 0, 0}, {}, "x_lo"});
  sim.add_wall({{box_x_m, 0, 0}, {-1, 0, 0}, {}, "x_hi"});
  sim.run(static_cast<std::size_t>(steps));
  return sim;
}

TEST(Packing, PouredNonCohesiveBedSettlesTo055To064) {
  // 900 spheres in a 0.5 mm wide box; packing measured in the bed's core (away from walls,
  // floor and free surface) as sphere volume with centres inside / core volume.
  const double box = 0.5e-3;
  auto sim = settle(0.0, box, box, 900, 11, 40000);
  const auto& p = sim.particles();
  std::vector<double> zs(p.z.begin(), p.z.end());
  std::sort(zs.begin(), zs.end());
  const double top = zs[zs.size() * 95 / 100];  // free surface, robust to a stray particle
  const double zlo = 60e-6, zhi = top - 60e-6, xlo = 60e-6, xhi = box - 60e-6;
  ASSERT_GT(zhi, zlo + 60e-6);
  double vol = 0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    if (p.z[i] > zlo && p.z[i] < zhi && p.x[i] > xlo && p.x[i] < xhi) {
      vol += 4.0 / 3.0 * kPi * std::pow(p.radius[i], 3);
    }
  }
  const double phi = vol / ((zhi - zlo) * (xhi - xlo) * 4 * 2.1 * 22e-6);
  EXPECT_GT(phi, 0.55);
  EXPECT_LT(phi, 0.64);
  RecordProperty("packing_fraction", std::to_string(phi));
  // At rest.
  EXPECT_LT(sim.kinetic_energy(), 1e-15);
}

/// Heap angle (degrees) from the heap's height and the half-width of its base.
double heap_angle(const Simulation& sim, double box) {
  const auto& p = sim.particles();
  double top = 0, lo = box, hi = 0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    top = std::max(top, p.z[i] + p.radius[i]);
    if (p.z[i] < 30e-6) lo = std::min(lo, p.x[i]), hi = std::max(hi, p.x[i]);
  }
  return std::atan(top / (0.5 * (hi - lo))) * 180.0 / kPi;
}

TEST(Repose, HeapAngleGrowsWithSurfaceEnergy) {
  // A narrow column released in a wide box spreads into a heap; cohesion keeps it steeper.
  const double box = 1.6e-3;
  const double a0 = heap_angle(settle(0.02e-3, box, 0.2e-3, 600, 5, 40000), box);
  const double a1 = heap_angle(settle(2.56e-3, box, 0.2e-3, 600, 5, 40000), box);
  RecordProperty("angle_low_gamma_deg", std::to_string(a0));
  RecordProperty("angle_high_gamma_deg", std::to_string(a1));
  EXPECT_GT(a1, a0 + 5.0) << "0.02 mJ/m2: " << a0 << " deg, 2.56 mJ/m2: " << a1 << " deg";
}

}  // namespace
}  // namespace layerscope::dem

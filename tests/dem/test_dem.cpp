#include <gtest/gtest.h>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <functional>
#include <limits>
#include <numbers>
#include <random>
#include <set>

#include "layerscope/dem/contact/law.hpp"
#include "layerscope/dem/simulation.hpp"
#include "layerscope/dem/size_distribution.hpp"
#include "layerscope/error.hpp"

namespace layerscope::dem {
namespace {

constexpr double kR = 13.4968e-6;  // median Ti-6Al-4V radius (Table S1)
constexpr double kRho = 4430.0;
const double kPi = std::numbers::pi;

double sphere_mass(double r) {
  return kRho * 4.0 / 3.0 * kPi * r * r * r;
}

ContactLaw seed_law() {
  ContactLaw law;  // Table S1 defaults: k_N 0.34 N/m, e 0.4, ν 0.342, μ 0.4, μ_R 0.07
  return law;
}

struct Collision {
  double restitution, duration_s;
};

/// Head-on collision of two equal spheres (gravity off), measured from the simulation.
Collision head_on(const ContactLaw& law, double approach_m_s) {
  Particles p;
  p.add({0, 0.5e-3, 0}, kR, kRho, {0.5 * approach_m_s, 0, 0});
  p.add({2 * kR + 1e-7, 0.5e-3, 0}, kR, kRho, {-0.5 * approach_m_s, 0, 0});
  const double m_eff = 0.5 * sphere_mass(kR);
  Domain dom;
  dom.gravity = {0, 0, 0};
  SimulationSettings set;
  set.dt_s = contact_time(law.normal, m_eff) / 2000.0;
  Simulation sim(p, law, dom, set);
  double in_contact = 0.0;
  bool touched = false;
  for (int s = 0; s < 400000; ++s) {
    sim.step();
    const double gap = norm(sim.separation(0, 1)) - 2 * kR;
    if (gap < 0) {
      in_contact += sim.dt_s();
      touched = true;
    } else if (touched) {
      break;
    }
  }
  const auto& q = sim.particles();
  return {(q.vx[1] - q.vx[0]) / approach_m_s, in_contact};
}

TEST(ContactLaw, StiffnessRatioFromPoisson) {
  EXPECT_NEAR(TangentialLinear{}.kappa(), 0.79373, 1e-5);  // PHYSICS.md A.12
}

TEST(Restitution, HeadOnPairMatchesTheLawWithAndWithoutTensionCutoff) {
  ContactLaw law = seed_law();
  // With the cut-off the effective restitution of e = 0.4 is 0.472 (PHYSICS.md A.3).
  EXPECT_NEAR(head_on(law, 0.05).restitution, 0.472, 0.01 * 0.472);
  law.normal.tension_cutoff = false;
  EXPECT_NEAR(head_on(law, 0.05).restitution, 0.4, 0.01 * 0.4);
  law.normal.restitution = 0.8;
  EXPECT_NEAR(head_on(law, 0.05).restitution, 0.8, 0.01 * 0.8);
}

TEST(Restitution, ContactDurationIsPiOverTheDampedFrequency) {
  ContactLaw law = seed_law();
  law.normal.tension_cutoff = false;
  const double m_eff = 0.5 * sphere_mass(kR);
  // The damped oscillator from e alone (PHYSICS.md A.3): ζ = |ln e| / √(ln²e + π²) = 0.280 for
  // e = 0.4, t_c = π / (ω_0 √(1 − ζ²)).
  const double le = std::log(law.normal.restitution);
  const double zeta = std::abs(le) / std::sqrt(le * le + kPi * kPi);
  EXPECT_NEAR(zeta, 0.280, 0.0005);
  const double w_d = std::sqrt(law.normal.stiffness_n_m / m_eff) * std::sqrt(1 - zeta * zeta);
  EXPECT_NEAR(head_on(law, 0.05).duration_s, kPi / w_d, 0.01 * kPi / w_d);
  // Seed-paper scale: ~27 µs for two median Ti particles (PHYSICS.md A.10).
  EXPECT_NEAR(kPi / w_d, 27e-6, 1.5e-6);
}

TEST(Tangential, SticksBelowAndSlidesAtMuTimesTheNormalForce) {
  ContactLaw law = seed_law();
  law.rolling = std::monostate{};
  const double gap = -0.1e-6;  // fixed overlap: f_n = k g = −0.034 µN
  ContactGeometry g{{0, 0, -1}, gap, kR, 0.0, sphere_mass(kR), true};
  ContactKinematics kin{{1e-4, 0, 0}, {}, {}, {}};
  ContactHistory h;
  const double dt = 1e-6, fn = std::abs(law.normal.stiffness_n_m * gap);
  const double cap = law.tangential.friction * fn;
  const double k_t = law.tangential.kappa() * law.normal.stiffness_n_m;
  // d_T = d_N = 2 ζ √(k_N m*) with ζ from e (PHYSICS.md A.3, A.4); on a wall m* = m.
  const double le = std::log(law.normal.restitution);
  const double d_t = 2 * std::abs(le) / std::sqrt(le * le + kPi * kPi) *
                     std::sqrt(law.normal.stiffness_n_m * sphere_mass(kR));
  int first_slip = -1;
  for (int s = 0; s < 2000; ++s) {
    const auto c = law.compute(g, kin, h, dt);
    const double ft = std::hypot(c.force_i.x, c.force_i.y);
    EXPECT_LE(ft, cap * (1 + 1e-12));
    if (first_slip < 0 && !h.tangential_stick) first_slip = s;
    if (first_slip < 0) {
      // Sticking: spring + dashpot, the spring grown by v_t dt per step.
      EXPECT_NEAR(ft, k_t * (s + 1) * dt * 1e-4 + d_t * 1e-4, 1e-9 * cap);
    } else {
      EXPECT_NEAR(ft, cap, 1e-9 * cap);  // sliding: held at the Coulomb limit
    }
  }
  // The first slip comes where k_t ξ + d_t v_t reaches μ|f_n|.
  const double expected = (cap - d_t * 1e-4) / (k_t * dt * 1e-4);
  EXPECT_NEAR(first_slip, expected, 1.0);
}

TEST(Rolling, TorqueSaturatesAtMuRTimesNormalForceTimesRollingRadius) {
  ContactLaw law = seed_law();
  law.tangential.friction = 0.0;
  const double gap = -0.2e-6;
  ContactGeometry g{{0, 0, -1}, gap, kR, 0.0, sphere_mass(kR), true};
  ContactKinematics kin{{}, {0, 50.0, 0}, {}, {}};
  ContactHistory h;
  double m = 0.0;
  for (int s = 0; s < 5000; ++s)
    m = norm(law.compute(g, kin, h, 1e-6).torque_i);
  const double r_r = kR + gap;  // wall
  EXPECT_NEAR(m, 0.07 * law.normal.stiffness_n_m * std::abs(gap) * r_r, 1e-12 * m);
  // It resists the rotation.
  EXPECT_LT(law.compute(g, kin, h, 1e-6).torque_i.y, 0.0);
}

TEST(Adhesion, PullOffAndRegularisationGap) {
  AdhesionVdWDMT a;  // γ 0.1 mJ/m², A 4e-19 J
  const double r_eff = 0.5 * kR;
  EXPECT_NEAR(a.pull_off_n(r_eff), 4 * kPi * 0.1e-3 * r_eff, 1e-20);
  EXPECT_NEAR(a.pull_off_n(r_eff), 8.48e-9, 0.05e-9);  // PHYSICS.md A.6: 8.5 nN
  // g0 = sqrt(A/(24 π γ)) whatever the radius: 7.3 nm for 0.1 mJ/m².
  EXPECT_NEAR(a.g0_m(5e-6), std::sqrt(4e-19 / (24 * kPi * 0.1e-3)), 1e-18);
  EXPECT_NEAR(a.g0_m(5e-6), a.g0_m(22e-6), 1e-18);
  EXPECT_NEAR(a.g0_m(5e-6), 7.28e-9, 0.02e-9);
  // Shifted curve is continuous at contact and reaches zero at the cut-off.
  EXPECT_NEAR(a.force_n(0.0, r_eff), a.pull_off_n(r_eff), 1e-12 * a.pull_off_n(r_eff));
  EXPECT_EQ(a.force_n(2.5e-6, r_eff), 0.0);
  a.shifted = false;
  EXPECT_NEAR(a.force_n(0.5 * a.g0_m(r_eff), r_eff), a.pull_off_n(r_eff), 1e-20);
  EXPECT_NEAR(a.force_n(a.g0_m(r_eff), r_eff), a.pull_off_n(r_eff), 1e-9 * a.pull_off_n(r_eff));
}

TEST(Adhesion, TheContactLawFollowsTheCurveAcrossTheGap) {
  // The engine's law (the scalar kernel; the lanes are checked against it in PairBatch.*) between
  // two median spheres, R* = R/2, against PHYSICS.md A.6: pull-off 4πγR* in contact, shifted
  // A R* / (6 (g + g0)²) across a gap with g0 = √(A / (24πγ)), unshifted A R* / (6 g²) beyond g0
  // and 4πγR* below it, nothing from the cut-off (2.5 µm) on.
  ContactLaw law = seed_law();
  law.adhesion = AdhesionVdWDMT{};  // γ 0.1 mJ/m², A 4e-19 J, cut-off 2.5 µm, shifted
  const double gamma = 0.1e-3, hamaker = 4e-19, r_eff = 0.5 * kR;
  const double f_po = 4 * kPi * gamma * r_eff, g0 = std::sqrt(hamaker / (24 * kPi * gamma));
  const auto at = [&](double gap) {
    const ContactGeometry g{{1, 0, 0}, gap, kR, kR, 0.5 * sphere_mass(kR), false};
    ContactHistory h;
    return law.compute(g, ContactKinematics{}, h, 1e-7);
  };
  EXPECT_NEAR(at(-1e-8).adhesion_force, f_po, 1e-12 * f_po);
  for (const double gap : {0.0, 0.5 * g0, g0, 10 * g0, 1e-6, 2.4e-6}) {
    const double want = hamaker * r_eff / (6 * (gap + g0) * (gap + g0));
    const auto c = at(gap);
    EXPECT_NEAR(c.adhesion_force, want, 1e-9 * want) << gap;
    EXPECT_NEAR(c.force_i.x, want, 1e-9 * want) << gap;  // towards the partner, nothing else
    EXPECT_EQ(c.force_i.y, 0.0);
  }
  EXPECT_NEAR(at(0.0).adhesion_force, f_po, 1e-9 * f_po);  // continuous at contact
  EXPECT_EQ(at(2.5e-6).adhesion_force, 0.0);
  EXPECT_EQ(at(2.5e-6).force_i.x, 0.0);
  std::get<AdhesionVdWDMT>(law.adhesion).shifted = false;
  EXPECT_NEAR(at(0.5 * g0).adhesion_force, f_po, 1e-12 * f_po);
  EXPECT_NEAR(at(2 * g0).adhesion_force, 0.25 * f_po, 1e-9 * f_po);
  EXPECT_NEAR(at(1e-6).adhesion_force, hamaker * r_eff / (6 * 1e-12), 1e-9 * f_po);
}

/// A sphere resting on a plane wall under adhesion, pulled up by a body force F (as gravity).
double gap_after_pull(double fraction_of_pull_off) {
  ContactLaw law = seed_law();
  law.adhesion = AdhesionVdWDMT{};
  const double f_po = std::get<AdhesionVdWDMT>(law.adhesion).pull_off_n(kR);  // wall: R* = R
  Particles p;
  p.add({0, 0.5e-3, kR}, kR, kRho);
  Domain dom;
  dom.gravity = {0, 0, fraction_of_pull_off * f_po / sphere_mass(kR)};
  SimulationSettings set;
  set.dt_s = 2e-7;
  Simulation sim(p, law, dom, set);
  sim.add_wall({{0, 0, 0}, {0, 0, 1}, {}, "substrate"});
  sim.run(20000);
  return sim.particles().z[0] - kR;
}

TEST(Adhesion, RestingSphereNeedsExactlyThePullOffForceToLift) {
  EXPECT_LT(gap_after_pull(0.99), 0.0);     // still in contact
  EXPECT_GT(gap_after_pull(1.01), 2.5e-6);  // gone beyond the adhesion cut-off
}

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

TEST(TimeStep, CriticalStepOfTheSeedCase) {
  // PHYSICS.md A.10: Ti-6Al-4V, R_min 10.1117 µm → 1.24 µs with tangential contact.
  EXPECT_NEAR(critical_time_step(seed_law(), sphere_mass(10.1117e-6)), 1.24e-6, 0.01e-6);
}

TEST(TimeStep, SimulationTakesTheCriticalStepOfItsLightestParticleUnlessGiven) {
  // PHYSICS.md A.10: 0.75 · 0.22 · √(m_min / k_N) with tangential contact.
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

TEST(LawValidation, MessagesNameSlotModelAndKey) {
  ContactLaw law;
  law.normal.restitution = 1.5;
  try {
    law.validate();
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("contact.normal (linear): restitution"),
              std::string::npos);
  }
  law = ContactLaw{};
  law.adhesion = AdhesionVdWDMT{0.1e-3, -1.0, 2.5e-6, true};
  EXPECT_THROW(law.validate(), ConfigError);
}

TEST(SizeDistribution, ClampPutsTenPercentAtTheLowerCutoff) {
  // R_min = 10.1117 µm is the 10th percentile (PHYSICS.md A.9): 10 % of the clamped draws sit on
  // it.
  LogNormalRadius d;
  const auto r = d.sample(200000, 42);
  const auto at_min = std::count(r.begin(), r.end(), d.min_m);
  EXPECT_NEAR(static_cast<double>(at_min) / 200000.0, 0.100, 0.003);
  EXPECT_NEAR(d.quantile_m(0.1), 10.1117e-6, 0.001e-6);
  d.mode = CutoffMode::truncate;
  const auto t = d.sample(20000, 42);
  EXPECT_EQ(std::count_if(t.begin(), t.end(), [&](double x) { return x < d.min_m || x > d.max_m; }),
            0);
  EXPECT_EQ(d.sample(100, 7), d.sample(100, 7));  // seeded
}

TEST(SizeDistribution, FitReproducesTable1Ti64CoarseWithin1Percent) {
  // Seed paper Table 1, Ti-6Al-4V 15–45 µm: D10 23.4, D50 31.5, D90 43.4 µm.
  const auto f = fit_lognormal_d10_d50_d90(23.4, 31.5, 43.4);
  EXPECT_NEAR(f.d10, 23.4, 0.01 * 23.4);
  EXPECT_NEAR(f.d50, 31.5, 0.01 * 31.5);
  EXPECT_NEAR(f.d90, 43.4, 0.01 * 43.4);
  // Least squares in log space has the closed form σ = Σ z ln D / Σ z², ln D50 = mean ln D.
  const double z = 1.2815515655446004;
  EXPECT_NEAR(f.sigma, (std::log(43.4) - std::log(23.4)) / (2 * z), 1e-12);
  EXPECT_NEAR(std::log(f.median_diameter), (std::log(23.4) + std::log(31.5) + std::log(43.4)) / 3,
              1e-12);
}

TEST(SizeDistribution, FitOfTheOtherTable1PowdersIsTheLeastSquaresOptimum) {
  // Seed paper Table 1, Ti-6Al-4V 0–20 µm (9.3 / 14.0 / 19.1) and Al-10Si-Mg 20–63 µm
  // (32.7 / 44.7 / 64.9). Their D50² is 10 % and 6 % off D10·D90, so no log-normal meets all three
  // to 1 %: the least-squares optimum in log space misses them by +1.65 / −3.23 / +1.65 % and
  // −1.00 / +2.03 / −1.00 %. References: scipy.optimize.least_squares on ln D(z) − ln D_measured
  // (Debian's python3-scipy, z from scipy.stats.norm.ppf), not this code.
  struct Ref {
    double d10, d50, d90, sigma, median, f10, f50, f90;
  };
  for (const Ref& r :
       {Ref{9.3, 14.0, 19.1, 0.2807822776, 13.5481953634, 9.4538, 13.5482, 19.4159},
        Ref{32.7, 44.7, 64.9, 0.2674385347, 45.6071909821, 32.3731, 45.6072, 64.2513}}) {
    const auto f = fit_lognormal_d10_d50_d90(r.d10, r.d50, r.d90);
    EXPECT_NEAR(f.sigma, r.sigma, 1e-9);
    EXPECT_NEAR(f.median_diameter, r.median, 1e-8);
    EXPECT_NEAR(f.d10, r.f10, 1e-4);
    EXPECT_NEAR(f.d50, r.f50, 1e-4);
    EXPECT_NEAR(f.d90, r.f90, 1e-4);
  }
}

}  // namespace
}  // namespace layerscope::dem

namespace layerscope::dem {
namespace {

TEST(Roller, FacetsSitInsideTheCircleByTheSagitta) {
  Roller ro;  // 10 mm diameter, 125 facets (seed paper)
  ro.traverse_m_s = 0.0;
  ro.centre_z_m = 0.0;
  ro.phase_rad = -std::numbers::pi / 2 - std::numbers::pi / 125;  // a facet centred at the bottom
  const double sag = 5e-3 * (1 - std::cos(std::numbers::pi / 125));
  EXPECT_NEAR(sag, 1.58e-6, 0.01e-6);  // PHYSICS.md A.8
  const double r = 10e-6;
  // Sphere centre straight below the bottom facet's midpoint, 5 µm below the true circle.
  const auto c = roller_contacts(ro, {0, 0, -5e-3 - r - 5e-6}, r, 1e-5, 0.0);
  ASSERT_FALSE(c.empty());
  EXPECT_FALSE(c[0].on_edge);
  EXPECT_NEAR(c[0].gap, 5e-6 + sag, 1e-12);  // the chord lies inside the circle
  EXPECT_NEAR(c[0].n.z, 1.0, 1e-12);
}

TEST(Roller, ContactVelocityIncludesOmegaCrossR) {
  Roller ro;
  ro.traverse_m_s = 0.05;
  ro.omega_rad_s = -500.0 * 2 * std::numbers::pi / 60;  // 500 rpm counter-rotation
  const Vec3 bottom{0, 0, -5e-3};
  const Vec3 v = ro.velocity_at(bottom, 0.0);
  // Lowest point moves in +x relative to the centre: v_T + ω R = 0.05 + 0.2618 m/s.
  EXPECT_NEAR(v.x, 0.05 + 52.35987755982988 * 5e-3, 1e-12);
  EXPECT_NEAR(v.z, 0.0, 1e-15);
  EXPECT_NEAR(ro.velocity_at({5e-3, 0, 0}, 0.0).z, 52.35987755982988 * 5e-3,
              1e-12);  // front point moves up
}

TEST(Roller, TurningRollerDragsATouchingParticleAlongItsSurfaceVelocity) {
  // A particle at rest touching the bottom of a roller that turns in place (0.1 µm overlap, no
  // gravity): the contact's sliding velocity is the roller's ω × r alone, −ω R x̂ at the bottom
  // (ω about +y). Sticking, the first evaluation's tangential force is (d_T + k_T dt) |ω R| along
  // the surface velocity, d_T = 2ζ√(k_N m) (A.3, A.4; well below μ|F_n|).
  ContactLaw law = seed_law();
  law.rolling = std::monostate{};
  const auto fx_after_step = [&](double omega) {
    Roller ro;
    ro.traverse_m_s = 0.0, ro.omega_rad_s = omega, ro.centre_z_m = 5e-3;
    const double gap = roller_contacts(ro, {0, 0.5e-3, -kR}, kR, 5e-6, 0.0).at(0).gap;
    Particles p;
    p.add({0, 0.5e-3, -kR + gap + 0.1e-6}, kR, kRho);  // (its gap to the facet: −0.1 µm)
    Domain dom;
    dom.gravity = {};
    SimulationSettings set;
    set.dt_s = 1e-6;
    Simulation sim(p, law, dom, set);
    sim.set_roller(ro);
    sim.compute_forces();
    return sim.particles().fx[0];
  };
  const double le = std::log(law.normal.restitution);
  const double d_t = 2 * std::abs(le) / std::sqrt(le * le + kPi * kPi) *
                     std::sqrt(law.normal.stiffness_n_m * sphere_mass(kR));
  const double k_t = law.tangential.kappa() * law.normal.stiffness_n_m;
  const double want = (d_t + k_t * 1e-6) * 0.2 * 5e-3;  // |ω| = 0.2 rad/s, R = 5 mm
  ASSERT_LT(want, 0.5 * law.tangential.friction * 0.34 * 0.1e-6);
  // The facet under the particle is tilted by a quarter of a facet's angle (the normal force has
  // an x part, the same for any ω): the drag is the part that changes sign with ω.
  const double still = fx_after_step(0.0), ahead = fx_after_step(-0.2), back = fx_after_step(0.2);
  EXPECT_LT(std::abs(still), 0.02 * 0.34 * 0.1e-6);      // ~ |F_n| sin(0.25 · 2π / 125)
  EXPECT_NEAR(0.5 * (ahead - back), want, 0.01 * want);  // the bottom moves in +x for ω < 0
  EXPECT_NEAR(ahead + back, 2 * still, 0.02 * want);
}

TEST(Roller, FacetEdgeCrossingKeepsTheTangentialHistory) {
  // A particle held in place (its state restored after every step) under a turning roller: the
  // facets slide past at 0.05 m/s, so the contact crosses a facet edge every 5 ms. The tangential
  // spring, sliding at the Coulomb limit, must carry across each edge; a reset would drop it to
  // one step's increment (v_t dt = 0.05 µm) instead of ~4 µm.
  ContactLaw law = seed_law();
  law.rolling = std::monostate{};
  const double r = kR;
  Particles p;
  p.add({0, 0.5e-3, 0}, r, kRho);
  Domain dom;
  dom.gravity = {0, 0, 0};
  SimulationSettings set;
  set.dt_s = 1e-6;
  set.overlap_limit_fraction = 1.0;  // (the held overlap, 74 % of R, is beyond the default 0.5)
  Simulation sim(p, law, dom, set);
  Roller ro;
  ro.traverse_m_s = 0.0;
  ro.omega_rad_s = 10.0;
  ro.centre_z_m = r - 10e-6 + 5e-3;  // 10 µm into the circle (≥ 8.4 µm into any facet)
  sim.set_roller(ro);
  int last_facet = -1, crossings = 0;
  double last_norm = 0, smallest_after_start = 1.0;
  for (int s = 0; s < 12000; ++s) {
    sim.step();
    auto& q = sim.particles();
    q.x[0] = 0, q.y[0] = 0.5e-3, q.z[0] = 0;
    q.vx[0] = q.vy[0] = q.vz[0] = q.wx[0] = q.wy[0] = q.wz[0] = 0;
    const auto c = roller_contacts(ro, q.position(0), r, 0.0, sim.time_s());
    ASSERT_FALSE(c.empty());
    const double xi = norm(sim.roller_history(0).tangential_spring);
    if (s > 200) smallest_after_start = std::min(smallest_after_start, xi);
    if (last_facet >= 0 && c[0].facet != last_facet) ++crossings;
    last_facet = c[0].facet;
    last_norm = xi;
  }
  EXPECT_GE(crossings, 2);
  EXPECT_GT(last_norm, 1e-6);
  EXPECT_GT(smallest_after_start, 1e-6);  // never restarted from zero
}

}  // namespace
}  // namespace layerscope::dem

#include <filesystem>
#include <fstream>
#include <sstream>

#include "layerscope/dem/io/vtk.hpp"

namespace layerscope::dem {
namespace {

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

/// The Float32 values of the base64 DataArray `name` of a VTK XML file with UInt32 headers
/// (RFC 4648 decoded here, independently of the writer); empty when absent or malformed.
std::vector<float> vtk_floats(const std::string& xml, const std::string& name) {
  const auto at = xml.find("Name=\"" + name + "\"");
  if (at == std::string::npos) return {};
  const auto b = xml.find('>', at) + 1, e = xml.find("</DataArray>", at);
  const std::string alphabet = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::vector<unsigned char> bytes;
  unsigned acc = 0;
  int bits = 0;
  for (std::size_t k = b; k < e && xml[k] != '='; ++k) {
    const auto v = alphabet.find(xml[k]);
    if (v == std::string::npos) return {};
    acc = (acc << 6) | static_cast<unsigned>(v), bits += 6;
    if (bits >= 8) bits -= 8, bytes.push_back(static_cast<unsigned char>((acc >> bits) & 0xffu));
  }
  if (bytes.size() < 4) return {};
  std::uint32_t count = 0;
  std::memcpy(&count, bytes.data(), 4);
  if (count != bytes.size() - 4 || count % 4 != 0) return {};
  std::vector<float> out(count / 4);
  std::memcpy(out.data(), bytes.data() + 4, count);
  return out;
}

TEST(Vtk, SnapshotIsWellFormedAndDecodes) {
  Particles p;
  p.add({1e-3, 2e-3, 3e-3}, 10e-6, kRho, {0.1, 0, 0});
  p.add({4e-3, 5e-3, 6e-3}, 20e-6, kRho);
  p.fz[1] = -2.5e-9;
  const auto dir = std::filesystem::temp_directory_path();
  const auto f = (dir / "layerscope-snap.vtp").string();
  std::filesystem::remove(f);
  write_vtp(f, p, 0.5, false);
  std::stringstream ss;
  ss << std::ifstream(f).rdbuf();
  const std::string s = ss.str();
  EXPECT_NE(s.find("NumberOfPoints=\"2\""), std::string::npos);
  EXPECT_NE(s.find("Name=\"radius\""), std::string::npos);
  // The arrays decode to the particles' values (float32).
  EXPECT_EQ(vtk_floats(s, "Points"),
            (std::vector<float>{1e-3f, 2e-3f, 3e-3f, 4e-3f, 5e-3f, 6e-3f}));
  EXPECT_EQ(vtk_floats(s, "radius"), (std::vector<float>{10e-6f, 20e-6f}));
  EXPECT_EQ(vtk_floats(s, "velocity"), (std::vector<float>{0.1f, 0, 0, 0, 0, 0}));
  EXPECT_EQ(vtk_floats(s, "force"), (std::vector<float>{0, 0, 0, 0, 0, -2.5e-9f}));
  EXPECT_EQ(base64(reinterpret_cast<const unsigned char*>("Man"), 3), "TWFu");  // RFC 4648
  EXPECT_EQ(base64(reinterpret_cast<const unsigned char*>("Ma"), 2), "TWE=");
  PvdSeries series{{{0.0, "a.vtp"}, {0.5, "layerscope-snap.vtp"}}};
  const auto pvd = (dir / "layerscope-series.pvd").string();
  std::filesystem::remove(pvd);
  series.write(pvd, false);
  std::stringstream ps;
  ps << std::ifstream(pvd).rdbuf();
  EXPECT_NE(ps.str().find("timestep=\"0.5\""), std::string::npos);
  std::filesystem::remove(f);
  std::filesystem::remove(pvd);
}

}  // namespace
}  // namespace layerscope::dem

namespace layerscope::dem {
namespace {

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

namespace layerscope::dem {
namespace {

TEST(Blade, SharpAndRoundedEdgesGiveTheClosestPoint) {
  Blade b;  // x ∈ [0, 0.2] mm, z ∈ [0.1, 5] mm
  b.traverse_m_s = 0.0;
  // Behind the blade (x < 0): the normal from the particle to the blade is +x.
  auto c = b.contact({-20e-6, 0, 1e-3}, 10e-6, 0.0);
  ASSERT_TRUE(c.has_value());
  EXPECT_NEAR(c->gap, 10e-6, 1e-15);
  EXPECT_NEAR(c->n.x, 1.0, 1e-15);
  // Below the bottom-left corner: distance to the corner point.
  c = b.contact({-30e-6, 0, 60e-6}, 10e-6, 0.0);
  EXPECT_NEAR(c->gap, std::hypot(30e-6, 40e-6) - 10e-6, 1e-15);
  // Rounded edge of 20 µm: distance to the inner corner (20, 120) µm minus 20 µm.
  b.edge_radius_m = 20e-6;
  c = b.contact({-30e-6, 0, 60e-6}, 10e-6, 0.0);
  EXPECT_NEAR(c->gap, std::hypot(50e-6, 60e-6) - 20e-6 - 10e-6, 1e-15);
  // Moving: at t = 1 ms a 50 mm/s blade has advanced 50 µm.
  b.edge_radius_m = 0;
  b.traverse_m_s = 0.05;
  c = b.contact({-50e-6, 0, 1e-3}, 10e-6, 1e-3);  // face now at x = 50 µm: 100 µm away
  EXPECT_NEAR(c->gap, 100e-6 - 10e-6, 1e-12);
  EXPECT_THROW((Blade{0, 1e-5, 0, 1e-3, 1e-5, 0}.validate()), ConfigError);
}

TEST(Blade, PushesAParticleAlongTheSubstrate) {
  ContactLaw law = seed_law();
  Particles p;
  p.add({0.3e-3, 0.5e-3, kR}, kR, kRho);
  Domain dom;
  Simulation sim(p, law, dom);
  sim.add_wall({{0, 0, 0}, {0, 0, 1}, {}, "substrate"});
  Blade b;  // bottom 10 µm above the substrate, front at x = 0.2 mm, 50 mm/s
  b.z_min_m = 10e-6;
  sim.set_blade(b);
  sim.run(8000);  // ~10 ms: the front travels 0.5 mm
  EXPECT_GT(sim.particles().x[0], 0.3e-3 + 0.1e-3);
  // Ahead of the blade's front face, never through it.
  EXPECT_GT(sim.particles().x[0] - kR, 0.05 * sim.time_s() + 0.2e-3 - 1e-6);
}

}  // namespace
}  // namespace layerscope::dem

namespace layerscope::dem {
namespace {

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

}  // namespace
}  // namespace layerscope::dem

namespace layerscope::dem {
namespace {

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

}  // namespace
}  // namespace layerscope::dem

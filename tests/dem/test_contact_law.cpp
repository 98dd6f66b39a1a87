// The contact law (docs/physics.md A): restitution and duration of a head-on collision, tangential
// stick and slip, rolling resistance, vdW-DMT adhesion and the law's validation messages.
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <variant>

#include "dem_test_util.hpp"
#include "layerscope/dem/contact/law.hpp"
#include "layerscope/dem/simulation.hpp"
#include "layerscope/error.hpp"

namespace layerscope::dem {
namespace {

using namespace test;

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
  EXPECT_NEAR(TangentialLinear{}.kappa(), 0.79373, 1e-5);  // docs/physics.md A.12
}

TEST(Restitution, HeadOnPairMatchesTheLawWithAndWithoutTensionCutoff) {
  ContactLaw law = seed_law();
  // With the cut-off the effective restitution of e = 0.4 is 0.472 (docs/physics.md A.3).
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
  // The damped oscillator from e alone (docs/physics.md A.3): ζ = |ln e| / √(ln²e + π²) = 0.280 for
  // e = 0.4, t_c = π / (ω_0 √(1 − ζ²)).
  const double le = std::log(law.normal.restitution);
  const double zeta = std::abs(le) / std::sqrt(le * le + kPi * kPi);
  EXPECT_NEAR(zeta, 0.280, 0.0005);
  const double w_d = std::sqrt(law.normal.stiffness_n_m / m_eff) * std::sqrt(1 - zeta * zeta);
  EXPECT_NEAR(head_on(law, 0.05).duration_s, kPi / w_d, 0.01 * kPi / w_d);
  // Seed-paper scale: ~27 µs for two median Ti particles (docs/physics.md A.10).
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
  // d_T = d_N = 2 ζ √(k_N m*) with ζ from e (docs/physics.md A.3, A.4); on a wall m* = m.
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
  EXPECT_NEAR(a.pull_off_n(r_eff), 8.48e-9, 0.05e-9);  // docs/physics.md A.6: 8.5 nN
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
  // two median spheres, R* = R/2, against docs/physics.md A.6: pull-off 4πγR* in contact, shifted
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

}  // namespace
}  // namespace layerscope::dem

namespace layerscope::dem {
namespace {

/// A wall contact of a sphere overlapping by 1 µm, sliding along x at 1 mm/s and spinning about
/// y: the closed forms of the LAMMPS-compatible options.
struct WallSlide {
  ContactGeometry g;
  ContactKinematics k;
  WallSlide() {
    g.n = {0, 0, -1};  // from the particle down to the wall
    g.gap = -1e-6;
    g.r_i = 20e-6;
    g.m_eff = 1e-10;
    g.wall = true;
    k.v_i = {1e-3, 0, 0};
    k.w_i = {0, 10.0, 0};
  }
};

TEST(ContactLawOptions, TangentialDampingRatioScalesTheDashpot) {
  ContactLaw law;
  law.tangential.friction = 10.0;  // no slip
  law.rolling = std::monostate{};
  const auto lc0 = law.constants();
  law.tangential.damping_ratio = 0.5;
  const auto lc = law.constants();
  WallSlide s;
  ContactHistory h0, h;
  const double dt = 1e-7;
  const auto c0 = law.compute(s.g, s.k, h0, dt, lc0);
  const auto c = law.compute(s.g, s.k, h, dt, lc);
  // f_t = −k_T ξ − d_T v_t with ξ = dt v_t on a fresh contact: the dashpot part halves.
  const double d_n = lc.damping_per_sqrt_m * std::sqrt(s.g.m_eff);
  const Vec3 v_t = s.k.v_i + cross(s.k.w_i, (s.g.r_i + 0.5 * s.g.gap) * s.g.n);
  const double want = -(lc.k_t * dt + 0.5 * d_n) * v_t.x;
  EXPECT_NEAR(c.force_i.x, want, 1e-12 * std::abs(want));
  EXPECT_NEAR(c0.force_i.x - c.force_i.x, -0.5 * d_n * v_t.x, 1e-12 * std::abs(d_n * v_t.x));
}

TEST(ContactLawOptions, LeverArmRadiusUsesTheRadiusForVelocityAndTorque) {
  ContactLaw law;
  law.tangential.friction = 10.0;
  law.rolling = std::monostate{};
  law.lever_arm = LeverArm::radius;
  const auto lc = law.constants();
  WallSlide s;
  ContactHistory h;
  const auto c = law.compute(s.g, s.k, h, 1e-7, lc);
  // v_t = v + ω × (R n): with ω = 10 e_y and n = −e_z, ω × R n = −10 R e_x.
  const double v_t = 1e-3 - 10.0 * s.g.r_i;
  const double d_n = lc.damping_per_sqrt_m * std::sqrt(s.g.m_eff);
  EXPECT_NEAR(c.force_i.x, -(lc.k_t * 1e-7 + d_n) * v_t, 1e-12 * std::abs(d_n * v_t));
  // Torque R n × f_t: (0, 0, −R) × (f, 0, 0) = (0, −R f, 0).
  EXPECT_NEAR(c.torque_i.y, -s.g.r_i * c.force_i.x + 0.0, 1e-12 * std::abs(s.g.r_i * c.force_i.x));
}

TEST(ContactLawOptions, HistoryAlwaysGrowsAfterASlip) {
  // Step 1 slips; step 2 moves back at 1 µm/s. "sticking" (4C) keeps the rescaled spring of the
  // slip (it did not stick), "always" (LAMMPS) adds dt·v first.
  ContactLaw law;
  law.normal.restitution = 1.0;  // no dashpot: the rescaled spring is −f_cap / k
  law.tangential.friction = 1e-5;
  law.rolling = std::monostate{};
  WallSlide s;
  s.k.w_i = {0, 0, 0};
  const double dt = 1e-7, v2 = -1e-6;
  for (bool always : {false, true}) {
    law.tangential.history_always = always;
    const auto lc = law.constants();
    ContactHistory h;
    law.compute(s.g, s.k, h, dt, lc);
    ASSERT_FALSE(h.tangential_stick);
    const double xi1 = h.tangential_spring.x;
    ContactKinematics back = s.k;
    back.v_i = {v2, 0, 0};
    law.compute(s.g, back, h, dt, lc);
    const double want = always ? xi1 + dt * v2 : xi1;
    EXPECT_NEAR(h.tangential_spring.x, want, 1e-9 * std::abs(dt * v2)) << always;
  }
}

}  // namespace
}  // namespace layerscope::dem

// The spreading tools as walls: the tessellated roller (facets, contact velocity, drag, history
// across facet edges) and the blade (closest point, pushing a particle).
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <variant>

#include "dem_test_util.hpp"
#include "layerscope/dem/simulation.hpp"
#include "layerscope/error.hpp"

namespace layerscope::dem {
namespace {

using namespace test;

TEST(Roller, FacetsSitInsideTheCircleByTheSagitta) {
  Roller ro;  // 10 mm diameter, 125 facets (seed paper)
  ro.traverse_m_s = 0.0;
  ro.centre_z_m = 0.0;
  ro.phase_rad = -std::numbers::pi / 2 - std::numbers::pi / 125;  // a facet centred at the bottom
  const double sag = 5e-3 * (1 - std::cos(std::numbers::pi / 125));
  EXPECT_NEAR(sag, 1.58e-6, 0.01e-6);  // docs/physics.md A.8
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

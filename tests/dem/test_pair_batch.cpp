// The vectorised pair kernels against the scalar reference kernel (ContactLaw::compute): every
// instruction set this processor runs must give bit-identical forces, torques and histories for
// random contacts (sticking and slipping springs, fresh and rotated histories) under several
// laws, and the same separations as Simulation::separation.
#include <gtest/gtest.h>

#include <bit>
#include <cstdint>
#include <random>
#include <vector>

#include "layerscope/dem/contact/law.hpp"
#include "layerscope/dem/simulation.hpp"
#include "pair_batch.hpp"

using namespace layerscope::dem;

namespace {

constexpr double kR = 13.4968e-6;
constexpr double kRho = 4430.0;

bool same(double a, double b) {
  return std::bit_cast<std::uint64_t>(a) == std::bit_cast<std::uint64_t>(b);
}

struct Lanes {
  std::vector<double> x, y, z, vx, vy, vz, wx, wy, wz, r, m;
  batch::ParticleArrays arrays(double ly) const {
    return {x.data(),  y.data(),  z.data(),  vx.data(), vy.data(), vz.data(),
            wx.data(), wy.data(), wz.data(), r.data(),  m.data(),  ly};
  }
};

/// kBlock pairs (2b, 2b + 1) with gaps drawn from [gap_lo, gap_hi) · R, random velocities of
/// scale v (m/s) and spin of scale v/R.
Lanes random_pairs(std::mt19937& rng, double gap_lo, double gap_hi, double v) {
  Lanes L;
  std::uniform_real_distribution<double> u(-1.0, 1.0), g(gap_lo, gap_hi), s(0.6, 1.6);
  for (int b = 0; b < batch::kBlock; ++b) {
    const double ri = kR * s(rng), rj = kR * s(rng);
    Vec3 dir{u(rng), u(rng), u(rng)};
    dir = dir / norm(dir);
    const double d = ri + rj + g(rng) * kR;
    const Vec3 xi{1e-3 * u(rng), 0.5e-3 + 0.4e-3 * u(rng), 1e-3 * u(rng)};
    const Vec3 xj = xi + d * dir;
    for (const auto& [p, r] : {std::pair{xi, ri}, std::pair{xj, rj}}) {
      L.x.push_back(p.x), L.y.push_back(p.y), L.z.push_back(p.z), L.r.push_back(r);
      L.m.push_back(kRho * 4.18879020478639 * r * r * r);
      L.vx.push_back(v * u(rng)), L.vy.push_back(v * u(rng)), L.vz.push_back(v * u(rng));
      L.wx.push_back(v / r * u(rng)), L.wy.push_back(v / r * u(rng)),
          L.wz.push_back(v / r * u(rng));
    }
  }
  return L;
}

ContactLaw seed_law() {
  ContactLaw law;
  law.adhesion = AdhesionVdWDMT{0.1e-3, 4e-19, 2.5e-6, true};
  return law;
}

/// Runs the scalar kernel and every available vectorised one on the same contacts and compares.
void check_contacts(const ContactLaw& law, double v, unsigned seed) {
  std::mt19937 rng(seed);
  const LawConstants lc = law.constants();
  const Lanes L = random_pairs(rng, -0.3, -1e-6, v);
  const auto pa = L.arrays(0.0);
  const double dt = 1e-6;
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<ContactHistory> hist(batch::kBlock);
  for (int b = 0; b < batch::kBlock; ++b) {
    auto& h = hist[static_cast<std::size_t>(b)];
    if (b % 4 == 0) continue;                       // fresh
    const double scale = b % 4 == 1 ? 1e-9 : 1e-7;  // sticking, slipping
    h.tangential_spring = {scale * u(rng), scale * u(rng), scale * u(rng)};
    h.rolling_spring = {scale * u(rng), scale * u(rng), scale * u(rng)};
    h.tangential_stick = b % 3 != 0;
    h.rolling_stick = b % 5 != 0;
  }
  batch::Contacts c{};
  for (int b = 0; b < batch::kBlock; ++b) {
    const std::size_t i = 2 * static_cast<std::size_t>(b), j = i + 1;
    c.i[b] = static_cast<std::int32_t>(i), c.j[b] = static_cast<std::int32_t>(j);
    c.dx[b] = L.x[j] - L.x[i], c.dy[b] = L.y[j] - L.y[i], c.dz[b] = L.z[j] - L.z[i];
    c.dist[b] = std::sqrt(c.dx[b] * c.dx[b] + c.dy[b] * c.dy[b] + c.dz[b] * c.dz[b]);
    c.gap[b] = c.dist[b] - L.r[i] - L.r[j];
    const auto& h = hist[static_cast<std::size_t>(b)];
    c.tsx[b] = h.tangential_spring.x, c.tsy[b] = h.tangential_spring.y;
    c.tsz[b] = h.tangential_spring.z;
    c.rsx[b] = h.rolling_spring.x, c.rsy[b] = h.rolling_spring.y, c.rsz[b] = h.rolling_spring.z;
    c.tstick[b] = h.tangential_stick ? 1.0 : 0.0, c.rstick[b] = h.rolling_stick ? 1.0 : 0.0;
  }
  int slipped = 0;
  for (auto isa : {batch::Isa::baseline, batch::Isa::avx2, batch::Isa::avx512}) {
    if (!batch::available(isa)) continue;
    SCOPED_TRACE(batch::name(isa));
    batch::Contacts out = c;
    batch::contacts(out, batch::kBlock, dt, pa, lc, isa);
    for (int b = 0; b < batch::kBlock; ++b) {
      const std::size_t i = 2 * static_cast<std::size_t>(b), j = i + 1;
      ContactHistory h = hist[static_cast<std::size_t>(b)];
      const Vec3 d{c.dx[b], c.dy[b], c.dz[b]};
      const ContactGeometry g{
          d / c.dist[b], c.gap[b], L.r[i], L.r[j], L.m[i] * L.m[j] / (L.m[i] + L.m[j]), false};
      const ContactKinematics kin{{L.vx[i], L.vy[i], L.vz[i]},
                                  {L.wx[i], L.wy[i], L.wz[i]},
                                  {L.vx[j], L.vy[j], L.vz[j]},
                                  {L.wx[j], L.wy[j], L.wz[j]}};
      const auto ref = law.compute(g, kin, h, dt, lc);
      slipped += !h.tangential_stick;
      SCOPED_TRACE(b);
      EXPECT_TRUE(same(out.fx[b], ref.force_i.x) && same(out.fy[b], ref.force_i.y) &&
                  same(out.fz[b], ref.force_i.z));
      EXPECT_TRUE(same(out.tix[b], ref.torque_i.x) && same(out.tiy[b], ref.torque_i.y) &&
                  same(out.tiz[b], ref.torque_i.z));
      EXPECT_TRUE(same(out.tjx[b], ref.torque_j.x) && same(out.tjy[b], ref.torque_j.y) &&
                  same(out.tjz[b], ref.torque_j.z));
      EXPECT_TRUE(same(out.tsx[b], h.tangential_spring.x) &&
                  same(out.tsy[b], h.tangential_spring.y) &&
                  same(out.tsz[b], h.tangential_spring.z));
      EXPECT_TRUE(same(out.rsx[b], h.rolling_spring.x) && same(out.rsy[b], h.rolling_spring.y) &&
                  same(out.rsz[b], h.rolling_spring.z));
      EXPECT_EQ(out.tstick[b] != 0.0, h.tangential_stick);
      EXPECT_EQ(out.rstick[b] != 0.0, h.rolling_stick);
    }
  }
  if (law.tangential.friction > 0) {
    EXPECT_GT(slipped, 0);  // both branches of the Coulomb cap are exercised
  }
}

}  // namespace

TEST(PairBatch, ContactsAreBitIdenticalToTheScalarKernel) {
  check_contacts(seed_law(), 0.05, 1);
  check_contacts(seed_law(), 1e-4, 2);  // mostly sticking
}

TEST(PairBatch, ContactsWithoutCutoffWithRegularisedDampingAndSlotsOff) {
  ContactLaw a = seed_law();
  a.normal.tension_cutoff = false;
  a.normal.damping_reg_factor = 0.2;
  check_contacts(a, 0.05, 3);
  ContactLaw b = seed_law();
  b.tangential.friction = 0.0;
  b.rolling = std::monostate{};
  check_contacts(b, 0.05, 4);
  ContactLaw c;  // no adhesion
  check_contacts(c, 0.05, 5);
  ContactLaw d = seed_law();
  d.rolling = std::monostate{};
  check_contacts(d, 0.05, 6);
}

TEST(PairBatch, AttractionsAreBitIdenticalShiftedAndUnshifted) {
  for (bool shifted : {true, false}) {
    ContactLaw law = seed_law();
    std::get<AdhesionVdWDMT>(law.adhesion).shifted = shifted;
    const LawConstants lc = law.constants();
    std::mt19937 rng(7);
    // Gaps from 0 to just under the cut-off (2.5 µm = 0.185 R), some below g0 (0.33 nm).
    const Lanes L = random_pairs(rng, 0.0, 0.18, 0.01);
    batch::Attractions a{};
    for (int b = 0; b < batch::kBlock; ++b) {
      const std::size_t i = 2 * static_cast<std::size_t>(b), j = i + 1;
      a.i[b] = static_cast<std::int32_t>(i), a.j[b] = static_cast<std::int32_t>(j);
      a.dx[b] = L.x[j] - L.x[i], a.dy[b] = L.y[j] - L.y[i], a.dz[b] = L.z[j] - L.z[i];
      a.dist[b] = std::sqrt(a.dx[b] * a.dx[b] + a.dy[b] * a.dy[b] + a.dz[b] * a.dz[b]);
      a.gap[b] = b < 4 ? lc.g0 * (0.5 * b) : a.dist[b] - L.r[i] - L.r[j];  // 0, g0/2, g0, 1.5 g0
    }
    for (auto isa : {batch::Isa::baseline, batch::Isa::avx2, batch::Isa::avx512}) {
      if (!batch::available(isa)) continue;
      SCOPED_TRACE(batch::name(isa));
      batch::Attractions out = a;
      batch::attractions(out, batch::kBlock, L.arrays(0.0), lc, isa);
      for (int b = 0; b < batch::kBlock; ++b) {
        const std::size_t i = 2 * static_cast<std::size_t>(b), j = i + 1;
        ContactHistory h;
        const Vec3 d{a.dx[b], a.dy[b], a.dz[b]};
        const ContactGeometry g{d / a.dist[b], a.gap[b], L.r[i], L.r[j], 1.0, false};
        const auto ref = law.compute(g, ContactKinematics{}, h, 1e-6, lc);
        EXPECT_GT(ref.adhesion_force, 0.0);
        EXPECT_TRUE(same(out.fx[b], ref.force_i.x) && same(out.fy[b], ref.force_i.y) &&
                    same(out.fz[b], ref.force_i.z))
            << "lane " << b << " gap " << a.gap[b];
      }
    }
  }
}

TEST(PairBatch, SeparationsMatchTheSimulationsMinimumImage) {
  std::mt19937 rng(9);
  Lanes L = random_pairs(rng, -0.2, 0.2, 0.0);
  const double ly = 1e-3;
  for (std::size_t k = 1; k < L.y.size(); k += 4)
    L.y[k] += ly * static_cast<double>(k % 3) - ly;  // images one period away, both sides
  Particles p;
  for (std::size_t k = 0; k < L.x.size(); ++k)
    p.add({L.x[k], L.y[k], L.z[k]}, L.r[k], kRho);
  Domain dom;
  dom.period_y_m = ly;
  const Simulation sim(p, ContactLaw{}, dom);
  batch::Block blk{};
  for (int b = 0; b < batch::kBlock; ++b)
    blk.i[b] = 2 * b, blk.j[b] = 2 * b + 1;
  for (auto isa : {batch::Isa::baseline, batch::Isa::avx2, batch::Isa::avx512}) {
    if (!batch::available(isa)) continue;
    SCOPED_TRACE(batch::name(isa));
    batch::Block out = blk;
    batch::separations(out, batch::kBlock, L.arrays(ly), isa);
    for (int b = 0; b < batch::kBlock; ++b) {
      const auto i = static_cast<std::size_t>(2 * b), j = i + 1;
      const Vec3 d = sim.separation(i, j);
      EXPECT_TRUE(same(out.dx[b], d.x) && same(out.dy[b], d.y) && same(out.dz[b], d.z)) << b;
      EXPECT_TRUE(same(out.dist[b], norm(d)));
      EXPECT_TRUE(same(out.gap[b], norm(d) - L.r[i] - L.r[j]));
      EXPECT_LT(std::abs(out.dy[b]), 0.5 * ly);
    }
  }
}

TEST(PairBatch, ScalarAndVectorisedSimulationsAreBitIdentical) {
  // A cohesive pour of 300 spheres, its contacts in SIMD lanes or by the scalar kernel.
  auto run = [](bool vectorised) {
    ContactLaw law = seed_law();
    Particles p;
    std::mt19937 rng(13);
    std::uniform_real_distribution<double> u(-0.05, 0.05);
    const double a = 2.4 * kR;
    for (int i = 0; i < 300; ++i)
      p.add({(i % 10) * a, ((i / 10) % 6 + 0.5) * a, (i / 60 + 0.5) * a}, kR * (0.8 + 0.001 * i),
            kRho, {u(rng), u(rng), u(rng)});
    Domain dom;
    dom.period_y_m = 6 * a;
    SimulationSettings set;
    set.vectorised_pairs = vectorised;
    set.force_chunk_particles = 64;
    Simulation sim(p, law, dom, set);
    sim.add_wall({{0, 0, 0}, {0, 0, 1}, {}, "substrate"});
    sim.run(3000);
    return sim.particles();
  };
  const auto a = run(true), b = run(false);
  EXPECT_EQ(a.x, b.x);
  EXPECT_EQ(a.z, b.z);
  EXPECT_EQ(a.wy, b.wy);
  EXPECT_EQ(a.fz, b.fz);
}

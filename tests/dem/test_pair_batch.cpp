// The vectorised pair kernel against the scalar reference (Simulation::separation and
// ContactLaw::compute): every instruction set this processor runs must give bit-identical
// kinds, gaps, forces, torques and histories for random pairs (in contact with sticking and
// slipping springs and fresh or rotated histories, attracting across a gap, far; images across
// the periodic boundary) under several laws, in the sparse form (contacts packed) and the dense
// form (the whole law on every lane).
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cstdint>
#include <limits>
#include <random>
#include <vector>

#include "dem_test_util.hpp"
#include "layerscope/dem/contact/law.hpp"
#include "layerscope/dem/simulation.hpp"
#include "pair_batch.hpp"

using namespace layerscope::dem;

namespace {

using test::kR;
using test::kRho;
constexpr double kLy = 1e-3;
constexpr batch::Isa kIsas[] = {batch::Isa::baseline, batch::Isa::avx2, batch::Isa::avx512};

bool same(double a, double b) {
  return std::bit_cast<std::uint64_t>(a) == std::bit_cast<std::uint64_t>(b);
}

/// The seed law with the van der Waals DMT adhesion on.
ContactLaw cohesive_law() {
  ContactLaw law;
  law.adhesion = AdhesionVdWDMT{0.1e-3, 4e-19, 2.5e-6, true};
  return law;
}

/// kBlock pairs (2b, 2b + 1) with gaps drawn from [gap_lo, gap_hi) · R, velocities of scale v
/// (m/s), spins of scale v/R, some partners one period away in y, and random histories.
struct Case {
  Particles p;
  std::vector<std::uint32_t> i, j;
  PairHistories h;
  batch::ParticleArrays arrays() const {
    return {p.x.data(),  p.y.data(),  p.z.data(),  p.vx.data(),     p.vy.data(),   p.vz.data(),
            p.wx.data(), p.wy.data(), p.wz.data(), p.radius.data(), p.mass.data(), kLy};
  }
  std::vector<double> sqrt_m;  // per pair, batch::pair_sqrt_masses
  batch::PairArrays pairs(PairHistories& hh, std::vector<std::uint8_t>& live) const {
    return {i.data(),         j.data(),         hh.tsx.data(), hh.tsy.data(),
            hh.tsz.data(),    hh.rsx.data(),    hh.rsy.data(), hh.rsz.data(),
            hh.tstick.data(), hh.rstick.data(), live.data(),   sqrt_m.data()};
  }
  /// The engine's live flags: 0 exactly for the fresh histories.
  std::vector<std::uint8_t> live() const {
    std::vector<std::uint8_t> l(i.size());
    for (std::size_t b = 0; b < l.size(); ++b) {
      const ContactHistory hb = h.get(b);
      const Vec3 &t = hb.tangential_spring, &r = hb.rolling_spring;
      l[b] = !(t.x == 0.0 && t.y == 0.0 && t.z == 0.0 && r.x == 0.0 && r.y == 0.0 && r.z == 0.0 &&
               hb.tangential_stick && hb.rolling_stick);
    }
    return l;
  }
};

Case make_case(unsigned seed, double gap_lo, double gap_hi, double v) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0), g(gap_lo, gap_hi), s(0.6, 1.6);
  Case c;
  c.h.assign_fresh(batch::kBlock);
  for (int b = 0; b < batch::kBlock; ++b) {
    const double ri = kR * s(rng), rj = kR * s(rng);
    Vec3 dir{u(rng), u(rng), u(rng)};
    dir = dir / norm(dir);
    const Vec3 xi{1e-3 * u(rng), 0.5e-3 + 0.45e-3 * u(rng), 1e-3 * u(rng)};
    Vec3 xj = xi + (ri + rj + g(rng) * kR) * dir;
    if (b % 5 == 1) xj.y += kLy * (b % 2 ? 1.0 : -1.0);  // an image one period away
    for (const auto& [x, r] : {std::pair{xi, ri}, std::pair{xj, rj}}) {
      c.p.add(x, r, kRho, {v * u(rng), v * u(rng), v * u(rng)});
      c.p.wx.back() = v / r * u(rng), c.p.wy.back() = v / r * u(rng);
      c.p.wz.back() = v / r * u(rng);
    }
    c.i.push_back(static_cast<std::uint32_t>(2 * b));
    c.j.push_back(static_cast<std::uint32_t>(2 * b + 1));
    if (b % 4 == 0) continue;                       // fresh history
    const double scale = b % 4 == 1 ? 1e-9 : 1e-7;  // sticking, slipping
    ContactHistory hb;
    hb.tangential_spring = {scale * u(rng), scale * u(rng), scale * u(rng)};
    hb.rolling_spring = {scale * u(rng), scale * u(rng), scale * u(rng)};
    hb.tangential_stick = b % 3 != 0;
    hb.rolling_stick = b % 5 != 0;
    c.h.set(static_cast<std::size_t>(b), hb);
  }
  c.sqrt_m.resize(c.i.size());
  batch::pair_sqrt_masses(c.i.data(), c.j.data(), c.i.size(), c.p.mass.data(), c.sqrt_m.data());
  return c;
}

/// Runs the scalar reference and every available instruction set on the case and compares;
/// returns how many pairs were of each kind (far, attracting, contact) and how many slipped.
std::array<int, 4> check(const ContactLaw& law, const Case& c) {
  const LawConstants lc = law.constants();
  const double dt = 1e-6;
  Domain dom;
  dom.period_y_m = kLy;
  const Simulation sim(c.p, law, dom);
  std::array<int, 4> count{};
  // The particles' records (read by the AVX2 and AVX-512 lanes instead of gathers when given).
  std::vector<double> rec;
  double* pos4 = batch::aligned_records(rec, c.p.size());
  batch::write_records(c.arrays(), 0, c.p.size(), pos4, pos4 + batch::mot8_offset(c.p.size()));
  // Each instruction set, sparse and dense, and AVX2 and AVX-512 with the records.
  for (int form = 0; form < 2 * 5; ++form) {
    const auto isa = kIsas[form / 2 < 3 ? form / 2 : form / 2 - 2];
    const bool records = form / 2 >= 3;
    const bool dense = form % 2 == 1;
    if (!batch::available(isa)) continue;
    SCOPED_TRACE(batch::name(isa));
    SCOPED_TRACE(dense ? "dense" : "sparse");
    SCOPED_TRACE(records ? "records" : "arrays");
    batch::ParticleArrays pa = c.arrays();
    if (records) pa.pos4 = pos4, pa.mot8 = pos4 + batch::mot8_offset(c.p.size());
    PairHistories hh = c.h;
    auto live = c.live();
    batch::BlockOut o{};
    batch::pairs(c.pairs(hh, live), 0, batch::kBlock, dt, pa, lc, o, isa, dense);
    count = {};
    for (int b = 0; b < batch::kBlock; ++b) {
      SCOPED_TRACE(b);
      const std::size_t i = c.i[static_cast<std::size_t>(b)], j = c.j[static_cast<std::size_t>(b)];
      const Vec3 d = sim.separation(i, j);
      const double dist = norm(d);
      const double gap = dist - c.p.radius[i] - c.p.radius[j];
      EXPECT_TRUE(same(o.gap[b], gap));
      ContactHistory h = c.h.get(static_cast<std::size_t>(b));
      ContactContribution ref;
      double kind = 0.0;
      if (gap >= lc.range || !(dist > 0)) {
        h = {};
      } else {
        const ContactGeometry g{d * (1.0 / dist),
                                gap,
                                c.p.radius[i],
                                c.p.radius[j],
                                c.p.mass[i] * c.p.mass[j] / (c.p.mass[i] + c.p.mass[j]),
                                false};
        const ContactKinematics kin{c.p.velocity(i), c.p.omega(i), c.p.velocity(j), c.p.omega(j)};
        ref = law.compute(g, kin, h, dt, lc);
        kind = gap < 0 ? 2.0 : 1.0;
      }
      ++count[static_cast<std::size_t>(kind)];
      count[3] += kind == 2.0 && !h.tangential_stick;
      EXPECT_EQ(o.kind[b], kind);
      if (!dense) {
        EXPECT_EQ(live[static_cast<std::size_t>(b)], kind == 2.0);
      }
      if (kind > 0) {
        const double f[3] = {o.fx[b], o.fy[b], o.fz[b]};
        const double ti[3] = {o.tix[b], o.tiy[b], o.tiz[b]};
        const double tj[3] = {o.tjx[b], o.tjy[b], o.tjz[b]};
        EXPECT_TRUE(same(f[0], ref.force_i.x) && same(f[1], ref.force_i.y) &&
                    same(f[2], ref.force_i.z));
        EXPECT_TRUE(same(ti[0], ref.torque_i.x) && same(ti[1], ref.torque_i.y) &&
                    same(ti[2], ref.torque_i.z));
        EXPECT_TRUE(same(tj[0], ref.torque_j.x) && same(tj[1], ref.torque_j.y) &&
                    same(tj[2], ref.torque_j.z));
      }
      const ContactHistory got = hh.get(static_cast<std::size_t>(b));
      EXPECT_TRUE(same(got.tangential_spring.x, h.tangential_spring.x) &&
                  same(got.tangential_spring.y, h.tangential_spring.y) &&
                  same(got.tangential_spring.z, h.tangential_spring.z));
      EXPECT_TRUE(same(got.rolling_spring.x, h.rolling_spring.x) &&
                  same(got.rolling_spring.y, h.rolling_spring.y) &&
                  same(got.rolling_spring.z, h.rolling_spring.z));
      EXPECT_EQ(got.tangential_stick, h.tangential_stick);
      EXPECT_EQ(got.rolling_stick, h.rolling_stick);
    }
  }
  return count;
}

}  // namespace

TEST(PairBatch, ContactsAreBitIdenticalToTheScalarKernel) {
  const auto fast = check(cohesive_law(), make_case(1, -0.3, -1e-6, 0.05));
  EXPECT_EQ(fast[2], batch::kBlock);
  EXPECT_GT(fast[3], 0);  // the Coulomb cap's slip branch is exercised
  const auto slow = check(cohesive_law(), make_case(2, -0.3, -1e-6, 1e-4));  // mostly sticking
  EXPECT_LT(slow[3], fast[3]);
}

TEST(PairBatch, MixedKindsAcrossThePeriodicBoundary) {
  // Gaps from −0.3 R to +0.3 R: contacts, attraction within the 2.5 µm cut-off (0.185 R), far.
  const auto n = check(cohesive_law(), make_case(3, -0.3, 0.3, 0.05));
  EXPECT_GT(n[0], 5);
  EXPECT_GT(n[1], 5);
  EXPECT_GT(n[2], 5);
}

TEST(PairBatch, LawsWithoutCutoffWithRegularisedDampingUnshiftedAndSlotsOff) {
  ContactLaw a = cohesive_law();
  a.normal.tension_cutoff = false;
  a.normal.damping_reg_factor = 0.2;
  check(a, make_case(4, -0.3, 0.3, 0.05));
  ContactLaw b = cohesive_law();
  b.tangential.friction = 0.0;
  b.rolling = std::monostate{};
  check(b, make_case(5, -0.3, 0.3, 0.05));
  ContactLaw c;  // no adhesion: range 0
  check(c, make_case(6, -0.3, 0.3, 0.05));
  ContactLaw d = cohesive_law();
  d.rolling = std::monostate{};
  std::get<AdhesionVdWDMT>(d.adhesion).shifted = false;
  // Unshifted: gaps below g0 (0.33 nm) sit on the plateau F_po.
  const auto n = check(d, make_case(7, -1e-5, 0.2, 0.05));
  EXPECT_GT(n[1], 5);
  // Adhesion with γ = 0 acts at no gap: no range, so the lanes take it (they used to give way to
  // the scalar kernel for a range without force).
  ContactLaw e = cohesive_law();
  std::get<AdhesionVdWDMT>(e.adhesion).surface_energy_j_m2 = 0.0;
  EXPECT_EQ(e.interaction_range_m(), 0.0);
  EXPECT_TRUE(batch::supports(e.constants()));
  check(e, make_case(8, -0.3, 0.3, 0.05));
}

namespace {

/// 300 spheres on a lattice of spacing a, nx along x and ny across the period per layer, radii
/// 0.8–1.1 R, random velocities up to ±speed per component (seeded).
Particles lattice(int nx, int ny, double a, unsigned seed, double speed) {
  Particles p;
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-speed, speed);
  for (int i = 0; i < 300; ++i)
    p.add({(i % nx) * a, ((i / nx) % ny + 0.5) * a, (i / (nx * ny) + 0.5) * a},
          kR * (0.8 + 0.001 * i), kRho, {u(rng), u(rng), u(rng)});
  return p;
}

}  // namespace

TEST(PairBatch, ScalarAndVectorisedSimulationsAreBitIdentical) {
  // A cohesive pour of 300 spheres, its pairs in SIMD lanes or by the scalar kernel.
  auto run = [](bool vectorised) {
    const double a = 2.4 * kR;
    Domain dom;
    dom.period_y_m = 6 * a;
    SimulationSettings set;
    set.vectorised_pairs = vectorised;
    set.force_chunk_particles = 64;
    Simulation sim(lattice(10, 6, a, 13, 0.05), cohesive_law(), dom, set);
    sim.add_wall({{0, 0, 0}, {0, 0, 1}, {}, "substrate"});
    sim.run(3000);
    return std::make_pair(sim.particles(), sim.pairs());
  };
  // Vectorised: the lanes, and the neighbour build's candidate test in AVX-512 or AVX2 lanes where
  // the processor has them; scalar: both scalar.
  const auto [a, la] = run(true);
  const auto [b, lb] = run(false);
  EXPECT_EQ(a.x, b.x);
  EXPECT_EQ(a.z, b.z);
  EXPECT_EQ(a.wy, b.wy);
  EXPECT_EQ(a.fz, b.fz);
  ASSERT_EQ(la.size(), lb.size());
  ASSERT_GT(la.size(), 300U);
  for (std::size_t k = 0; k < la.size(); ++k) {
    ASSERT_EQ(la[k].i, lb[k].i) << k;
    ASSERT_EQ(la[k].j, lb[k].j) << k;
  }
}

TEST(PairBatch, WallLanesMatchTheScalarKernelWithRollerAndBlade) {
  // A cohesive bed of 300 spheres on the substrate, swept by a counter-rotating 125-facet roller
  // (its facet edges and several contacts per sphere included) or by a rounded blade: the wall
  // contacts in lanes and by the scalar kernel give the same trajectories and spreader forces.
  for (const bool blade : {false, true}) {
    auto run = [blade](bool vectorised) {
      const double a = 2.1 * kR;
      Domain dom;
      dom.period_y_m = 4 * a;
      SimulationSettings set;
      set.vectorised_pairs = vectorised;
      Simulation sim(lattice(15, 4, a, 29, 0.02), cohesive_law(), dom, set);
      sim.add_wall({{0, 0, 0}, {0, 0, 1}, {}, "substrate"});
      if (blade) {
        Blade b;
        b.x_min_m = -0.25e-3, b.x_max_m = -0.05e-3, b.z_min_m = 1.5 * kR, b.edge_radius_m = 20e-6;
        b.traverse_m_s = 0.3;
        sim.set_blade(b);
      } else {
        Roller ro;
        ro.radius_m = 1e-3;
        ro.centre_z_m = 1e-3 + 1.5 * kR;
        ro.centre_x0_m = -1.05e-3;
        ro.traverse_m_s = 0.3;
        ro.omega_rad_s = -300.0;
        sim.set_roller(ro);
      }
      sim.run(2500);
      return std::make_pair(sim.particles(), blade ? Vec3{} : sim.roller_force());
    };
    const auto [pa, fa] = run(true);
    const auto [pb, fb] = run(false);
    EXPECT_EQ(pa.x, pb.x) << (blade ? "blade" : "roller");
    EXPECT_EQ(pa.z, pb.z);
    EXPECT_EQ(pa.wy, pb.wy);
    EXPECT_EQ(pa.fx, pb.fx);
    EXPECT_EQ(fa.x, fb.x);
    EXPECT_EQ(fa.z, fb.z);
    // The spreader met the bed.
    const auto moved = std::count_if(pa.vx.begin(), pa.vx.end(), [](double v) { return v > 1e-3; });
    EXPECT_GT(moved, 10) << (blade ? "blade" : "roller");
    if (!blade) {
      EXPECT_NE(fa.x, 0.0);
    }
  }
}

TEST(PairBatch, KickAndDriftMatchThePlainLoopOnEveryInstructionSet) {
  // 203 particles (not a multiple of 8: the remainder path too), random state and forces, some
  // displaced across the periodic boundary since the build.
  const std::size_t n = 203;
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-1.0, 1.0), pos(0.2, 1.3);
  std::vector<std::vector<double>> v(22, std::vector<double>(n));
  for (auto& a : v)
    for (auto& e : a)
      e = u(rng);
  for (std::size_t i = 0; i < n; ++i) {
    v[15][i] = pos(rng), v[16][i] = pos(rng), v[17][i] = pos(rng);           // m, I, r > 0
    v[18][i] = v[0][i] + 1e-3 * u(rng), v[20][i] = v[2][i] + 1e-3 * u(rng);  // x0, z0
    v[19][i] = v[1][i] + (i % 7 == 0 ? 0.97 : 1e-3 * u(rng));  // y0, some an image away
    v[21][i] = 1e-3 * pos(rng);                                // half skins
  }
  const double h = 0.4e-6, dt = 0.8e-6, ly = 1.0;
  // The plain loop: two half kicks with the same forces, then the drift and the skin excess.
  auto ref = v;
  double ref_e = -1e300;
  for (std::size_t i = 0; i < n; ++i) {
    for (int k = 0; k < 2; ++k) {
      ref[3][i] += h * ref[9][i] * (1.0 / ref[15][i]),
          ref[4][i] += h * ref[10][i] * (1.0 / ref[15][i]);
      ref[5][i] += h * ref[11][i] * (1.0 / ref[15][i]),
          ref[6][i] += h * ref[12][i] * (1.0 / ref[16][i]);
      ref[7][i] += h * ref[13][i] * (1.0 / ref[16][i]),
          ref[8][i] += h * ref[14][i] * (1.0 / ref[16][i]);
    }
    ref[0][i] += dt * ref[3][i], ref[1][i] += dt * ref[4][i], ref[2][i] += dt * ref[5][i];
    double dy = ref[1][i] - ref[19][i];
    if (std::abs(dy) > 0.5 * ly) dy -= ly * std::nearbyint(dy / ly);
    const double dx = ref[0][i] - ref[18][i], dz = ref[2][i] - ref[20][i];
    ref_e = std::max(ref_e, std::sqrt(dx * dx + dy * dy + dz * dz) - ref[21][i]);
  }
  for (const auto isa : kIsas) {
    if (!batch::available(isa)) continue;
    SCOPED_TRACE(batch::name(isa));
    auto w = v;
    std::vector<double> rec;
    double* pos4 = batch::aligned_records(rec, n);
    const batch::KickArrays a{
        w[0].data(),  w[1].data(),  w[2].data(),  w[3].data(),  w[4].data(),
        w[5].data(),  w[6].data(),  w[7].data(),  w[8].data(),  w[9].data(),
        w[10].data(), w[11].data(), w[12].data(), w[13].data(), w[14].data(),
        w[15].data(), w[16].data(), w[17].data(), w[18].data(), w[19].data(),
        w[20].data(), w[21].data(), ly,           pos4,         pos4 + batch::mot8_offset(n)};
    double e = -1e300;
    batch::kick(a, 0, 100, h, dt, 2, true, true, e, isa);  // two blocks, as the engine's
    batch::kick(a, 100, n, h, dt, 2, true, true, e, isa);
    for (int k = 0; k < 9; ++k)
      EXPECT_EQ(w[static_cast<std::size_t>(k)], ref[static_cast<std::size_t>(k)]) << k;
    EXPECT_EQ(e, ref_e);
    for (std::size_t i = 0; i < n; ++i) {  // the records hold the new state
      const double* p = pos4 + 4 * i;
      const double* m = pos4 + batch::mot8_offset(n) + 8 * i;
      ASSERT_TRUE(p[0] == w[0][i] && p[1] == w[1][i] && p[2] == w[2][i] && p[3] == w[17][i]) << i;
      ASSERT_TRUE(m[0] == w[3][i] && m[1] == w[4][i] && m[2] == w[5][i] && m[3] == w[6][i] &&
                  m[4] == w[7][i] && m[5] == w[8][i] && m[6] == w[15][i] && m[7] == 0.0)
          << i;
    }
  }
}

// The walls phase's scan against the plain per-particle test: a particle is a candidate when a
// history bit is set, a plane's gap is not ≥ range (NaN included) or it is within the roller's
// reach; the guard names the first particle that is no candidate and has a non-finite sum.
TEST(PairBatch, WallCandidatesMatchThePlainTestOnEveryInstructionSet) {
  constexpr std::size_t n = 1100, lo = 300, hi = 800;  // one block of 500
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<double> x(n), y(n), z(n), r(n), fx(n), fy(n), fz(n);
  std::vector<std::uint32_t> touch(n);
  for (std::size_t i = 0; i < n; ++i) {
    x[i] = 4e-3 * u(rng), y[i] = 1e-3 * u(rng), z[i] = 1e-3 * u(rng), r[i] = 20e-6 * (0.5 + u(rng));
    fx[i] = 1e-9 * u(rng), fy[i] = 1e-9 * u(rng), fz[i] = -1e-8 * u(rng);
    touch[i] = i % 37 == 0 ? 1u : 0u;
  }
  z[lo + 3] = std::numeric_limits<double>::quiet_NaN();    // a NaN gap: near, guarded later
  fy[lo + 200] = std::numeric_limits<double>::infinity();  // not near: the guard's
  fx[lo + 400] = std::numeric_limits<double>::quiet_NaN();
  z[lo + 200] = z[lo + 400] = 0.5e-3, x[lo + 200] = x[lo + 400] = 2e-3;
  z[lo + 150] = 0.5e-3, x[lo + 150] = 2e-3;  // no candidate: its NaN spin below is the guard's
  const std::array<double, 12> plane{0, 0, 0, 0, 0, 1, 0.1e-3, 0, 0, 1, 0, 0};  // z = 0, x = 0.1 mm
  const double range = 2.5e-6, rcx = 3e-3, rcz = 0.6e-3, reach = 0.3e-3;
  std::vector<std::uint32_t> want;
  for (std::size_t i = lo; i < hi; ++i) {
    bool near = touch[i] != 0;
    for (int w = 0; w < 2; ++w) {
      const double* pl = &plane[6 * static_cast<std::size_t>(w)];
      const double gap =
          ((x[i] - pl[0]) * pl[3] + (y[i] - pl[1]) * pl[4] + (z[i] - pl[2]) * pl[5]) - r[i];
      near = near || !(gap >= range);
    }
    const double dx = x[i] - rcx, dz = z[i] - rcz;
    near = near || dx * dx + dz * dz <= reach * reach;
    if (near) want.push_back(static_cast<std::uint32_t>(i));
  }
  ASSERT_GT(want.size(), 20u);
  ASSERT_LT(want.size(), 400u);
  const std::vector<double> wx(n, 30.0), wy(n, -20.0), wz(n, 10.0);  // finite spins
  const batch::WallScan s{x.data(),     y.data(),     z.data(),  r.data(),     fx.data(),
                          fy.data(),    fz.data(),    wx.data(), wy.data(),    wz.data(),
                          touch.data(), plane.data(), 2,         range,        true,
                          false,        rcx,          rcz,       reach * reach};
  for (const auto isa : kIsas) {
    if (!batch::available(isa)) continue;
    SCOPED_TRACE(batch::name(isa));
    std::array<std::uint32_t, 512> cand{};
    std::ptrdiff_t bad = 1 << 30;
    const int nc = batch::wall_candidates(s, lo, hi, cand.data(), bad, isa);
    EXPECT_EQ(std::vector<std::uint32_t>(cand.begin(), cand.begin() + nc), want);
    EXPECT_EQ(bad, static_cast<std::ptrdiff_t>(lo + 200));
    // With a blade every particle is a candidate, and none is left to the guard.
    batch::WallScan sb = s;
    sb.blade = true;
    bad = 1 << 30;
    EXPECT_EQ(batch::wall_candidates(sb, lo, hi, cand.data(), bad, isa), static_cast<int>(hi - lo));
    EXPECT_EQ(cand[hi - lo - 1], hi - 1);
    EXPECT_EQ(bad, 1 << 30);
    // A NaN spin of an earlier particle that is no candidate is named instead (its forces and
    // position are finite).
    std::vector<double> wy_nan = wy;
    wy_nan[lo + 150] = std::numeric_limits<double>::quiet_NaN();
    batch::WallScan sw = s;
    sw.wy = wy_nan.data();
    bad = 1 << 30;
    EXPECT_EQ(batch::wall_candidates(sw, lo, hi, cand.data(), bad, isa), nc);
    EXPECT_EQ(bad, static_cast<std::ptrdiff_t>(lo + 150));
  }
}

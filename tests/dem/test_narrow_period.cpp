// Narrow periodic widths (a period of 1.2 interaction diameters): a pair meets through every
// image within reach, a particle never meets itself. Checked against brute force over all images
// (Hooke's law at rest, in closed form), against the same system replicated across a period
// three times as wide (the wide path, one image per pair), and through a checkpoint.
#include <gtest/gtest.h>

#include <cmath>
#include <cstddef>
#include <filesystem>
#include <random>
#include <set>
#include <tuple>
#include <vector>

#include "dem_test_util.hpp"
#include "layerscope/dem/simulation.hpp"

namespace layerscope::dem {
namespace {

using namespace test;

constexpr double kRmin = 10e-6, kRmax = 20e-6;
constexpr double kPeriod = 1.2 * 2 * kRmax;  // 48 µm: 1.2 × the largest diameter (no adhesion)

/// Spheres of radius 10–20 µm packed at random in a 6 × 1.2 × 6 diameter box (overlaps up to 2 %
/// of the radius sum, through any image), with unwrapped y (shifted by −2…2 periods each).
Particles narrow_packing(unsigned seed, double speed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::uniform_int_distribution<int> shift(-2, 2);
  Particles p;
  const double box = 6 * 2 * kRmax;
  for (int tries = 0; tries < 20000 && p.size() < 70; ++tries) {
    const double r = kRmin + (kRmax - kRmin) * u(rng);
    const Vec3 c{box * u(rng), kPeriod * u(rng), r + (box - r) * u(rng)};
    bool ok = true;
    for (std::size_t j = 0; j < p.size() && ok; ++j) {
      for (int m = -3; m <= 3; ++m) {
        const double dx = p.x[j] - c.x, dz = p.z[j] - c.z;
        const double dy = p.y[j] - c.y + m * kPeriod - kPeriod * std::round(p.y[j] / kPeriod);
        if (std::sqrt(dx * dx + dy * dy + dz * dz) < 0.98 * (r + p.radius[j])) ok = false;
      }
    }
    if (!ok) continue;
    const Vec3 v{speed * (u(rng) - 0.5), speed * (u(rng) - 0.5), speed * (u(rng) - 0.5)};
    p.add({c.x, c.y + shift(rng) * kPeriod, c.z}, r, kRho, v);
  }
  return p;
}

ContactLaw cohesionless_law() {
  ContactLaw law = seed_law();
  law.adhesion = std::monostate{};
  return law;
}

TEST(NarrowPeriod, FirstForcesEqualHookeSummedOverEveryImage) {
  const Particles p = narrow_packing(5, 0.0);
  ASSERT_GE(p.size(), 50U);
  const ContactLaw law = cohesionless_law();
  Simulation sim(p, law, Domain{kPeriod, {0, 0, -9.81}});
  ASSERT_TRUE(sim.narrow_period());
  sim.compute_forces();
  // At rest with fresh histories only the elastic normal force acts: F_i = m_i g − Σ k δ n̂_ij
  // over every j ≠ i and image m with δ = R_i + R_j − |x_j + m L ŷ − x_i| > 0.
  const double k = law.normal.stiffness_n_m;
  std::set<std::tuple<std::size_t, std::size_t, int>> contacts;
  std::size_t multi = 0;  // pairs touching through two images
  double fmax = 0.0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    Vec3 f{0, 0, -9.81 * p.mass[i]};
    for (std::size_t j = 0; j < p.size(); ++j) {
      if (j == i) continue;
      int touching = 0;
      for (int m = -8; m <= 8; ++m) {
        const Vec3 d{p.x[j] - p.x[i], p.y[j] - p.y[i] + m * kPeriod, p.z[j] - p.z[i]};
        const double dist = norm(d), overlap = p.radius[i] + p.radius[j] - dist;
        if (overlap <= 0) continue;
        f = f - (k * overlap / dist) * d;
        ++touching;
        if (i < j) contacts.insert({i, j, m});
      }
      multi += i < j && touching > 1;
    }
    const Vec3 got{sim.particles().fx[i], sim.particles().fy[i], sim.particles().fz[i]};
    fmax = std::max(fmax, norm(f));
    EXPECT_LT(norm(got - f), 1e-12 * std::max(norm(f), 1e-9)) << "particle " << i;
    EXPECT_LT(norm({sim.particles().tx[i], sim.particles().ty[i], sim.particles().tz[i]}), 1e-25);
  }
  EXPECT_GT(multi, 0U) << "the packing must hold pairs touching through two images";
  // Every contact is listed with its image (the partners' indices are as given: no re-sort yet).
  std::set<std::tuple<std::size_t, std::size_t, int>> listed;
  for (const auto& pc : sim.pairs()) {
    EXPECT_LT(pc.i, pc.j);  // never a particle with itself
    listed.insert({pc.i, pc.j, pc.image});
  }
  for (const auto& c : contacts)
    EXPECT_TRUE(listed.count(c)) << std::get<0>(c) << "–" << std::get<1>(c) << " image "
                                 << std::get<2>(c);
  EXPECT_GT(fmax, 1e-7);
}

TEST(NarrowPeriod, MotionEqualsTheSystemReplicatedOverThreePeriods) {
  // The narrow system (with friction, rolling resistance, gravity and a floor) against three
  // copies of it side by side in a period of 3 L, where every pair meets through one image: the
  // wide path. The two sum forces in other orders, so they agree to rounding, not bit for bit:
  const Particles p = narrow_packing(11, 0.05);
  const std::size_t n = p.size();
  const ContactLaw law = seed_law();  // with adhesion: the range joins the cut-off
  SimulationSettings set;
  set.skin_max_factor = 1;  // 3 L then exceeds three cut-offs with skins: the wide path
  set.resort_every_builds = 3, set.resort_min_particles = 0;  // renumbering with images
  Simulation narrow(p, law, Domain{kPeriod, {0, 0, -9.81}}, set);
  Particles three;
  for (int c = 0; c < 3; ++c)
    for (std::size_t i = 0; i < n; ++i)
      three.add({p.x[i], p.y[i] + c * kPeriod, p.z[i]}, p.radius[i], kRho,
                {p.vx[i], p.vy[i], p.vz[i]});
  Simulation wide(three, law, Domain{3 * kPeriod, {0, 0, -9.81}}, set);
  ASSERT_TRUE(narrow.narrow_period());
  ASSERT_FALSE(wide.narrow_period());
  for (auto* s : {&narrow, &wide})
    s->add_wall({{0, 0, 0}, {0, 0, 1}, {}, "floor"});
  // Rounding differences (1e-19 m after 50 steps) grow about 2× per 100 steps in this dense,
  // frictional packing: 1e-15 m after 1 000 steps, 1e-8 m after 3 000.
  narrow.run(1000);
  wide.run(1000);
  EXPECT_GT(narrow.neighbour_builds(), 3U);
  // By id (re-sorting renumbers): copy c of particle id holds id + c·n.
  const auto by_id = [](const Particles& q) {
    std::vector<std::size_t> at(q.size());
    for (std::size_t i = 0; i < q.size(); ++i)
      at[static_cast<std::size_t>(q.id[i])] = i;
    return at;
  };
  const auto an = by_id(narrow.particles()), aw = by_id(wide.particles());
  double worst = 0.0, moved = 0.0;
  for (std::size_t id = 0; id < n; ++id) {
    const std::size_t a = an[id];
    const Particles& q = narrow.particles();
    moved = std::max(moved, std::abs(q.z[a] - p.z[id]));
    for (int c = 0; c < 3; ++c) {
      const std::size_t b = aw[id + static_cast<std::size_t>(c) * n];
      const Particles& w = wide.particles();
      worst = std::max({worst, std::abs(q.x[a] - w.x[b]),
                        std::abs(q.y[a] + c * kPeriod - w.y[b]), std::abs(q.z[a] - w.z[b])});
    }
  }
  EXPECT_LT(worst, 1e-13);  // m
  EXPECT_GT(moved, 1e-7);   // the particles did move (settled under gravity)
}

TEST(NarrowPeriod, CheckpointKeepsTheImagesAndResumesBitIdentically) {
  const Particles p = narrow_packing(17, 0.05);
  const ContactLaw law = seed_law();
  const Domain dom{kPeriod, {0, 0, -9.81}};
  const std::vector<PlaneWall> walls{{{0, 0, 0}, {0, 0, 1}, {}, "floor"}};
  Simulation a(p, law, dom);
  a.add_wall(walls[0]);
  a.run(500);
  const auto file = std::filesystem::temp_directory_path() / "layerscope_narrow_ckpt.h5";
  std::filesystem::remove(file);
  a.save_checkpoint(file.string(), "# narrow", false);
  Simulation b = Simulation::load_checkpoint(file.string(), law, dom, {}, walls, std::nullopt);
  std::filesystem::remove(file);
  a.run(700), b.run(700);
  for (std::size_t i = 0; i < p.size(); ++i) {
    EXPECT_EQ(a.particles().x[i], b.particles().x[i]);
    EXPECT_EQ(a.particles().y[i], b.particles().y[i]);
    EXPECT_EQ(a.particles().wz[i], b.particles().wz[i]);
  }
}

TEST(NarrowPeriod, APeriodBelowTheInteractionDiameterIsRefusedNamingBoth) {
  Particles p;
  p.add({0, 0, 1e-4}, kRmax, kRho);
  try {
    Simulation sim(p, cohesionless_law(), Domain{1.9 * kRmax, {0, 0, -9.81}});
    FAIL() << "accepted a period below the interaction diameter";
  } catch (const std::exception& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("domain.period_y_m = 3.8e-05 m"), std::string::npos) << what;
    EXPECT_NE(what.find("4e-05 m"), std::string::npos) << what;
  }
  EXPECT_NO_THROW(Simulation(p, cohesionless_law(), Domain{2.0 * kRmax, {0, 0, -9.81}}));
}

}  // namespace
}  // namespace layerscope::dem

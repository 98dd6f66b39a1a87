// Seed-case DEM benchmark (issue "Embedded DEM engine"): 42 000 spheres of the Table S1 size
// distribution (clamped log-normal), Ti-6Al-4V, k_N 0.34 N/m, e 0.4, μ 0.4, μ_R 0.07,
// γ 0.1 mJ/m² (vdW-DMT, A 4e-19 J, cut-off 2.5 µm), dt 0.8 µs; a heap settled in a 3 × 1 mm box
// (periodic y) on a substrate, then the 125-facet, 10 mm roller (gap 100 µm) moving through it at
// 50 mm/s and 500 rpm counter-rotation. Reports particle-steps/s per core on 1 and 2 threads with
// the time split into pairs, walls (gather + substrate + roller), neighbour builds, integration.
// The settled heap is cached as a checkpoint in $BENCH_DIR (default /tmp/layerscope-dem-bench).
// Usage: bench_dem_seed [settle_steps=40000] [run_steps=2000] [export.data]
// Environment: SKIN_UM (default 3, the fastest of 2, 3, 4 and 6 here), THREADS (1 or 2: one leg
// only), NO_ADHESION=1, ROLLER_X0_MM (default: touching the heap's upper front edge; -3.7 puts it
// clear of the heap, as in bench/peers/lammps_seed.in).
#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>

#include "layerscope/dem/simulation.hpp"
#include "layerscope/dem/size_distribution.hpp"

using namespace layerscope::dem;

namespace {

ContactLaw seed_law() {
  ContactLaw law;
  // NO_ADHESION=1 drops the adhesion slot (for the comparison with the LAMMPS deck).
  if (!std::getenv("NO_ADHESION")) law.adhesion = AdhesionVdWDMT{0.1e-3, 4e-19, 2.5e-6, true};
  return law;
}

Domain seed_domain() {
  Domain d;
  d.period_y_m = 1e-3;
  return d;
}

std::vector<PlaneWall> box_walls() {
  return {{{0, 0, 0}, {0, 0, 1}, {}, "substrate"},
          {{0.5e-3, 0, 0}, {1, 0, 0}, {}, "x_lo"},
          {{3.5e-3, 0, 0}, {-1, 0, 0}, {}, "x_hi"}};
}

Simulation settle(const std::string& cache, long steps) {
  SimulationSettings set;
  set.dt_s = 0.8e-6;
  if (std::filesystem::exists(cache)) {
    std::printf("using the settled heap in %s\n", cache.c_str());
    return Simulation::load_checkpoint(cache, seed_law(), seed_domain(), set, box_walls(),
                                       std::nullopt);
  }
  const auto r = LogNormalRadius{}.sample(42000, 1);
  Particles p;
  const double a = 2.02 * 22e-6;
  const int nx = static_cast<int>(3e-3 / a), ny = static_cast<int>(1e-3 / a);
  int k = 0;
  for (int l = 0; k < 42000; ++l) {
    const double off = (l % 2) * 0.5 * a;
    for (int j = 0; j < ny && k < 42000; ++j) {
      for (int i = 0; i < nx - (l % 2) && k < 42000; ++i, ++k) {
        p.add({0.5e-3 + (i + 0.5) * a + off, (j + 0.5) * a + off, (l + 0.5) * a},
              r[static_cast<std::size_t>(k)], 4430.0);
      }
    }
  }
  Simulation sim(std::move(p), seed_law(), seed_domain(), set);
  for (const auto& w : box_walls())
    sim.add_wall(w);
  const auto t0 = std::chrono::steady_clock::now();
  for (long s = 0; s < steps; ++s) {
    sim.step();
    if (s % 5000 == 0) {
      std::printf("  settling step %ld, kinetic energy %.3g J\n", s, sim.kinetic_energy());
      std::fflush(stdout);
    }
  }
  std::printf("settled %ld steps in %.1f s\n", steps,
              std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  sim.save_checkpoint(cache, "bench_dem_seed settle", true);
  return sim;
}

}  // namespace

int main(int argc, char** argv) {
  const long settle_steps = argc > 1 ? std::atol(argv[1]) : 40000;
  const long run_steps = argc > 2 ? std::atol(argv[2]) : 2000;
  const double skin = std::getenv("SKIN_UM") ? std::atof(std::getenv("SKIN_UM")) * 1e-6 : 3e-6;
  const char* env = std::getenv("BENCH_DIR");
  const std::string dir = env ? env : "/tmp/layerscope-dem-bench";
  std::filesystem::create_directories(dir);
  Simulation heap = settle(dir + "/heap.h5", settle_steps);
  double top = 0;
  for (double z : heap.particles().z)
    top = std::max(top, z);
  std::printf("heap: %zu particles, top %.0f um\n", heap.particles().size(), top * 1e6);
  if (argc > 3) {  // LAMMPS/LIGGGHTS data file of the same particles (atom_style sphere)
    std::ofstream out(argv[3]);
    const auto& p = heap.particles();
    out << "layerscope settled heap (SI units)\n\n" << p.size() << " atoms\n1 atom types\n\n";
    out << "0 4e-3 xlo xhi\n0 1e-3 ylo yhi\n0 2e-3 zlo zhi\n\nAtoms # sphere\n\n";
    out.precision(12);
    for (std::size_t i = 0; i < p.size(); ++i) {
      out << i + 1 << " 1 " << 2 * p.radius[i] << " 4430 " << p.x[i] << " " << p.y[i] << " "
          << p.z[i] << "\n";
    }
  }
  // THREADS=1 or THREADS=2 runs one of the two legs only.
  const int only = std::getenv("THREADS") ? std::atoi(std::getenv("THREADS")) : 0;
  for (int threads : {1, 2}) {
    if (only > 0 && threads != only) continue;
    omp_set_num_threads(threads);
    SimulationSettings set;
    set.dt_s = 0.8e-6;
    // The counter-rotating roller flings particles at ~0.26 m/s; a wider skin than the settling
    // default keeps neighbour rebuilds from dominating.
    set.skin_m = skin;
    if (const char* f = std::getenv("SKIN_MAX_FACTOR")) set.skin_max_factor = std::atof(f);
    if (const char* f = std::getenv("SKIN_LOOKAHEAD")) set.skin_lookahead_steps = std::atof(f);
    Simulation sim(heap.particles(), seed_law(), seed_domain(), set);
    // The settling box stays (without its walls the 0.9 mm pile would collapse and measure a
    // falling bed); the roller, a prescribed wall, passes through the x_lo plane into the heap.
    for (const auto& w : box_walls())
      sim.add_wall(w);
    Roller ro;  // 10 mm, 125 facets
    ro.centre_z_m = 100e-6 + 5e-3;
    // Touching the heap's upper front edge (x = 0.5 mm at the top): it moves into the heap.
    const double h = top - ro.centre_z_m;
    ro.centre_x0_m = 0.5e-3 - std::sqrt(ro.radius_m * ro.radius_m - h * h);
    if (const char* x0 = std::getenv("ROLLER_X0_MM")) ro.centre_x0_m = std::atof(x0) * 1e-3;
    ro.traverse_m_s = 0.05;
    ro.omega_rad_s = -500.0 * 2 * 3.141592653589793 / 60.0;
    sim.set_roller(ro);
    sim.run(50);  // warm-up: first neighbour build, first contacts
    {
      const auto& q = sim.particles();
      double vmax = 0, v2 = 0;
      std::size_t imax = 0;
      for (std::size_t i = 0; i < q.size(); ++i) {
        const double s2 = q.vx[i] * q.vx[i] + q.vy[i] * q.vy[i] + q.vz[i] * q.vz[i];
        v2 += s2;
        if (s2 > vmax) vmax = s2, imax = i;
      }
      std::printf(
          "after warm-up: rms speed %.3g m/s, max %.3g m/s (particle at x %.3g mm, z %.3g mm)\n",
          std::sqrt(v2 / q.size()), std::sqrt(vmax), q.x[imax] * 1e3, q.z[imax] * 1e3);
    }
    const auto before = sim.phase_times();
    const auto t0 = std::chrono::steady_clock::now();
    // Also the fastest block of 50 steps: this machine's speed varies by tens of per cent from
    // minute to minute, and the best block is the steadier figure for comparing engine changes.
    double best = 1e300;
    for (long done = 0; done < run_steps;) {
      const long m = std::min(50L, run_steps - done);
      const auto b0 = std::chrono::steady_clock::now();
      sim.run(static_cast<std::size_t>(m));
      const double bs =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - b0).count();
      if (m == 50) best = std::min(best, bs);
      done += m;
    }
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (best < 1e300) {
      std::printf("fastest 50-step block: %.3g particle-steps/s\n",
                  50.0 * static_cast<double>(sim.particles().size()) / best / threads);
    }
    const auto& t = sim.phase_times();
    const double ps =
        static_cast<double>(run_steps) * static_cast<double>(sim.particles().size()) / s;
    std::size_t touching = 0, attracting = 0, crossing = 0;
    for (const auto& pc : sim.pairs()) {
      const double gap = norm(sim.separation(pc.i, pc.j)) - sim.particles().radius[pc.i] -
                         sim.particles().radius[pc.j];
      touching += gap < 0;
      crossing += pc.i / 1750 != pc.j / 1750;  // the automatic chunk for 42 000
      attracting += gap >= 0 && gap < sim.law().interaction_range_m();
    }
    // Bit pattern checksum of the final state: equal across thread counts and across engine
    // changes meant to keep the results bit-identical.
    std::uint64_t sum = 0;
    for (const auto* v : {&sim.particles().x, &sim.particles().z, &sim.particles().wy}) {
      for (double x : *v) {
        std::uint64_t u;
        std::memcpy(&u, &x, sizeof u);
        sum = sum * 1099511628211ULL + u;
      }
    }
    std::printf(
        "listed pairs %zu: %zu in contact, %zu within the adhesion cut-off, %zu across force "
        "chunks; state %016llx\n",
        sim.pair_count(), touching, attracting, crossing, static_cast<unsigned long long>(sum));
    std::printf("skin %.1f um, ", skin * 1e6);
    std::printf(
        "%d thread(s): %ld steps in %.2f s: %.3g particle-steps/s (%.3g per core); pairs %zu; "
        "time in pairs %.2f s, walls+gather %.2f s, neighbour builds %.2f s (%zu builds, %zu plan "
        "re-splits), "
        "integration+guard %.2f s; roller force (%.3g, %.3g) N\n",
        threads, run_steps, s, ps, ps / threads, sim.pair_count(), t.pairs - before.pairs,
        t.walls - before.walls, t.neighbours - before.neighbours, sim.neighbour_builds(),
        sim.plan_resplits(), t.integration - before.integration, sim.roller_force().x,
        sim.roller_force().z);
  }
}

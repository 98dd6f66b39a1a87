// DEM engine throughput (particle-steps per second) on the seed case's particles: 42 000 spheres
// from the Table S1 size distribution (clamped log-normal), Ti-6Al-4V density, k_N 0.34 N/m,
// e 0.4, μ 0.4, μ_R 0.07, γ 0.1 mJ/m², dt 0.8 µs, in a 12 × 1 mm periodic-y bed on a substrate,
// packed on a lattice and falling under gravity. No roller yet (the tessellated roller is not
// implemented), so this measures pairs + substrate + neighbour builds + integration.
#include <benchmark/benchmark.h>
#include <omp.h>

#include "layerscope/dem/simulation.hpp"
#include "layerscope/dem/size_distribution.hpp"

namespace {

using namespace layerscope::dem;

Simulation make_bed() {
  ContactLaw law;
  law.adhesion = AdhesionVdWDMT{};
  LogNormalRadius dist;
  const auto r = dist.sample(42000, 1);
  Particles p;
  const double a = 2.02 * dist.max_m;
  const int nx = static_cast<int>(12e-3 / a), ny = static_cast<int>(1e-3 / a);
  for (std::size_t k = 0; k < r.size(); ++k) {
    const int i = static_cast<int>(k) % nx, j = (static_cast<int>(k) / nx) % ny,
              l = static_cast<int>(k) / (nx * ny);
    p.add({(i + 0.5) * a, (j + 0.5) * a, (l + 0.5) * a}, r[k], 4430.0);
  }
  Domain dom;
  dom.period_y_m = ny * a;
  SimulationSettings set;
  set.dt_s = 0.8e-6;
  Simulation sim(std::move(p), law, dom, set);
  sim.add_wall({{0, 0, 0}, {0, 0, 1}, {}, "substrate"});
  sim.add_wall({{0, 0, 0}, {1, 0, 0}, {}, "x_lo"});
  sim.add_wall({{nx * a, 0, 0}, {-1, 0, 0}, {}, "x_hi"});
  sim.run(2000);  // let the lattice start to collapse into contacts
  return sim;
}

void BM_DemSeedBed(benchmark::State& state) {
  omp_set_num_threads(static_cast<int>(state.range(0)));
  Simulation sim = make_bed();
  for (auto _ : state)
    sim.step();
  state.counters["particle_steps_per_s"] = benchmark::Counter(
      static_cast<double>(state.iterations()) * static_cast<double>(sim.particles().size()),
      benchmark::Counter::kIsRate);
  state.counters["pairs"] = static_cast<double>(sim.pair_count());
}

}  // namespace

BENCHMARK(BM_DemSeedBed)
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MinTime(3.0);
BENCHMARK_MAIN();

// Summary + 2-D PSD + radial + two wedges on a detector full frame (1536 × 864 px at 15.5 µm).
// The same work as bench/psd_numpy.py. Threads: the second argument (1 = one core).
#include <benchmark/benchmark.h>
#include <omp.h>

#include "full_frame.hpp"
#include "layerscope/psd.hpp"
#include "layerscope/stats.hpp"

namespace {

using layerscope::bench::full_frame;

void run(benchmark::State& state, layerscope::FftPlanning planning) {
  omp_set_num_threads(static_cast<int>(state.range(0)));
  const auto m = full_frame();
  layerscope::PsdOptions o;
  o.planning = planning;
  (void)layerscope::psd_2d(m, o);  // plan once (cached for the process), as the CLI does per shape
  for (auto _ : state) {
    const auto s = layerscope::summarize(m);
    const auto psd = layerscope::psd_2d(m, o);
    const auto sp = layerscope::psd_spectra(psd, layerscope::log_bins(psd, 8), 15.0);
    benchmark::DoNotOptimize(s.skewness_g1);
    benchmark::DoNotOptimize(sp.transverse.total_variance_um2);
  }
  state.SetItemsProcessed(state.iterations() * m.depth_um.size());
  state.counters["pixels"] = static_cast<double>(m.depth_um.size());
}

void BM_MetricsFullFrame_Estimate(benchmark::State& s) {
  run(s, layerscope::FftPlanning::estimate);
}
void BM_MetricsFullFrame_Measure(benchmark::State& s) {
  run(s, layerscope::FftPlanning::measure);
}

void BM_SummaryOnly(benchmark::State& state) {
  omp_set_num_threads(static_cast<int>(state.range(0)));
  const auto m = full_frame();
  for (auto _ : state)
    benchmark::DoNotOptimize(layerscope::summarize(m).variance_um2);
}

void BM_PsdOnly(benchmark::State& state) {
  omp_set_num_threads(static_cast<int>(state.range(0)));
  const auto m = full_frame();
  (void)layerscope::psd_2d(m);
  for (auto _ : state)
    benchmark::DoNotOptimize(layerscope::psd_2d(m).variance_um2);
}

void BM_SpectraOnly(benchmark::State& state) {
  omp_set_num_threads(static_cast<int>(state.range(0)));
  const auto m = full_frame();
  const auto psd = layerscope::psd_2d(m);
  for (auto _ : state) {
    benchmark::DoNotOptimize(
        layerscope::psd_spectra(psd, layerscope::log_bins(psd, 8), 15.0).radial.total_variance_um2);
  }
}

}  // namespace

BENCHMARK(BM_MetricsFullFrame_Estimate)
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_MetricsFullFrame_Measure)
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_SummaryOnly)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_PsdOnly)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_SpectraOnly)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_MAIN();

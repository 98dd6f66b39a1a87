// Figure rendering and figure CSVs (Google Benchmark): a detector full frame (1536 × 864 px at
// 15.5 µm) as a map figure in each format, its CSV, and a 3-series line figure of 401 points (a
// CDF figure's size). One figure at a time, as the reports library draws them (PLplot keeps
// global state).
#include <benchmark/benchmark.h>

#include <cmath>
#include <filesystem>

#include "full_frame.hpp"
#include "layerscope/reports/figure.hpp"

namespace {

namespace fs = std::filesystem;

using layerscope::bench::full_frame;

fs::path scratch(const char* ext) {
  return fs::temp_directory_path() / (std::string("layerscope_bench_figure.") + ext);
}

void map_figure(benchmark::State& state, const char* ext) {
  const auto m = full_frame();
  layerscope::reports::MapFigureOptions o;
  o.title = "full frame";
  for (auto _ : state)
    layerscope::reports::render_map_figure(m, o, scratch(ext), true);
  state.counters["bytes"] = static_cast<double>(fs::file_size(scratch(ext)));
  fs::remove(scratch(ext));
  state.SetItemsProcessed(state.iterations() * m.depth_um.size());
}

void map_csv(benchmark::State& state) {
  const auto m = full_frame();
  std::size_t n = 0;
  for (auto _ : state) {
    const std::string s = layerscope::reports::map_figure_csv(m, {});
    n = s.size();
    benchmark::DoNotOptimize(s.data());
  }
  state.counters["bytes"] = static_cast<double>(n);
  state.SetItemsProcessed(state.iterations() * m.depth_um.size());
}

void line_figure(benchmark::State& state, const char* ext) {
  layerscope::reports::LineFigure f;
  f.title = "three CDFs";
  f.x_label = "t (µm)";
  f.y_label = "F(t)";
  for (int k = 0; k < 3; ++k) {
    layerscope::reports::Series s;
    s.label = "layer " + std::to_string(k);
    for (int i = 0; i < 401; ++i) {
      s.x.push_back(0.5 * i);
      s.y.push_back(1.0 - std::exp(-0.5 * i / (40.0 + k)));
    }
    if (k == 0) s.lower = s.y, s.upper = s.y;
    f.series.push_back(s);
  }
  for (auto _ : state)
    layerscope::reports::render_line_figure(f, scratch(ext), true);
  fs::remove(scratch(ext));
}

}  // namespace

BENCHMARK_CAPTURE(map_figure, png, "png")->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(map_figure, svg, "svg")->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(map_figure, pdf, "pdf")->Unit(benchmark::kMillisecond);
BENCHMARK(map_csv)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(line_figure, png, "png")->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(line_figure, svg, "svg")->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(line_figure, pdf, "pdf")->Unit(benchmark::kMillisecond);
BENCHMARK_MAIN();

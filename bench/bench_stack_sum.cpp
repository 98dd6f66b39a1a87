// Sum-only timing of detector stacks (the part `bench/xray_numpy.py` also does): reads and sums
// every frame of each file given, as `layerscope xray invert` does for a sample stack (no squares).
// Usage: bench_stack_sum FILE...   (prints seconds, MB/s, frames/s). The heap is set up as the
// CLI's (tune_heap_for_large_buffers).
#include <chrono>
#include <cstdio>
#include <filesystem>

#include "layerscope/heap.hpp"
#include "layerscope/xray/stack.hpp"

int main(int argc, char** argv) {
  layerscope::tune_heap_for_large_buffers();
  std::size_t frames = 0, bytes = 0;
  const auto t0 = std::chrono::steady_clock::now();
  for (int i = 1; i < argc; ++i) {
    layerscope::xray::AccumulateOptions o;
    o.variance_frames = 0;
    frames += layerscope::xray::accumulate_stack(argv[i], "bench", o).frames;
    bytes += std::filesystem::file_size(argv[i]);
  }
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("layerscope sum: %zu frames in %.3f s (%.0f MB/s, %.1f frames/s)\n", frames, s,
              static_cast<double>(bytes) / 1e6 / s, static_cast<double>(frames) / s);
}

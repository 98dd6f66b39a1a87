// The X-ray stack page reader (accumulate_stack on one multi-page TIFF).
#include "harness.hpp"
#include "layerscope/xray/stack.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto path = layerscope::fuzz::to_file(data, size, ".tif");
  return layerscope::fuzz::refuse_cleanly([&] {
    layerscope::xray::accumulate_stack(path, "fuzz", layerscope::xray::AccumulateOptions{});
  });
}

// The float TIFF map reader (load_maps on a .tif).
#include "harness.hpp"
#include "layerscope/store.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto path = layerscope::fuzz::to_file(data, size, ".tif");
  return layerscope::fuzz::refuse_cleanly([&] {
    layerscope::LoadOptions o;
    o.fallback_pixel_size_um = 15.5;
    layerscope::load_maps(path, o);
  });
}

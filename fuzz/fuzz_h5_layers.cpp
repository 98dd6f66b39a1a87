// HDF5 layer files (load_maps on an .h5: every layer), particle files (/particles) and a spread
// output's snapshot list (/snapshots).
#include "harness.hpp"
#include "layerscope/dem/dump.hpp"
#include "layerscope/store.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto path = layerscope::fuzz::to_file(data, size, ".h5");
  layerscope::fuzz::refuse_cleanly([&] { layerscope::load_maps(path); });
  layerscope::fuzz::refuse_cleanly([&] { layerscope::dem::list_snapshots(path); });
  return layerscope::fuzz::refuse_cleanly([&] { layerscope::dem::read_particle_h5(path); });
}

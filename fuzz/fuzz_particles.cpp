// The particle readers by content: LAMMPS dumps (text or gzip), CSV x,y,z,r, layerscope HDF5.
#include "harness.hpp"
#include "layerscope/dem/dump.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto path = layerscope::fuzz::to_file(data, size, ".particles");
  return layerscope::fuzz::refuse_cleanly(
      [&] { layerscope::dem::read_particles({path}, std::nullopt, std::string("si")); });
}

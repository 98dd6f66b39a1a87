// LAMMPS data files (atom_style sphere), as `dem spread --initial` reads them.
#include "harness.hpp"
#include "layerscope/dem/lammps_data.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto path = layerscope::fuzz::to_file(data, size, ".data");
  return layerscope::fuzz::refuse_cleanly(
      [&] { layerscope::dem::read_lammps_state(path, "si", 4430.0); });
}

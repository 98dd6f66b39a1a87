// DEM checkpoints (`dem spread --resume`): the driver state, the config text and the whole
// simulation state, loaded with the default law and domain and three walls (as the seed,
// fixtures/dem/settle.checkpoint.h5: 60 particles settling, 403 steps).
#include "harness.hpp"
#include "layerscope/dem/simulation.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using layerscope::dem::Simulation;
  const auto path = layerscope::fuzz::to_file(data, size, ".ckpt.h5");
  layerscope::fuzz::refuse_cleanly([&] { Simulation::read_checkpoint_extra(path); });
  layerscope::fuzz::refuse_cleanly([&] { Simulation::read_checkpoint_config(path); });
  return layerscope::fuzz::refuse_cleanly([&] {
    Simulation::load_checkpoint(path, layerscope::dem::ContactLaw{}, layerscope::dem::Domain{},
                                layerscope::dem::SimulationSettings{},
                                std::vector<layerscope::dem::PlaneWall>(3), std::nullopt);
  });
}

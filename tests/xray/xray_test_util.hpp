#pragma once
// Helpers shared by the X-ray tests: the fixtures' folder and the Ti-6Al-4V configuration.
#include <string>

#include "layerscope/xray/config.hpp"

namespace layerscope::xray::fixtures {

inline const std::string kFixtures = LAYERSCOPE_FIXTURES;

inline XrayConfig ti64() {
  return load_xray_config(kFixtures + "/xray/ti64.toml");
}

}  // namespace layerscope::xray::fixtures

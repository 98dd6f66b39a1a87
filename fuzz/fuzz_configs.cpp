// The TOML readers: the X-ray configuration, the spread configuration, the study manifest and
// the sweep manifest, each given the same text.
#include "harness.hpp"
#include "layerscope/dem/spread.hpp"
#include "layerscope/reports/study.hpp"
#include "layerscope/studies/sweep.hpp"
#include "layerscope/xray/config.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  using layerscope::fuzz::refuse_cleanly;
  refuse_cleanly([&] { layerscope::xray::parse_xray_config(text, "fuzz.toml"); });
  refuse_cleanly([&] { layerscope::dem::parse_spread_config(text, "fuzz.toml", std::nullopt); });
  const auto path = layerscope::fuzz::to_file(data, size, ".toml");
  refuse_cleanly([&] { layerscope::reports::load_study_manifest(path); });
  return refuse_cleanly([&] { layerscope::studies::load_sweep_manifest(path); });
}

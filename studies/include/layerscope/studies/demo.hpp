#pragma once
/// The demo study (`layerscope demo`): the whole pipeline on the shipped fixtures.
///  1. X-ray: dark/baseline/sample stacks (10/52/52 frames) synthesised from the fixture truth map
///     layer_1 with the Ti-6Al-4V configuration, inverted back to an effective-depth map with its
///     uncertainty, and compared with the truth (bias, RMS error).
///  2. DEM: the quick spreading preset (Ti-6Al-4V, 50 mm/s, 0 rpm) at a low and a high surface
///     energy (0.02 and 2.56 mJ/m²), sharing one settled heap, ray-cast to effective depth.
///  3. Metrics of the inverted and simulated layers beside the fixture layer set (summary,
///     layer-set CDF band, spectra, washboard predicted vs found), a study manifest of the layers
///     and its report (report/index.html).
#include <filesystem>
#include <functional>
#include <string>

#include "layerscope/dem/spread.hpp"

namespace layerscope::studies {

/// Runs one spreading simulation (dem::run_spread, or a caller's wrapper with progress).
using SpreadRunner =
    std::function<dem::SpreadResult(const dem::SpreadConfig&, const dem::SpreadOptions&)>;

struct DemoSettings {
  std::filesystem::path fixtures;                    ///< holds maps/ti64_set.h5 and xray/ti64.toml
  std::filesystem::path output = "layerscope-demo";  ///< the directory written
  bool force = false;                                ///< replace an existing output directory
  bool skip_dem = false;                             ///< leave out the two DEM runs
  std::string command_line;                          ///< stored in every output's provenance
  SpreadRunner run_spread;                           ///< empty: dem::run_spread without progress
};

/// Runs the demo and writes its directory atomically (built beside the target, then swapped in;
/// an existing directory is replaced only with `force`). Returns the text summary of the run:
/// the X-ray recovery, the DEM runs, the metrics table, the washboard lines and the files written.
std::string run_demo(const DemoSettings& settings);

}  // namespace layerscope::studies

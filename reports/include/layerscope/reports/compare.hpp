#pragma once
// The tables and figures of an experiment-vs-simulation comparison (layerscope/compare.hpp):
// compare.csv, best_match.json and the compare_* figures, written by `layerscope compare` and by
// the [compare] section of a study manifest (docs/compare.md).
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "layerscope/compare.hpp"
#include "layerscope/reports/figure.hpp"
#include "layerscope/reports/format.hpp"

namespace layerscope::reports {

namespace fs = std::filesystem;

/// Where the comparison's files go: `table` writes a CSV body after its own preamble, `text` a
/// file as is, `figure` the figure's CSV and every format of it.
struct ComparisonSink {
  std::function<void(const std::string& name, const std::string& csv_body)> table;
  std::function<void(const std::string& name, const std::string& text)> text;
  std::function<void(const std::string& stem, const LineFigure& figure)> figure;
};

/// Writes compare.csv (one row per simulated layer), best_match.json (per distance: the member,
/// the interpolated value, its interval and the edge flag; `settings` is stored in it) and the
/// figures compare_cdf[_noise_aware], compare_<distance> and compare_variance_mean.
/// `parameter_label` is the parameter's axis label with its unit.
void write_comparison(const CompareResult& result, const std::string& parameter_label,
                      const ordered_json& settings, const ComparisonSink& sink);

/// What `layerscope compare` is given.
struct CompareRun {
  std::vector<std::string> experiment, simulation;  ///< map references (file, file:layer, TIFF)
  std::string parameter;                            ///< empty: the one varying sweep parameter
  double pixel_size_um = 0;                         ///< of TIFF maps
  CompareOptions options;
  std::vector<Format> formats = {Format::png, Format::svg, Format::pdf};
};

/// Loads the maps, compares them and writes every file into `out` (built aside and moved into
/// place; refused if it exists unless `force`), with provenance.json. Nothing is written when
/// an input is refused.
CompareResult run_compare(const CompareRun& run, const fs::path& out, bool force,
                          const ordered_json& version, const std::string& command);

/// The simulated layers' parameter values by name (layer_parameter); InputError naming the first
/// layer without it. An empty name picks varying_parameter(), or none when no single one varies.
std::vector<std::optional<double>> parameter_values(const std::vector<LayerMap>& simulation,
                                                    std::string& name);

/// The axis label of a sweep parameter, with its unit (e.g. "surface energy γ (mJ/m²)").
std::string parameter_axis_label(const std::string& name);
/// One value of it for a legend (e.g. "γ = 0.04 mJ/m²").
std::string parameter_value_label(const std::string& name, double value);

}  // namespace layerscope::reports

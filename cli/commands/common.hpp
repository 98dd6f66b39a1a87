#pragma once
// Shared CLI plumbing: provenance, output destinations, number formatting.
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <optional>
#include <string>
#include <vector>

#include "layerscope/layer_map.hpp"
#include "layerscope/reports/format.hpp"
#include "layerscope/reports/tables.hpp"
#include "layerscope/stats.hpp"
#include "layerscope/store.hpp"

namespace layerscope::cli {

using reports::ordered_json;

/// The command line as typed (for provenance).
const std::string& command_line();
void set_command_line(int argc, char** argv);

using reports::version_json;  // the version block stored in every output

/// "file:layer" for HDF5 layers, "file" for TIFF maps.
std::string display_name(const LayerMap& m);

/// "# key: value" comment lines heading every CSV we write (pandas: comment='#').
std::string csv_preamble(const ordered_json& config, const std::vector<LayerMap>& inputs);

/// Refuses (OutputError) before anything is written if any named output exists without --force
/// or its directory is missing. Empty names and "-" (stdout) are skipped.
void preflight(const std::vector<std::string>& outputs, bool force);

/// Writes `text` to `path` atomically, or to stdout when path is empty or "-".
void emit(const std::string& path, bool force, const std::string& text);

// Number formatting, JSON numbers and summary rows live in the reports library.
using reports::cdf_csv;
using reports::detection_json;
using reports::detection_text;
using reports::format_number;
using reports::format_significant;
using reports::join_csv;
using reports::json_number;
using reports::set_json;
using reports::spectra_csv_header;
using reports::spectra_csv_rows;
using reports::summary_csv;
using reports::summary_csv_header;
using reports::summary_csv_row;
using reports::summary_json;
using reports::summary_table;
using reports::washboard_json;
using reports::washboard_text;

/// Common map-loading options shared by metrics/psd/washboard.
struct MapInputOptions {
  double pixel_size_um = 0.0;
  bool mask_nonfinite = false;
  void add(CLI::App& app);
  LoadOptions load() const;
  ordered_json to_json() const;
};

std::vector<LayerMap> load_all(const std::vector<std::string>& refs, const MapInputOptions& o);

}  // namespace layerscope::cli

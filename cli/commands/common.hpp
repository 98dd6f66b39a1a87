#pragma once
// Shared CLI plumbing: provenance, output destinations, number formatting.
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <optional>
#include <string>
#include <vector>

#include "layerscope/layer_map.hpp"
#include "layerscope/stats.hpp"
#include "layerscope/store.hpp"

namespace layerscope::cli {

using nlohmann::ordered_json;

/// The command line as typed (for provenance).
const std::string& command_line();
void set_command_line(int argc, char** argv);

/// Version block stored in every output.
ordered_json version_json();

/// "file:layer" for HDF5 layers, "file" for TIFF maps.
std::string display_name(const LayerMap& m);

/// "# key: value" comment lines heading every CSV we write (pandas: comment='#').
std::string csv_preamble(const ordered_json& config, const std::vector<LayerMap>& inputs);

/// Refuses (OutputError) before anything is written if any named output exists without --force
/// or its directory is missing. Empty names and "-" (stdout) are skipped.
void preflight(const std::vector<std::string>& outputs, bool force);

/// Writes `text` to `path` atomically, or to stdout when path is empty or "-".
void emit(const std::string& path, bool force, const std::string& text);

/// Number formatting: shortest round-trip repr for CSV/JSON, fixed significant digits for tables.
std::string num(double v);
std::string num(const std::optional<double>& v);
std::string sig(double v, int digits = 4);
std::string sig(const std::optional<double>& v, int digits = 4);

/// JSON value that is null for NaN/Inf/empty optionals.
ordered_json jnum(double v);
ordered_json jnum(const std::optional<double>& v);

/// Common map-loading options shared by metrics/psd/washboard.
struct MapInputOptions {
  double pixel_size_um = 0.0;
  bool mask_nonfinite = false;
  void add(CLI::App& app);
  LoadOptions load() const;
  ordered_json to_json() const;
};

std::vector<LayerMap> load_all(const std::vector<std::string>& refs, const MapInputOptions& o);

/// Summary as JSON and as a CSV row (columns from summary_csv_header()).
ordered_json summary_json(const std::string& name, const Summary& s);
std::vector<std::string> summary_csv_header(const Summary& example);
std::vector<std::string> summary_csv_row(const std::string& name, const Summary& s);

std::string join_csv(const std::vector<std::string>& cells);

}  // namespace layerscope::cli

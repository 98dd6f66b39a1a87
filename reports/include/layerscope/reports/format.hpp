#pragma once
// Number formatting and summary rows shared by every table layerscope writes (CLI and reports).
#include <nlohmann/json.hpp>

#include <optional>
#include <string>
#include <vector>

#include "layerscope/layer_map.hpp"
#include "layerscope/stats.hpp"

namespace layerscope::reports {

using nlohmann::ordered_json;

/// Number formatting: shortest round-trip repr for CSV/JSON, fixed significant digits for tables.
std::string format_number(double v);
std::string format_number(const std::optional<double>& v);
std::string format_significant(double v, int digits = 4);
std::string format_significant(const std::optional<double>& v, int digits = 4);

/// JSON value that is null for NaN/Inf/empty optionals.
ordered_json json_number(double v);
ordered_json json_number(const std::optional<double>& v);

/// Summary as JSON and as a CSV row (columns from summary_csv_header()).
ordered_json summary_json(const std::string& name, const Summary& s);
std::vector<std::string> summary_csv_header(const Summary& example);
std::vector<std::string> summary_csv_row(const std::string& name, const Summary& s);

/// The version block stored in every output: {"version", "git_revision"}.
ordered_json version_json();

/// "# key: value" comment lines heading every CSV we write (pandas: comment='#'): version,
/// command line, the resolved configuration as JSON, and each input's SHA-256, file and layer.
std::string csv_preamble(const ordered_json& config, const std::vector<LayerMap>& inputs,
                         const std::string& command_line);

/// A file name from a label: letters, digits, '.', '-' and '_' kept, anything else becomes '_'.
std::string file_stem(const std::string& label);

/// One CSV line (RFC 4180 quoting of cells holding a comma, quote or newline), newline included.
std::string join_csv(const std::vector<std::string>& cells);

}  // namespace layerscope::reports

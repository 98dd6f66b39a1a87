#pragma once
// Number formatting and summary rows shared by every table layerscope writes (CLI and reports).
#include <nlohmann/json.hpp>

#include <optional>
#include <string>
#include <vector>

#include "layerscope/stats.hpp"

namespace layerscope::reports {

using nlohmann::ordered_json;

/// Number formatting: shortest round-trip repr for CSV/JSON, fixed significant digits for tables.
std::string num(double v);
std::string num(const std::optional<double>& v);
std::string sig(double v, int digits = 4);
std::string sig(const std::optional<double>& v, int digits = 4);

/// JSON value that is null for NaN/Inf/empty optionals.
ordered_json jnum(double v);
ordered_json jnum(const std::optional<double>& v);

/// Summary as JSON and as a CSV row (columns from summary_csv_header()).
ordered_json summary_json(const std::string& name, const Summary& s);
std::vector<std::string> summary_csv_header(const Summary& example);
std::vector<std::string> summary_csv_row(const std::string& name, const Summary& s);

/// One CSV line (RFC 4180 quoting of cells holding a comma, quote or newline), newline included.
std::string join_csv(const std::vector<std::string>& cells);

}  // namespace layerscope::reports

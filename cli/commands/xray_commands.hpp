#pragma once
// The `xray` subcommands split across files: the budget and the calibration (xray_budget.cpp).
#include <CLI/CLI.hpp>
#include <string>

#include "layerscope/xray/config.hpp"

namespace layerscope::cli {

/// "# layerscope …", "# command: …" and the resolved configuration as "# config: " lines.
std::string xray_csv_preamble(const xray::XrayConfig& c);

void add_xray_budget(CLI::App& xray);
void add_xray_calibrate(CLI::App& xray);

}  // namespace layerscope::cli

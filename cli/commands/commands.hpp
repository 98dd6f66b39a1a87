#pragma once
// One add_<cmd> per subcommand: registers options and the callback that runs it.
#include <CLI/CLI.hpp>

namespace layerscope::cli {

void add_metrics(CLI::App& app);
void add_psd(CLI::App& app);
void add_washboard(CLI::App& app);
void add_demo(CLI::App& app);
void add_xray(CLI::App& app);
void add_dem(CLI::App& app);
void add_report(CLI::App& app);
void add_sweep(CLI::App& app);
void add_compare(CLI::App& app);
void add_defects(CLI::App& app);
void add_dem_render(CLI::App& dem);  ///< under `dem`
void add_dem_export(CLI::App& dem);  ///< under `dem`
void add_dem_repose(CLI::App& dem);  ///< under `dem`: repose, calibrate-repose

}  // namespace layerscope::cli

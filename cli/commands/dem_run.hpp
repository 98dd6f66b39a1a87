#pragma once
// Running a spreading simulation from the CLI: progress line on a terminal, SIGINT/SIGTERM
// write a checkpoint and stop (exit 7). Shared by `dem spread` and `demo`.
#include "layerscope/dem/spread.hpp"

namespace layerscope::cli {

dem::SpreadResult run_spread_with_progress(const dem::SpreadConfig& config,
                                           const dem::SpreadOptions& options);

}  // namespace layerscope::cli

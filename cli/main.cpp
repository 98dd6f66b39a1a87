// layerscope command-line entry point. The only place where exceptions become exit codes:
//   0 success, 1 internal error, 2 usage error, 3 input error, 4 configuration error,
//   5 analysis error, 6 output error (exists without --force, cannot write), 7 interrupted
//   after writing a checkpoint (continue with --resume).
#include <fmt/format.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>
#include <CLI/CLI.hpp>

#include <iostream>
#include <regex>
#include <string>

#include "commands/commands.hpp"
#include "commands/common.hpp"
#include "layerscope/error.hpp"
#include "layerscope/heap.hpp"
#include "layerscope/memory_budget.hpp"
#include "layerscope/version.hpp"

namespace {
/// A message with the names of unfinished outputs (".NAME.tmp-PID-HEX" files of atomic writes,
/// ".NAME.tmp-HEX" staged directories, nested) replaced by the outputs' own names.
std::string user_paths(std::string m) {
  static const std::regex tmp(R"(\.([^/\s]+?)\.tmp-(?:[0-9]+-)?[0-9a-f]{8}(?![0-9a-f]))");
  for (std::string prev; prev != m;)
    prev = m, m = std::regex_replace(m, tmp, "$1");
  return m;
}
}  // namespace

int main(int argc, char** argv) {
  using namespace layerscope;
  tune_heap_for_large_buffers();
  cli::set_command_line(argc, argv);
  auto err = spdlog::stderr_color_mt("layerscope");
  spdlog::set_default_logger(err);
  spdlog::set_pattern("layerscope: %^%l%$: %v");

  CLI::App app{
      "layerscope: effective-depth maps of thin powder layers (X-ray, DEM) and their "
      "metrics"};
  app.set_version_flag("-V,--version",
                       fmt::format("layerscope {} (git {})", kVersion, kGitRevision));
  bool quiet = false;
  app.add_flag("-q,--quiet", quiet, "Only warnings and errors on stderr");
  std::string max_memory;
  app.add_option("--max-memory", max_memory,
                 "Largest allocation an input file may ask for (its pixels, a dataset, a frame), "
                 "e.g. 512M or 8G; default half the machine's memory");
  app.require_subcommand(1);
  app.fallthrough();
  cli::add_metrics(app);
  cli::add_psd(app);
  cli::add_washboard(app);
  cli::add_xray(app);
  cli::add_dem(app);
  cli::add_report(app);
  cli::add_sweep(app);
  cli::add_compare(app);
  cli::add_defects(app);
  cli::add_demo(app);
  app.parse_complete_callback([&] {
    spdlog::set_level(quiet ? spdlog::level::warn : spdlog::level::info);
    if (!max_memory.empty()) set_memory_budget_bytes(parse_memory_size(max_memory, "--max-memory"));
  });
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    app.exit(e);
    return 2;
  } catch (const Interrupted& e) {
    spdlog::warn("{}", e.what());
    return exit_code(e);
  } catch (const Error& e) {
    spdlog::error("{}", user_paths(e.what()));
    return exit_code(e);
  } catch (const std::exception& e) {
    spdlog::error("internal error: {}", e.what());
    return 1;
  }
  return 0;
}

// `layerscope demo`: the main job on the shipped fixtures (the study is layerscope::studies'
// run_demo; this command resolves the options and prints its summary).
#include <cstdlib>
#include <iostream>
#include <memory>

#include "commands/commands.hpp"
#include "commands/common.hpp"
#include "commands/dem_run.hpp"
#include "layerscope/studies/demo.hpp"
#include "layerscope/version.hpp"

namespace layerscope::cli {
namespace {

struct DemoOptions {
  std::string fixtures;
  std::string output = "layerscope-demo";
  bool force = false;
  bool skip_dem = false;
};

fs::path fixtures_dir(const DemoOptions& o) {
  if (!o.fixtures.empty()) return o.fixtures;
  if (const char* env = std::getenv("LAYERSCOPE_FIXTURES")) return env;
  return fs::path(kSourceDir) / "fixtures";
}

void run_demo(const DemoOptions& o) {
  studies::DemoSettings s;
  s.fixtures = fixtures_dir(o);
  s.output = o.output;
  s.force = o.force;
  s.skip_dem = o.skip_dem;
  s.command_line = command_line();
  s.run_spread = run_spread_with_progress;
  std::cout << studies::run_demo(s);
}

}  // namespace

void add_demo(CLI::App& app) {
  auto o = std::make_shared<DemoOptions>();
  auto* sub = app.add_subcommand(
      "demo",
      "Main job on the shipped fixtures: simulate and invert an X-ray stack, run the quick DEM "
      "spreading preset at a low and a high surface energy, then metrics, CDF band, spectra and "
      "washboard of all layers beside the fixture layer set (./layerscope-demo/)");
  sub->add_option(
      "--fixtures", o->fixtures,
      "Fixture directory (default: $LAYERSCOPE_FIXTURES or the source tree's fixtures/)");
  sub->add_option("-o,--output-dir", o->output, "Output directory")->capture_default_str();
  sub->add_flag("--force", o->force, "Replace an existing output directory");
  sub->add_flag("--skip-dem", o->skip_dem,
                "Leave out the two DEM spreading runs (about a minute each on two cores)");
  sub->callback([o] { run_demo(*o); });
}

}  // namespace layerscope::cli

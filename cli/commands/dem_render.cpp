// `layerscope dem render`: DEM particles drawn as discs (top or side view) with a scale bar and
// colour bar, and the CSV of the discs drawn beside the figure.
#include <fmt/format.h>

#include <iostream>
#include <memory>

#include "commands/commands.hpp"
#include "commands/common.hpp"
#include "layerscope/error.hpp"
#include "layerscope/reports/figure.hpp"
#include "layerscope/studies/render.hpp"

namespace layerscope::cli {
namespace {

struct RenderCli {
  reports::RenderSpec spec;
  std::string output;
  bool force = false;
};

void run_render(const RenderCli& o) {
  reports::format_from_path(o.output);
  const fs::path csv = fs::path(o.output).replace_extension(".csv");
  preflight({o.output, csv.string()}, o.force);
  reports::DiscFigure fig = studies::particle_figure(o.spec);
  fig.notes.insert(fig.notes.begin(),
                   {fmt::format("layerscope {}", version_json().value("version", "")),
                    fmt::format("command: {}", command_line()),
                    fmt::format("input: sha256:{}  {}", sha256_file(o.spec.file), o.spec.file)});
  const std::string table = reports::disc_figure_csv(fig);
  reports::render_disc_figure(fig, o.output, o.force);
  try {
    write_text_atomically(csv, o.force, table);
  } catch (...) {
    std::error_code ec;
    fs::remove(o.output, ec);  // both files or neither
    throw;
  }
  std::cout << fmt::format("layerscope dem render: {} particles drawn ({} view) in {} and {}\n",
                           fig.u_mm.size(), o.spec.view, o.output, csv.string());
}

}  // namespace

void add_dem_render(CLI::App& dem) {
  auto o = std::make_shared<RenderCli>();
  auto* r = dem.add_subcommand(
      "render",
      "Particles drawn as discs: top view coloured by height above the substrate, or side view "
      "of the heap with the roller's outline (spread outputs, their snapshots, heaps, dumps)");
  r->add_option("input", o->spec.file, "Spread output or heap (.h5), LAMMPS dump, or CSV")
      ->required()
      ->check(CLI::ExistingFile);
  r->add_option("-o,--output", o->output, "Figure: .png, .svg or .pdf (its CSV goes beside it)")
      ->required();
  r->add_option("--view", o->spec.view, "top (x, y) or side (x, z, seen from -y)")
      ->capture_default_str();
  r->add_option("--window-mm", o->spec.window_mm,
                "x0,x1,y0,y1 (mm; z0,z1 for a side view); default: the analysis window (top) or "
                "the heap in front of the roller (side)")
      ->delimiter(',')
      ->expected(4);
  r->add_option("--colour", o->spec.colour, "height, speed or radius")->capture_default_str();
  r->add_option("--time-ms", o->spec.time_ms,
                "A snapshot of a spread output by its time (ms since the spreading began); "
                "default: the final state");
  r->add_option("--timestep", o->spec.timestep, "A dump's snapshot (default: the last)");
  r->add_option("--units", o->spec.units, "Length unit of a dump without ITEM: UNITS or a CSV");
  r->add_flag("--force", o->force, "Overwrite the figure and its CSV");
  r->callback([o] { run_render(*o); });
}

}  // namespace layerscope::cli

// `layerscope dem export-lammps`: a LAMMPS input deck, data file and run script of a spreading
// configuration, from a LAMMPS state, a settled heap, or a heap settled here first.
#include <fmt/format.h>

#include <iostream>
#include <memory>

#include "commands/commands.hpp"
#include "commands/common.hpp"
#include "commands/dem_run.hpp"
#include "layerscope/dem/lammps_deck.hpp"
#include "layerscope/dem/spread.hpp"
#include "layerscope/error.hpp"

namespace layerscope::cli {
namespace {

struct ExportCli {
  std::string config, preset, output, heap, initial, initial_units;
  std::uint64_t steps = 0, dump_every = 0;
  bool force = false;
};

void run_export(const ExportCli& o) {
  std::optional<std::string> preset;
  if (!o.preset.empty()) preset = o.preset;
  dem::SpreadConfig c = o.config.empty() ? dem::parse_spread_config("", "(defaults)", preset)
                                         : dem::load_spread_config(o.config, preset);
  if (!o.initial.empty()) c.initial_file = o.initial;
  if (!o.initial_units.empty()) c.initial_units = o.initial_units;
  const fs::path dir = o.output;
  for (const char* f : {"in.lammps", "particles.data", "run.sh"}) {
    if (fs::exists(dir / f) && !o.force) {
      throw OutputError(fmt::format("{}: exists (use --force to replace it)", (dir / f).string()));
    }
  }
  dem::Particles state;
  std::string from;
  if (!c.initial_file.empty()) {
    state = dem::load_initial_state(c);
    from = c.initial_file;
  } else {
    const std::string heap = o.heap.empty() ? (dir / "heap.h5").string() : o.heap;
    if (!fs::exists(heap)) {
      const bool made = !fs::exists(dir) && fs::create_directories(dir);
      dem::SpreadOptions so;
      so.heap = heap;
      so.settle_only = true;
      so.force = o.force;
      std::cerr << fmt::format("settling the heap first ({})\n", heap);
      try {
        run_spread_with_progress(c, so);
      } catch (...) {
        std::error_code ec;
        if (made) fs::remove(dir, ec);  // (only when empty)
        throw;
      }
    }
    state = dem::read_heap_file(heap, &c);
    from = heap;
  }
  c.resolve();
  dem::LammpsDeckOptions d;
  d.steps = o.steps;
  d.dump_every = o.dump_every;
  d.layerscope = fs::absolute(fs::read_symlink("/proc/self/exe")).string();
  const auto deck = dem::write_lammps_deck(c, state, dir, d, o.force);
  std::cout << fmt::format(
      "layerscope dem export-lammps: {} particles from {}; {} steps of {:.6g} µs; in.lammps, "
      "particles.data and run.sh in {}/\nWhere LAMMPS's physics differs from ours:\n",
      state.size(), from, deck.steps, deck.dt_s * 1e6, dir.string());
  for (const auto& x : deck.differences)
    std::cout << "  - " << x << "\n";
  std::cout << fmt::format("Run: sh {}/run.sh   (then: {})\n", dir.string(), deck.depth_command);
}

}  // namespace

void add_dem_export(CLI::App& dem) {
  auto o = std::make_shared<ExportCli>();
  auto* e = dem.add_subcommand(
      "export-lammps",
      "Write a LAMMPS input deck (GRANULAR package), its data file and run.sh for a spreading "
      "configuration; every difference of physics is listed at the top of the deck");
  e->add_option("-c,--config", o->config, "Spreading configuration (TOML)")
      ->check(CLI::ExistingFile);
  e->add_option("--preset", o->preset, "Defaults: seed or quick");
  e->add_option("-o,--output-dir", o->output, "Directory for in.lammps, particles.data, run.sh")
      ->required();
  e->add_option("--initial", o->initial, "Start from this LAMMPS data file or dump")
      ->check(CLI::ExistingFile);
  e->add_option("--initial-units", o->initial_units, "Units of --initial: si, cgs or micro");
  e->add_option("--heap", o->heap,
                "Start from this settled heap (.h5); without --initial or --heap a heap is "
                "settled here first into DIR/heap.h5");
  e->add_option("--steps", o->steps,
                "Steps to run (default: the traverse and run.rest_max_time_ms after it)")
      ->check(CLI::Range(1.0, 1e12));
  e->add_option("--dump-every", o->dump_every,
                "Also dump every N steps (positions, velocities, forces, torques) to steps.dump")
      ->check(CLI::Range(1.0, 1e12));
  e->add_flag("--force", o->force, "Replace existing files");
  e->callback([o] { run_export(*o); });
}

}  // namespace layerscope::cli

// `layerscope dem spread|depth` (render: dem_render.cpp): spreading simulations and effective depth
// from particle files.
#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <csignal>
#include <iostream>
#include <memory>

#include "commands/commands.hpp"
#include "commands/common.hpp"
#include "commands/dem_run.hpp"
#include "layerscope/dem/depth.hpp"
#include "layerscope/dem/dump.hpp"
#include "layerscope/dem/spread.hpp"
#include "layerscope/error.hpp"
#include "layerscope/reports/tables.hpp"
#include "layerscope/version.hpp"

namespace layerscope::cli {
namespace {

volatile std::sig_atomic_t g_stop = 0;
extern "C" void on_signal(int) {
  g_stop = 1;
}

struct SpreadCli {
  std::string config, preset, output, tiff, heap, checkpoint, snapshot_dir;
  std::optional<double> surface_energy, rpm, traverse, checkpoint_minutes, snapshots_ms;
  std::optional<std::string> rotation, material, spreader, initial, initial_units;
  std::optional<std::uint64_t> seed;
  std::optional<std::size_t> particles;
  std::uint64_t stop_after_steps = 0;
  double walltime_minutes = 0;
  bool resume = false, force = false, print_config = false, json = false;
};

dem::SpreadConfig resolve_config(const SpreadCli& o) {
  std::optional<std::string> preset;
  if (!o.preset.empty()) preset = o.preset;
  dem::SpreadConfig c = o.config.empty() ? dem::parse_spread_config("", "(defaults)", preset)
                                         : dem::load_spread_config(o.config, preset);
  if (o.material) c.set_material_preset(*o.material, "--material");
  if (o.surface_energy) c.surface_energy_mj_m2 = *o.surface_energy;
  if (o.rpm) c.rpm = *o.rpm;
  if (o.rotation) {
    if (*o.rotation != "counter" && *o.rotation != "forward")
      throw ConfigError(fmt::format("--rotation {}: expected counter or forward", *o.rotation));
    c.counter_rotation = *o.rotation == "counter";
  }
  if (o.traverse) c.traverse_m_s = *o.traverse * 1e-3;
  if (o.spreader) c.spreader = *o.spreader;
  if (o.seed) c.seed = *o.seed;
  if (o.particles) c.count = *o.particles, c.dose_layers = 0;
  if (o.checkpoint_minutes) c.checkpoint_minutes = *o.checkpoint_minutes;
  if (o.snapshots_ms) c.snapshot_interval_s = *o.snapshots_ms * 1e-3;
  if (o.initial) c.initial_file = *o.initial;
  if (o.initial_units) c.initial_units = *o.initial_units;
  c.resolve();
  return c;
}

/// One status line on a terminal: phase, simulated time, throughput, ETA.
class DemProgress {
 public:
  DemProgress() : tty_(::isatty(STDERR_FILENO) != 0) {}
  void operator()(const dem::SpreadProgress& p) {
    const auto now = std::chrono::steady_clock::now();
    if (!tty_ || now - last_ < std::chrono::milliseconds(200)) return;
    last_ = now;
    const double frac = p.end_estimate_s > 0 ? std::min(1.0, p.time_s / p.end_estimate_s) : 0.0;
    const int width = 24, fill = static_cast<int>(width * frac);
    const double rate_t =
        std::chrono::duration<double>(now - (phase_ == p.phase ? phase_start_ : now)).count();
    if (phase_ != p.phase) phase_ = p.phase, phase_start_ = now, t0_ = p.time_s;
    const double sim_rate = rate_t > 0 ? (p.time_s - t0_) / rate_t : 0.0;
    const double eta = sim_rate > 0 ? std::max(0.0, p.end_estimate_s - p.time_s) / sim_rate : 0.0;
    std::fprintf(stderr,
                 "\r%-9s [%s%s] t = %.2f / %.2f ms  %zu particles  %.2e particle-steps/s  "
                 "ETA %.0f s  ",
                 p.phase.c_str(), std::string(static_cast<std::size_t>(fill), '#').c_str(),
                 std::string(static_cast<std::size_t>(width - fill), ' ').c_str(), p.time_s * 1e3,
                 p.end_estimate_s * 1e3, p.particles, p.particle_steps_per_s, eta);
    std::fflush(stderr);
    drawn_ = true;
  }
  ~DemProgress() {
    if (drawn_) std::fputc('\n', stderr);
  }

 private:
  bool tty_, drawn_ = false;
  std::string phase_;
  double t0_ = 0;
  std::chrono::steady_clock::time_point last_{}, phase_start_{};
};

}  // namespace

dem::SpreadResult run_spread_with_progress(const dem::SpreadConfig& c,
                                           const dem::SpreadOptions& so) {
  g_stop = 0;
  auto old_int = std::signal(SIGINT, on_signal);
  auto old_term = std::signal(SIGTERM, on_signal);
  dem::SpreadCallbacks cb;
  DemProgress bar;
  cb.progress = [&](const dem::SpreadProgress& p) { bar(p); };
  cb.stop_requested = [] { return g_stop != 0; };
  try {
    auto r = dem::run_spread(c, so, cb);
    std::signal(SIGINT, old_int), std::signal(SIGTERM, old_term);
    return r;
  } catch (...) {
    std::signal(SIGINT, old_int), std::signal(SIGTERM, old_term);
    throw;
  }
}

namespace {

void run_spread_cmd(const SpreadCli& o) {
  const dem::SpreadConfig c = resolve_config(o);
  if (o.print_config) {
    std::cout << c.to_toml();
    return;
  }
  if (o.output.empty()) throw ConfigError("dem spread: give -o/--output FILE.h5");
  preflight({o.tiff}, o.force);
  dem::SpreadOptions so;
  so.output = o.output;
  so.checkpoint = o.checkpoint;
  so.heap = o.heap;
  so.snapshot_dir = o.snapshot_dir;
  so.resume = o.resume;
  so.force = o.force;
  so.stop_after_steps = o.stop_after_steps;
  so.walltime_minutes = o.walltime_minutes;
  so.provenance["command_line"] = command_line();
  const dem::SpreadResult r = run_spread_with_progress(c, so);
  if (!o.tiff.empty()) write_map_tiff(o.tiff, r.layer, o.force);
  SummaryOptions sopt;
  const Summary s = summarize(r.layer, sopt);
  if (o.json) {
    ordered_json j = {
        {"layerscope", version_json()},
        {"output", o.output},
        {"summary", summary_json(r.layer.name, s)},
        {"particles",
         {{"initial", r.initial}, {"in_bed", r.in_bed}, {"in_heap", r.in_heap}, {"lost", r.lost}}},
        {"steps", {{"settle", r.settle_steps}, {"spread", r.spread_steps}}},
        {"dt_s", r.dt_s},
        {"wall_time_s", r.wall_s},
        {"particle_steps_per_s", r.particle_steps_per_s},
        {"heap_reused", r.heap_reused},
        {"settled", r.settled},
        {"at_rest", r.at_rest}};
    std::cout << j.dump(2) << "\n";
    return;
  }
  std::cout << fmt::format(
      "dem spread: {} {}, γ = {} mJ/m², {} at {} mm/s{}\n"
      "  particles: {} initial, {} on the bed, {} in the heap beyond it, {} lost\n"
      "  steps: {} {}{} + {} spreading at dt {:.4g} µs; {:.1f} s wall, {:.3g} "
      "particle-steps/s\n"
      "  layer {} ({} × {} px of {} µm): mean {:.4g} µm, variance {:.4g} µm², skewness {:.3g}, "
      "coverage {:.3f}, packing fraction {:.3f}\n"
      "  wrote {}\n",
      c.material, c.preset, c.surface_energy_mj_m2, c.spreader, c.traverse_m_s * 1e3,
      c.spreader == "roller"
          ? fmt::format(", {} rpm {}", c.rpm, c.counter_rotation ? "counter-rotating" : "forward")
          : std::string(),
      r.initial, r.in_bed, r.in_heap, r.lost, r.settle_steps,
      c.scenario == "hopper" ? "depositing" : "settling", r.heap_reused ? " (heap reused)" : "",
      r.spread_steps, r.dt_s * 1e6, r.wall_s, r.particle_steps_per_s, r.layer.name, r.layer.cols(),
      r.layer.rows(), r.layer.pixel_size_um, s.mean_um, s.variance_um2, s.skewness_g1, s.coverage,
      s.packing_fraction.value_or(0.0), o.output);
}

struct DepthCli {
  std::vector<std::string> inputs;
  std::string output, tiff, name = "dem", periodic = "auto";
  std::optional<std::string> units;
  std::optional<long long> timestep;
  double pixel_um = 15.5, window_mm = 7.0, nominal_um = 0;
  std::vector<double> window_x_mm, y_range_mm;
  int subsample = 16;
  bool force = false;
};

void run_depth_cmd(const DepthCli& o) {
  preflight({o.output, o.tiff}, o.force);
  const auto snap = dem::read_particles(o.inputs, o.timestep, o.units);
  dem::DepthWindowRequest req;
  req.pixel_m = o.pixel_um * 1e-6;
  req.subsample = o.subsample;
  req.window_m = o.window_mm * 1e-3;
  req.window_x_mm = o.window_x_mm;
  req.y_range_mm = o.y_range_mm;
  req.periodic = o.periodic;
  const dem::DepthGridSpec spec = dem::resolve_depth_window(snap, req);
  LayerMap map = dem::effective_depth_map(snap.spheres, spec);
  map.name = o.name;
  map.info.source = LayerSource::dem;
  if (o.nominal_um > 0) map.info.nominal_thickness_um = o.nominal_um;
  auto& prov = map.info.provenance;
  prov["command_line"] = command_line();
  prov["layerscope_version"] = fmt::format("{} ({})", kVersion, kGitRevision);
  prov["particles_source"] = snap.source;
  prov["particles_format"] = snap.format;
  prov["particles_units"] = snap.units;
  prov["particles"] = std::to_string(snap.spheres.size());
  for (const auto& in : o.inputs)
    prov["input_sha256 " + in] = sha256_file(in);
  prov["window_x_mm"] =
      fmt::format("{:.9g} {:.9g}", spec.x0_m * 1e3,
                  (spec.x0_m + static_cast<double>(spec.pixels_x()) * spec.pixel_m) * 1e3);
  prov["window_y_mm"] =
      fmt::format("{:.9g} {:.9g}", spec.y0_m * 1e3,
                  (spec.y0_m + static_cast<double>(spec.pixels_y()) * spec.pixel_m) * 1e3);
  prov["periodic_y_mm"] = fmt::format("{:.9g}", spec.period_y_m * 1e3);
  prov["subsample"] = std::to_string(spec.subsample);
  // The layer file and its TIFF together or neither.
  std::vector<FileWriter> files = {
      {o.output, [&](const fs::path& tmp) { write_layers_h5(tmp, {map}, true); }}};
  if (!o.tiff.empty())
    files.push_back({o.tiff, [&](const fs::path& tmp) { write_map_tiff(tmp, map, true); }});
  write_files_together(files, o.force);
  SummaryOptions sopt;
  const Summary s = summarize(map, sopt);
  std::cout << fmt::format(
      "dem depth: {} particles from {} ({}), window x {} mm, y {} mm{}\n"
      "  {} × {} px of {} µm: mean {:.4g} µm, variance {:.4g} µm², coverage {:.3f}\n  wrote {}\n",
      snap.spheres.size(), snap.source, snap.units, prov["window_x_mm"], prov["window_y_mm"],
      spec.period_y_m > 0 ? fmt::format(", periodic in y ({} mm)", spec.period_y_m * 1e3) : "",
      map.cols(), map.rows(), map.pixel_size_um, s.mean_um, s.variance_um2, s.coverage, o.output);
}

}  // namespace

void add_dem(CLI::App& app) {
  auto* dem = app.add_subcommand(
      "dem", "DEM: spreading simulations and effective depth from particle files");
  dem->require_subcommand(1);

  auto o = std::make_shared<SpreadCli>();
  auto* s = dem->add_subcommand(
      "spread",
      "Simulate roller (or blade) spreading of a settled heap and ray-cast the layer to an "
      "effective-depth map (one HDF5 file: map, particles, spreader forces, run record)");
  s->add_option("-c,--config", o->config, "Spreading configuration (TOML; see fixtures/dem/)")
      ->check(CLI::ExistingFile);
  s->add_option("--preset", o->preset, "Defaults: seed (the paper's case, default) or quick");
  s->add_option("-o,--output", o->output, "Output HDF5 file");
  s->add_option("--tiff", o->tiff, "Also write the map as a float32 TIFF (ImageJ)");
  s->add_option("--heap", o->heap,
                "Settled heap file: reused when it exists (sweeps), else written by this run");
  s->add_option("--initial", o->initial,
                "Start from a LAMMPS state instead of settling a heap: a data file (atom_style "
                "sphere) or a dump; its box gives the width, the bed and the substrate")
      ->check(CLI::ExistingFile);
  s->add_option("--initial-units", o->initial_units,
                "Units of the --initial data file: si (default), cgs or micro");
  s->add_option("--material", o->material, "Material preset: Ti-6Al-4V or Al-10Si-Mg");
  s->add_option("--surface-energy-mj-m2", o->surface_energy, "Surface energy γ (mJ/m²; 0: none)");
  s->add_option("--rpm", o->rpm, "Roller speed (rpm, ≥ 0; sense from --rotation)");
  s->add_option("--rotation", o->rotation, "counter (default) or forward");
  s->add_option("--traverse-mm-s", o->traverse, "Traverse speed (mm/s)");
  s->add_option("--spreader", o->spreader, "roller or blade");
  // Counts and times are range-checked as text before they are converted, so "-5" cannot wrap.
  s->add_option("--particles", o->particles, "Particle count (overrides the dose)")
      ->check(CLI::Range(1, 20000000));
  s->add_option("--seed", o->seed, "Random seed (particle sizes and placement)")
      ->check(CLI::NonNegativeNumber);
  s->add_option("--snapshots-ms", o->snapshots_ms,
                "Snapshot interval (ms of simulated time; HDF5 + .vtp/.pvd for ParaView)")
      ->check(CLI::PositiveNumber);
  s->add_option("--snapshot-dir", o->snapshot_dir,
                "Snapshot directory (default: <output>_snapshots)");
  s->add_option("--checkpoint", o->checkpoint, "Checkpoint file (default: <output>.checkpoint.h5)");
  s->add_option("--checkpoint-minutes", o->checkpoint_minutes, "Checkpoint every N minutes")
      ->check(CLI::PositiveNumber);
  s->add_flag("--resume", o->resume, "Continue the run from its checkpoint");
  s->add_option("--stop-after-steps", o->stop_after_steps,
                "Checkpoint and stop (exit 7) after N steps of this invocation")
      ->check(CLI::NonNegativeNumber);
  s->add_option("--walltime-minutes", o->walltime_minutes,
                "Checkpoint and stop (exit 7) once this wall time is used (batch limits)")
      ->check(CLI::NonNegativeNumber);
  s->add_flag("--print-config", o->print_config, "Print the resolved configuration and exit");
  s->add_flag("--json", o->json, "Print the run summary as JSON");
  s->add_flag("--force", o->force, "Overwrite outputs, discard an old checkpoint");
  s->callback([o] { run_spread_cmd(*o); });

  auto d = std::make_shared<DepthCli>();
  auto* dp = dem->add_subcommand(
      "depth",
      "Effective-depth map from particle files: LAMMPS/LIGGGHTS text dumps (.gz too), CSV "
      "x,y,z,r, or layerscope HDF5 particle states");
  dp->add_option("inputs", d->inputs, "Dump file(s) (a series: the last or --timestep), CSV or .h5")
      ->required()
      ->check(CLI::ExistingFile);
  dp->add_option("-o,--output", d->output, "Output HDF5 layer file")->required();
  dp->add_option("--tiff", d->tiff, "Also write a float32 TIFF");
  dp->add_option("--name", d->name, "Layer name")->capture_default_str();
  dp->add_option("--units", d->units,
                 "Length unit of the file (m, mm, um, si, micro, ...); dumps with ITEM: UNITS "
                 "need none");
  dp->add_option("--timestep", d->timestep, "Timestep to read from a dump series (default: last)");
  dp->add_option("--pixel-um", d->pixel_um, "Pixel size (µm)")->capture_default_str();
  dp->add_option("--subsample", d->subsample, "Fine rays per pixel side")->capture_default_str();
  dp->add_option("--window-mm", d->window_mm, "Central window length in x (mm)")
      ->capture_default_str();
  dp->add_option("--window-x-mm", d->window_x_mm, "Explicit window in x: lo,hi (mm)")
      ->delimiter(',')
      ->expected(2);
  dp->add_option("--y-range-mm", d->y_range_mm, "Extent in y: lo,hi (mm; default: the box)")
      ->delimiter(',')
      ->expected(2);
  dp->add_option("--periodic-y", d->periodic, "auto (from the dump's pp flag), yes or no")
      ->capture_default_str();
  dp->add_option("--nominal-um", d->nominal_um,
                 "Nominal layer thickness (µm) for the packing fraction");
  dp->add_flag("--force", d->force, "Overwrite outputs");
  dp->callback([d] { run_depth_cmd(*d); });
  add_dem_render(*dem);
  add_dem_export(*dem);
  add_dem_repose(*dem);
}

}  // namespace layerscope::cli

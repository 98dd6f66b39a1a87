#pragma once
/// The seed paper's spreading experiment in the embedded DEM (docs/physics.md A.8–A.11, B):
///   1. a dose of log-normal spheres is placed on a lattice (no overlaps) in a box in front of the
///      spreader, x ∈ [0, heap_length], and settled under gravity between two temporary walls until
///      the rms speed falls below a threshold (the heap; it can be saved and reused by a sweep);
///   2. the walls are removed and the spreader (roller: traverse + rotation, or blade) passes
///      over the substrate with the gap h0 from behind the heap to the end of the bed, where it is
///      parked; the run ends when the particles on the bed are at rest;
///   3. the layer is ray-cast to an effective-depth map (pixel p, n×n sub-samples) over the
///      central analysis window, periodic in y (minimum image).
/// Coordinates: x spreading, y transverse (periodic, width w), z up; substrate z = 0; the bed
/// runs from x = 0 to x = L_bed.
#include <array>
#include <cstdint>
#include <functional>
#include <map>
#include <optional>
#include <string>

#include "layerscope/dem/contact/law.hpp"
#include "layerscope/dem/particles.hpp"
#include "layerscope/dem/size_distribution.hpp"
#include "layerscope/layer_map.hpp"

namespace layerscope::dem {

struct SimulationSettings;  // simulation.hpp

/// [hopper] (scenario "hopper", docs/dem.md): instead of a heap settled in a box, a slot of
/// width slot_width along x, its exit at height above the plate, moves from start_x to end_x at
/// traverse (0: a fixed line source at start_x releasing for release_s) and releases the dose
/// evenly along its path: every a / exit_speed (a = 2 R_max + interaction range + R_max / 10,
/// whole steps) a lattice layer of a's pitch leaves the exit downwards at exit_speed with the
/// slot's velocity, holding the dose's share of that interval (sites too close to a particle
/// already there wait for the next layer). The deposit then settles ([settle]) and the spreader
/// passes over it as over a heap.
struct HopperConfig {
  double slot_width_m = 0.6e-3, height_m = 1e-3;
  double start_x_m = 0.5e-3, end_x_m = 11.5e-3;
  double traverse_m_s = 0.05, release_s = 0.1, exit_speed_m_s = 0.1;
  double release_time_s() const {
    return traverse_m_s > 0 ? (end_x_m - start_x_m) / traverse_m_s : release_s;
  }
};

struct SpreadConfig {
  std::string preset = "seed";  ///< "seed" (the paper's case) or "quick" (demo and tests)
  std::uint64_t seed = 1;
  std::string scenario = "heap";  ///< heap (a settled supply heap) | hopper (HopperConfig)
  HopperConfig hopper;
  // [material]
  std::string material = "Ti-6Al-4V";
  double density_kg_m3 = 4430;
  double surface_energy_mj_m2 = 0.1;  ///< γ (0: no adhesion)
  // [contact]
  ContactLaw law;  ///< adhesion filled from γ by resolve()
  // [particles]
  LogNormalRadius radii;
  std::size_t count = 42000;
  double dose_layers = 0;  ///< > 0: bulk dose as a multiple of the nominal layer volume
  double dose_packing_fraction = 0.55;
  // [geometry]
  double bed_length_m = 12e-3, width_m = 1e-3, gap_m = 100e-6, heap_length_m = 2e-3;
  // [initial]: start from a LAMMPS state instead of settling a heap (lammps_data.hpp, dump.hpp)
  std::string initial_file;          ///< data file (atom_style sphere) or dump; empty: none
  std::string initial_units = "si";  ///< si | cgs | micro (data files do not say)
  // [domain]
  /// Open x boundaries [lo, hi] (m): a particle whose centre leaves is deleted and counted as
  /// lost. Empty: the spreader's own margins.
  std::optional<std::array<double, 2>> x_range_m;
  // [spreader]
  std::string spreader = "roller";  ///< roller | blade
  double traverse_m_s = 0.05;
  double roller_diameter_m = 10e-3;
  int facets = 125;
  double rpm = 0;
  bool counter_rotation = true;  ///< docs/physics.md A.8: Ω = −ω e_y
  double blade_thickness_m = 0.2e-3, blade_edge_radius_m = 0, blade_height_m = 3e-3;
  /// The roller centre's (blade front's) x at the start of spreading (m); empty: just behind the
  /// heap's rear edge.
  std::optional<double> start_x_m;
  // [settle]
  double settle_rms_speed_m_s = 1e-3, settle_min_time_s = 5e-3, settle_max_time_s = 0.3;
  // [run]
  double dt_s = 0;           ///< 0: dt_fraction × the critical step (A.10)
  double dt_fraction = 0.8;  ///< Ti-6Al-4V: 0.99 µs, Al-10Si-Mg: 0.77 µs
  double skin_m = 2e-6;
  double skin_max_factor = 16;          ///< adaptive skins up to this × skin/2 (1: uniform)
  double skin_lookahead_steps = 40;     ///< a particle's skin covers 1.5 × its speed × this × dt
  double overlap_limit_fraction = 1.0;  ///< guard: stop when an overlap exceeds this × R_min
  double rest_rms_speed_m_s = 1e-3, rest_max_time_s = 0.05;
  // [output]
  double pixel_m = 15.5e-6;
  int subsample = 16;
  double window_m = 7e-3;  ///< central analysis window (cropped to whole pixels)
  /// The analysis window's absolute x range [x0, x1] (m); empty: window_m centred on the bed.
  std::optional<std::array<double, 2>> window_x_m;
  double force_sample_s = 1e-4;
  double snapshot_interval_s = 0;  ///< 0: no snapshots
  double checkpoint_minutes = 10;
  std::string layer_name = "dem";

  std::string source_file;  ///< the TOML file read, if any

  /// Material preset "Ti-6Al-4V" (also ti64) or "Al-10Si-Mg" (also alsimg): name and the
  /// Table S1 density. ConfigError naming `what` (the key or option) for anything else.
  void set_material_preset(const std::string& name, const std::string& what);
  /// Fills the adhesion slot from γ and validates every value (ConfigError naming the key).
  void resolve();
  /// Number of particles (from `count`, or from `dose_layers`).
  std::size_t particle_count() const;
  double time_step_s() const;
  double roller_omega_rad_s() const;  ///< signed, about +y
  /// The whole resolved configuration as TOML (stored in every output).
  std::string to_toml() const;
  /// The hopper's lattice pitch a (m): 2 R_max + the interaction range + R_max / 10.
  double hopper_pitch_m() const;
  /// Sites of one released layer: floor(slot width / a) × floor(width / a).
  std::size_t hopper_sites() const;
  /// Steps between released layers: ceil(a / (exit speed · dt)).
  std::uint64_t hopper_steps_per_layer() const;
  /// The part that determines the settled heap (all but the spreader, the surface energy and the
  /// outputs): a heap made with an equal text can be reused.
  std::string heap_toml() const;
};

/// Defaults of a preset ("seed" or "quick"); ConfigError for another name.
SpreadConfig spread_preset(const std::string& name);
/// Reads a TOML spreading config on top of a preset: `preset_override` (from the command line)
/// wins over the file's `preset` key; every other key overrides the preset. Unknown keys are
/// errors. `text` may be empty (preset only).
SpreadConfig parse_spread_config(const std::string& text, const std::string& file,
                                 const std::optional<std::string>& preset_override);

/// Reads the file and parses it as above (ConfigError naming the file if unreadable).
SpreadConfig load_spread_config(const std::string& path,
                                const std::optional<std::string>& preset_override);

struct SpreadOptions {
  std::string output;        ///< sim.h5
  std::string checkpoint;    ///< checkpoint path (default: output + ".checkpoint.h5")
  std::string heap;          ///< reuse this settled heap if it exists, else save it there
  std::string snapshot_dir;  ///< default: output stem + "_snapshots"
  bool resume = false, force = false;
  /// Only settle the heap and save it to `heap` (no spreading, no output file; nothing to do
  /// when the heap exists). Its checkpoint defaults to heap + ".checkpoint.h5".
  bool settle_only = false;
  /// With settle_only: also hand the settled heap (or deposit) here; `heap` may then be empty
  /// (nothing saved), and the checkpoint must be given.
  Particles* settled = nullptr;
  std::uint64_t stop_after_steps = 0;  ///< > 0: checkpoint and stop (Interrupted) after this
  double walltime_minutes = 0;         ///< > 0: checkpoint and stop before this wall time
  std::map<std::string, std::string> provenance;  ///< added to the layer (command line ...)
};

struct SpreadProgress {
  std::string phase;  ///< "settling" or "spreading"
  double time_s = 0, end_estimate_s = 0;
  std::uint64_t steps = 0;
  std::size_t particles = 0;
  double particle_steps_per_s = 0;
};

struct SpreadCallbacks {
  std::function<void(const SpreadProgress&)> progress;
  std::function<bool()> stop_requested;  ///< e.g. set by SIGINT; checked between step batches
};

struct SpreadResult {
  LayerMap layer;
  std::size_t initial = 0, in_bed = 0, in_heap = 0, lost = 0;
  std::uint64_t settle_steps = 0, spread_steps = 0;
  double settle_time_s = 0, spread_time_s = 0, dt_s = 0;
  double wall_s = 0, particle_steps_per_s = 0;
  bool heap_reused = false, settled = true, at_rest = true;
  std::size_t neighbour_builds = 0, plan_resplits = 0;
};

/// The particles of `c.initial_file` (lammps_data.hpp) in our frame: shifted so that the box's
/// lower corner is the origin (its lower z face the substrate); `c`'s width, bed length and count
/// become the box's and the file's. ConfigError naming both when a density differs from the
/// material's by more than 1e-6 relative.
Particles load_initial_state(SpreadConfig& c);

/// The particles of a settled heap file (`--heap`, /particles). With `config`: ConfigError naming
/// the first differing key when the heap was made with another configuration (as a run reusing
/// it would refuse).
Particles read_heap_file(const std::string& file, const SpreadConfig* config = nullptr);

/// The engine's settings from a resolved configuration: time step, skins, overlap limit.
SimulationSettings simulation_settings(const SpreadConfig& c);

/// Runs the scenario and writes the output HDF5 atomically:
///   /layers/<name>   the effective-depth map (NXdata, lib's layout) with the resolved config,
///                    seed, version and run counts in its provenance
///   /particles       final particle state (SI; attrs period_y_m, window_x0_m, window_x1_m)
///   /roller_forces   time_s, centre_x_m, force_{x,y,z}_n, torque_{x,y,z}_n_m (on the spreader)
///   /snapshots/NNNNN particle states at the snapshot times (when enabled; also .vtp + .pvd)
///   /run             attributes: counts, steps, times, throughput
/// Throws Interrupted after writing the checkpoint when stopped early.
SpreadResult run_spread(const SpreadConfig& config, const SpreadOptions& options,
                        const SpreadCallbacks& callbacks = {});

}  // namespace layerscope::dem

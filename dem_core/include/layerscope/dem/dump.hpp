#pragma once
/// Readers of particle positions from other DEM codes and from our own files, for ray casting:
/// - LAMMPS / LIGGGHTS text dumps ("ITEM:" headers; columns from the ATOMS header in any order;
///   x|xu|xs, y.., z..; radius or diameter; keyed by atom id; several snapshots per file; a file
///   series; gzip-compressed files are read transparently through zlib);
/// - CSV of x, y, z, r (header optional; r may be named radius, or diameter/d);
/// - layerscope HDF5 particle state (/particles/{x,y,z,radius} in m: spread outputs, settled
///   heaps, checkpoints).
/// Errors name the file and line (InputError).
#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "layerscope/dem/depth.hpp"

namespace layerscope::dem {

struct ParticleSnapshot {
  SphereSet spheres;  ///< metres, sorted by id when ids are known
  std::vector<std::int64_t> id;
  /// Velocities (m/s), empty when the file has none (dumps: vx vy vz columns, in units si, cgs
  /// or micro, whose velocity units are m/s, cm/s and µm/µs).
  std::vector<double> vx, vy, vz;
  std::vector<double> wx, wy, wz;  ///< angular velocities (rad/s; dumps: omegax ...), or empty
  bool has_box = false;
  std::array<double, 3> box_lo{}, box_hi{};  ///< metres
  std::array<bool, 3> periodic{};            ///< from the dump's boundary flags ("pp")
  std::optional<long long> timestep;
  std::optional<double> time_s;
  std::string source;                               ///< "file (timestep N)"
  std::string units;                                ///< length unit used ("si", "micro", "mm" ...)
  std::string format;                               ///< "lammps", "csv" or "layerscope-h5"
  std::optional<double> nominal_period_y_m;         ///< layerscope files: the simulation's period
  std::optional<std::array<double, 2>> window_x_m;  ///< layerscope files: the analysis window
};

/// Metres per unit for a length-unit name: m|si, cm|cgs, mm, um|µm|micro, nm|nano,
/// angstrom|real|metal. ConfigError for anything else.
double length_unit_m(const std::string& name);

/// Reads the snapshot with `timestep` (or, when empty, the largest timestep found) from one or
/// more LAMMPS/LIGGGHTS text dump files. Lengths are converted with the dump's "ITEM: UNITS"
/// when present; `units` must then agree with it, and is required when the dump has none.
ParticleSnapshot read_lammps_dump(const std::vector<std::string>& files,
                                  std::optional<long long> timestep,
                                  const std::optional<std::string>& units);

ParticleSnapshot read_particle_csv(const std::string& file, const std::string& units);

/// Reads a particle group: "particles" (spread outputs, heaps, checkpoints) or "snapshots/NNNNN".
ParticleSnapshot read_particle_h5(const std::string& file, const std::string& group = "particles");

/// The snapshots of a spread output: group path and time (s since the spreading began), in the
/// file's order; empty when it has none.
struct SnapshotEntry {
  std::string group;
  double time_s = 0;
};
std::vector<SnapshotEntry> list_snapshots(const std::string& file);

/// Picks the reader by content: HDF5 signature → layerscope HDF5; a first line starting with
/// "ITEM:" (after gunzip) → LAMMPS; otherwise CSV (which needs `units`).
ParticleSnapshot read_particles(const std::vector<std::string>& files,
                                std::optional<long long> timestep,
                                const std::optional<std::string>& units);

/// What the depth window of a particle snapshot is taken from (`dem depth`'s options).
struct DepthWindowRequest {
  double pixel_m = 15.5e-6;
  int subsample = 16;
  double window_m = 7e-3;           ///< central window length in x, when nothing else says
  std::vector<double> window_x_mm;  ///< [x0, x1] (mm): explicit window in x
  std::vector<double> y_range_mm;   ///< [y0, y1] (mm): explicit range in y
  std::string periodic = "auto";    ///< auto | yes | no: periodic in y
};

/// The depth grid of a snapshot. Extent in x: the explicit window, else the file's analysis
/// window (layerscope files), else `window_m` centred on the box (dumps) or on the particles'
/// extent. Extent in y: the explicit range, else the simulation's period (layerscope files),
/// else the box, else the particles' extent. Periodic in y: the dump's boundary flag or the
/// file's period when "auto". ConfigError naming the option for a malformed request.
DepthGridSpec resolve_depth_window(const ParticleSnapshot& snap, const DepthWindowRequest& request);

}  // namespace layerscope::dem

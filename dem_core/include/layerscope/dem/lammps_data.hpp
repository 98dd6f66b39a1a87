#pragma once
/// LAMMPS data files of `atom_style sphere`, read (`dem spread --initial`) and written
/// (`dem export-lammps`). The Atoms section holds `id type diameter density x y z [ix iy iz]`, the
/// optional Velocities section `id vx vy vz wx wy wz`. Data files do not state their units, so
/// the caller does: si (m, kg/m³, m/s, rad/s), cgs (cm, g/cm³, cm/s, rad/s) or micro (µm,
/// pg/µm³, µm/µs, rad/µs). Everything returned is SI.
#include <array>
#include <filesystem>
#include <string>

#include "layerscope/dem/particles.hpp"

namespace layerscope::dem {

struct LammpsState {
  Particles particles;  ///< SI; ids from the file; velocities and angular velocities (0 if absent)
  std::array<double, 3> box_lo{}, box_hi{};  ///< m
  bool has_velocities = false;
  std::string units;   ///< as given
  std::string source;  ///< the file
};

/// Reads a data file. InputError naming the file and line for: another atom style (the Atoms
/// section's "# style" comment or its field count), a missing Atoms section, a count differing
/// from the header's, duplicate ids, a non-positive diameter or density, a particle outside the
/// box (naming its id), a diameter larger than the box (the units are wrong), a triclinic box.
/// ConfigError for an unknown unit style.
LammpsState read_lammps_data(const std::string& file, const std::string& units);

/// A data file, or a LAMMPS dump (its last snapshot: id, x y z, radius or diameter, velocities and
/// angular velocities when present, its box; densities, which dumps lack, are `dump_density`).
LammpsState read_lammps_state(const std::string& file, const std::string& units,
                              double dump_density_kg_m3);

/// Writes `p` as a data file in SI units (atom type 1, densities from mass and radius, ids
/// shifted to start at 1 when any is below 1, as LAMMPS requires), atomically; `comment` becomes
/// its first line.
/// The text of such a data file (write_lammps_data's content).
std::string lammps_data_text(const Particles& p, const std::array<double, 3>& lo,
                             const std::array<double, 3>& hi, const std::string& comment);
void write_lammps_data(const std::filesystem::path& file, const Particles& p,
                       const std::array<double, 3>& box_lo, const std::array<double, 3>& box_hi,
                       const std::string& comment, bool force);

}  // namespace layerscope::dem

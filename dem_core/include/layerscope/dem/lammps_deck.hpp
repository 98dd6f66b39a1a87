#pragma once
/// A LAMMPS input deck of a spreading run (`dem export-lammps`): the same particles (a data
/// file), domain, gravity, time step, substrate, roller motion (a moving, rotating cylinder region
/// under `fix wall/gran/region`) and the closest granular model of Debian's LAMMPS (29 Sep 2021,
/// GRANULAR package): `pair_style granular` hooke + tsuji damping (its restitution chosen so that
/// Tsuji's α equals ours) + linear_history with the tangential damping ratio, rolling sds when
/// rolling is on, limit_damping for the tension cut-off. Every difference of physics is listed in
/// a comment block at the top of the deck (LammpsDeck::differences).
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "layerscope/dem/particles.hpp"
#include "layerscope/dem/spread.hpp"

namespace layerscope::dem {

struct LammpsDeckOptions {
  std::uint64_t steps = 0;                ///< 0: the traverse and rest_max_time after it
  std::uint64_t dump_every = 0;           ///< > 0: also dump every N steps (forces and torques too)
  std::string layerscope = "layerscope";  ///< the binary run.sh calls for `dem depth`
};

struct LammpsDeck {
  std::vector<std::string> differences;  ///< where LAMMPS's physics differs from ours
  std::uint64_t steps = 0;
  double dt_s = 0;
  std::string depth_command;  ///< the `dem depth` command that reads the final dump
};

/// Tsuji's damping fit α(e) = 1.2728 − 4.2783 e + 11.087 e² − 22.348 e³ + 27.467 e⁴ − 18.022 e⁵
/// + 4.8218 e⁶ (LAMMPS `damping tsuji`).
double tsuji_alpha(double e);
/// The restitution to give LAMMPS's tsuji damping so that its α equals our 2|ln e|/√(ln²e + π²)
/// (d = α √(m* k_N)): bisection on [0, 1], where α decreases from 1.2728 to 3e-4. ConfigError when
/// our α is above 1.2728 (e below about 0.07).
double tsuji_restitution_for(double restitution);

/// Writes DIR/in.lammps, DIR/particles.data and DIR/run.sh for `c` starting from `state` (SI,
/// our frame: substrate z = 0, periodic y in [0, width), heap at the start of the bed).
/// ConfigError for a configuration LAMMPS cannot express (a blade, viscous rolling, tsuji
/// out of range); OutputError for existing files without `force`.
LammpsDeck write_lammps_deck(const SpreadConfig& c, const Particles& state,
                             const std::filesystem::path& dir, const LammpsDeckOptions& options,
                             bool force);

}  // namespace layerscope::dem

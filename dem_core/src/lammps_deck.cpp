#include "layerscope/dem/lammps_deck.hpp"

#include <fmt/format.h>

#include <cmath>
#include <numbers>

#include "layerscope/dem/lammps_data.hpp"
#include "layerscope/error.hpp"
#include "layerscope/store.hpp"
#include "layerscope/version.hpp"
#include "spread_geometry.hpp"

namespace layerscope::dem {

namespace fs = std::filesystem;

double tsuji_alpha(double e) {
  return 1.2728 - 4.2783 * e + 11.087 * e * e - 22.348 * std::pow(e, 3) + 27.467 * std::pow(e, 4) -
         18.022 * std::pow(e, 5) + 4.8218 * std::pow(e, 6);
}

double tsuji_restitution_for(double restitution) {
  const double l = std::log(restitution);
  const double want =
      restitution >= 1.0
          ? 0.0
          : 2.0 * std::abs(l) / std::sqrt(l * l + std::numbers::pi * std::numbers::pi);
  if (!(restitution > 0) || want > tsuji_alpha(0.0)) {
    throw ConfigError(fmt::format(
        "contact.restitution = {}: its damping (α = {:.4g}) is beyond what LAMMPS's tsuji damping "
        "can give (α ≤ 1.2728, restitution ≥ about 0.07)",
        restitution, want));
  }
  double lo = 0.0, hi = 1.0;  // α(lo) ≥ want ≥ α(hi)
  if (want <= tsuji_alpha(1.0)) return 1.0;
  for (int k = 0; k < 200 && hi - lo > 1e-17; ++k) {
    const double mid = 0.5 * (lo + hi);
    (tsuji_alpha(mid) > want ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

namespace {

std::string g17(double v) {
  return fmt::format("{:.17g}", v);
}

/// The granular model's coefficients, the same for pairs and walls.
std::string granular_model(const ContactLaw& law, double tsuji_e, double gamma_r) {
  const auto lc = law.constants();
  std::string s =
      fmt::format("hooke {} {} tangential linear_history {} {} {} damping tsuji", g17(lc.k_n),
                  g17(tsuji_e), g17(lc.k_t), g17(lc.damping_ratio_t), g17(lc.mu_t));
  if (lc.rolling == RollingKind::coulomb)
    s += fmt::format(" rolling sds {} {} {}", g17(lc.k_r), g17(gamma_r), g17(lc.mu_r));
  if (lc.tension_cutoff) s += " limit_damping";
  return s;
}

std::vector<std::string> differences(const SpreadConfig& c, double gamma_r) {
  std::vector<std::string> d;
  const auto& t = c.law.tangential;
  d.push_back("the roller is LAMMPS's exact cylinder; ours has " + std::to_string(c.facets) +
              " flat facets (contact points and normals differ by up to the facets' sagitta)");
  if (!t.history_always) {
    d.push_back(
        "tangential history: LAMMPS's linear_history grows the spring by v_t dt every step; ours "
        "only after a sticking step (contact.tangential_history = \"sticking\")");
  }
  if (c.law.lever_arm == LeverArm::contact_point) {
    d.push_back(
        "lever arm: LAMMPS uses the radius for the contact velocity (and a wall's torque); ours "
        "the contact point R - delta/2 (contact.lever_arm = \"contact_point\")");
  }
  d.push_back(
      "setup: LAMMPS's first force evaluation does not grow the history springs (ours does "
      "unless tangential_history = \"always\")");
  if (std::holds_alternative<RollingCoulomb>(c.law.rolling)) {
    d.push_back(fmt::format(
        "rolling: LAMMPS's sds uses R* = R_i R_j/(R_i + R_j) and a fixed damping {:.6g} N s/m "
        "(ours at the median pair mass); ours the contact radii and d_N = alpha sqrt(m* k_N)",
        gamma_r));
  }
  if (c.surface_energy_mj_m2 > 0) {
    d.push_back(fmt::format(
        "cohesion: gamma = {} mJ/m^2 is NOT in the deck: LAMMPS 29Sep2021's pair granular takes "
        "one "
        "normal model per pair (hooke or dmt, not both), and its dmt is Hertzian with pull-off "
        "only while touching; ours adds the van der Waals-DMT force up to the cut-off gap",
        c.surface_energy_mj_m2));
  }
  d.push_back(
      "lost particles: LAMMPS deletes atoms leaving the fixed x/z box at its reneighbourings "
      "(thermo_modify lost ignore); ours every force sample");
  d.push_back(
      "the run ends after a fixed number of steps (the traverse and run.rest_max_time_ms after "
      "it); ours ends earlier once the bed is at rest");
  return d;
}

}  // namespace

LammpsDeck write_lammps_deck(const SpreadConfig& c, const Particles& state, const fs::path& dir,
                             const LammpsDeckOptions& o, bool force) {
  if (c.spreader != "roller") {
    throw ConfigError(
        "dem export-lammps: only a roller spreader is exported (a blade has no "
        "LAMMPS region of its shape here)");
  }
  if (std::holds_alternative<RollingViscous>(c.law.rolling)) {
    throw ConfigError(
        "dem export-lammps: viscous rolling has no LAMMPS counterpart; use "
        "contact.rolling_model = \"coulomb\" or \"none\"");
  }
  const double tsuji_e = tsuji_restitution_for(c.law.normal.restitution);
  const Geometry g = spreader_geometry(c, heap_extent(state));
  const Roller& ro = g.roller;
  // The median particle's pair mass, for the rolling damping LAMMPS takes as one number.
  std::vector<double> m(state.mass);
  std::nth_element(m.begin(), m.begin() + static_cast<long>(m.size() / 2), m.end());
  const double m_eff = 0.5 * m[m.size() / 2];
  const double gamma_r = c.law.normal.damping(m_eff);

  LammpsDeck deck;
  deck.dt_s = c.time_step_s();
  const double t_stop = ro.stop_time_s();
  deck.steps =
      o.steps > 0 ? o.steps
                  : static_cast<std::uint64_t>(std::ceil((t_stop + c.rest_max_time_s) / deck.dt_s));
  deck.differences = differences(c, gamma_r);

  const std::array<double, 3> lo{g.x_lost_lo, 0.0, g.z_lost_lo},
      hi{g.x_lost_hi, c.width_m, g.z_lost_hi};
  for (std::size_t i = 0; i < state.size(); ++i) {
    if (state.x[i] < lo[0] || state.x[i] > hi[0] || state.z[i] < lo[2] || state.z[i] > hi[2]) {
      throw ConfigError(
          fmt::format("dem export-lammps: particle {} at x = {:.6g} m, z = {:.6g} m "
                      "is outside the domain box",
                      state.id[i], state.x[i], state.z[i]));
    }
  }
  Particles wrapped = state;  // y in [0, width): LAMMPS wants atoms inside the periodic box
  for (auto& y : wrapped.y)
    y -= c.width_m * std::floor(y / c.width_m);
  const std::string data =
      lammps_data_text(wrapped, lo, hi,
                       fmt::format("layerscope {} ({}): {} particles, SI units", kVersion,
                                   kGitRevision, state.size()));

  const std::string model = granular_model(c.law, tsuji_e, gamma_r);
  std::string in = "# LAMMPS input deck written by layerscope dem export-lammps (";
  in += fmt::format("{} {}), units si.\n", kVersion, kGitRevision);
  in +=
      "# Run: mpirun -np 2 lmp -in in.lammps   (run.sh does this, then reads the layer back)\n#\n";
  in += "# Where LAMMPS's physics differs from layerscope's:\n";
  for (const auto& d : deck.differences)
    in += "#  - " + d + "\n";
  in += fmt::format(
      "#\n# tsuji damping: restitution {} gives Tsuji's alpha = {} = 2|ln e|/sqrt(ln^2 e + pi^2) "
      "of "
      "our e = {}\n\n",
      g17(tsuji_e), g17(tsuji_alpha(tsuji_e)), c.law.normal.restitution);
  in += "units si\natom_style sphere\natom_modify map array\nboundary f p f\n";
  in += "comm_modify vel yes\nnewton off\n";
  in += "read_data particles.data\n\n";
  in += fmt::format("pair_style granular\npair_coeff * * {}\n\n", model);
  in += fmt::format("timestep {}\n", g17(deck.dt_s));
  in +=
      fmt::format("neighbor {} bin\nneigh_modify delay 0 every 1 check yes\n\n", g17(2 * c.skin_m));
  in += "fix gravity all gravity 9.81 vector 0 0 -1\nfix integrate all nve/sphere\n";
  in += fmt::format("fix substrate all wall/gran granular {} zplane 0.0 NULL\n\n", model);
  // The roller: centre x(t) = x0 + v min(t, t_stop), angle ω min(t, t_stop) (radians) about +y.
  in += fmt::format("variable tstop equal {}\n", g17(std::isfinite(t_stop) ? t_stop : 1e30));
  // min(t, t_stop) with LAMMPS's comparison operators (its min() is a reduction).
  in += "variable tmin equal \"time*(time<v_tstop)+v_tstop*(time>=v_tstop)\"\n";
  in += fmt::format("variable rx equal {}*v_tmin\n", g17(ro.traverse_m_s));
  in += fmt::format("variable rtheta equal {}*v_tmin\n", g17(ro.omega_rad_s));
  in += fmt::format(
      "region roller cylinder y {} {} {} INF INF side out move v_rx NULL NULL rotate v_rtheta {} 0 "
      "{} 0 1 0 units box\n",
      g17(ro.centre_x0_m), g17(ro.centre_z_m), g17(ro.radius_m), g17(ro.centre_x0_m),
      g17(ro.centre_z_m));
  in += fmt::format("fix roller all wall/gran/region granular {} region roller\n\n", model);
  in += "thermo 1000\nthermo_modify lost ignore norm no\n";
  if (o.dump_every > 0) {
    in += fmt::format(
        "dump steps all custom {} steps.dump id x y z radius vx vy vz omegax omegay omegaz fx fy "
        "fz tqx tqy tqz\ndump_modify steps units yes format float %.17g sort id\n",
        o.dump_every);
  }
  in += fmt::format("run {}\n", deck.steps);
  in +=
      "write_dump all custom final.dump id x y z radius vx vy vz omegax omegay omegaz modify "
      "units yes format float %.17g sort id\n";

  const double x0 = c.window_x_m ? (*c.window_x_m)[0] : 0.5 * (c.bed_length_m - c.window_m);
  const double x1 = c.window_x_m ? (*c.window_x_m)[1] : x0 + c.window_m;
  deck.depth_command = fmt::format(
      "{} dem depth final.dump -o lammps_layer.h5 --window-x-mm {:.9g},{:.9g} --y-range-mm "
      "0,{:.9g} "
      "--periodic-y yes --pixel-um {:.9g} --subsample {} --nominal-um {:.9g} --name lammps --force",
      o.layerscope, x0 * 1e3, x1 * 1e3, c.width_m * 1e3, c.pixel_m * 1e6, c.subsample,
      c.gap_m * 1e6);
  std::string sh = "#!/bin/sh\n# Runs the deck with Debian's LAMMPS and reads its layer back.\n";
  sh += "# NP (default 2): MPI ranks; LAYERSCOPE: the layerscope binary.\nset -e\n";
  sh += "cd \"$(dirname \"$0\")\"\n";
  sh +=
      "mpirun --allow-run-as-root --oversubscribe -np \"${NP:-2}\" lmp -in in.lammps -log "
      "log.lammps "
      "-screen none\n";
  sh += deck.depth_command.replace(0, o.layerscope.size(),
                                   "\"${LAYERSCOPE:-" + o.layerscope + "}\"") +
        "\n";
  // The three files together or none of them, in a directory made for them when it is new (and
  // removed again if they cannot be written).
  const bool made = !fs::exists(dir) && fs::create_directories(dir);
  const auto text = [](const std::string& t) {
    return [t](const fs::path& tmp) { write_text_file(tmp, t); };
  };
  try {
    write_files_together(
        {{dir / "particles.data", text(data)},
         {dir / "in.lammps", text(in)},
         {dir / "run.sh",
          [&sh](const fs::path& tmp) {
            write_text_file(tmp, sh);
            fs::permissions(tmp, fs::perms::owner_exec | fs::perms::group_exec |
                                     fs::perms::others_exec, fs::perm_options::add);
          }}},
        force);
  } catch (...) {
    std::error_code ec;
    if (made) fs::remove(dir, ec);  // (only when empty)
    throw;
  }
  return deck;
}

}  // namespace layerscope::dem

#include "layerscope/dem/lammps_data.hpp"

#include <fmt/format.h>

#include <cmath>
#include <numbers>
#include <unordered_map>

#include "layerscope/dem/dump.hpp"
#include "layerscope/error.hpp"
#include "layerscope/store.hpp"
#include "text_reader.hpp"

namespace layerscope::dem {
namespace {

/// SI per unit of a LAMMPS unit style: length, density, velocity, angular velocity.
struct UnitScale {
  double length, density, velocity, omega;
};
UnitScale unit_scale(const std::string& units) {
  if (units == "si") return {1.0, 1.0, 1.0, 1.0};
  if (units == "cgs") return {1e-2, 1e3, 1e-2, 1.0};
  if (units == "micro") return {1e-6, 1e3, 1.0, 1e6};
  throw ConfigError(fmt::format(
      "LAMMPS data units '{}': expected si, cgs or micro (the styles with SI-like granular units)",
      units));
}

std::string strip_comment(const std::string& line, std::string* comment = nullptr) {
  const auto hash = line.find('#');
  if (comment) *comment = hash == std::string::npos ? "" : trim(line.substr(hash + 1));
  return trim(hash == std::string::npos ? line : line.substr(0, hash));
}

struct AtomRow {
  std::int64_t id;
  double diameter, density, x, y, z;
  long line;
};
struct VelocityRow {
  double v[6];
};

/// The header: counts and box; stops at the first section keyword (returned in `section`).
struct Header {
  long long atoms = -1;
  std::array<double, 3> lo{}, hi{};
  bool box[3] = {false, false, false};
};

bool is_section(const std::string& word) {
  static const char* known[] = {"Atoms",     "Velocities", "Masses",     "Bonds", "Angles",
                                "Dihedrals", "Impropers",  "Ellipsoids", "Lines", "Triangles",
                                "Bodies",    "Pair",       "PairIJ",     "Bond",  "Angle"};
  for (const char* k : known)
    if (word == k) return true;
  return false;
}

}  // namespace

LammpsState read_lammps_data(const std::string& file, const std::string& units) {
  const UnitScale u = unit_scale(units);
  LineReader in(file);
  std::string line;
  if (!in.next(line)) throw InputError(fmt::format("{}: empty file", file));  // title line
  Header h;
  std::string section, style;
  while (in.next(line)) {
    std::string comment;
    const std::string body = strip_comment(line, &comment);
    if (body.empty()) continue;
    const auto f = split(body);
    if (is_section(std::string(f[0]))) {
      section = std::string(f[0]);
      style = comment;
      break;
    }
    if (f.size() == 2 && f[1] == "atoms") {
      h.atoms = whole_number(f[0], in, "the atom count", 1, 20e6);
    } else if (f.size() == 4 && f[2].size() == 3 && f[3].size() == 3 && f[2][1] == 'l' &&
               f[3][1] == 'h' && f[2][0] == f[3][0] && (f[2][0] >= 'x' && f[2][0] <= 'z')) {
      const int a = f[2][0] - 'x';
      h.lo[static_cast<std::size_t>(a)] = number(f[0], in, "the box") * u.length;
      h.hi[static_cast<std::size_t>(a)] = number(f[1], in, "the box") * u.length;
      h.box[a] = true;
      if (!(h.hi[static_cast<std::size_t>(a)] > h.lo[static_cast<std::size_t>(a)])) {
        throw InputError(fmt::format("{}:{}: empty box along {}", file, in.line_number(), f[2][0]));
      }
    } else if (f.size() == 6 && f[3] == "xy") {
      throw InputError(
          fmt::format("{}:{}: a triclinic box is not supported", file, in.line_number()));
    }
    // Other header lines (atom types, bonds ...) are counts this reader does not need.
  }
  if (h.atoms < 0) throw InputError(fmt::format("{}: no 'N atoms' line in the header", file));
  if (!h.box[0] || !h.box[1] || !h.box[2]) {
    throw InputError(fmt::format("{}: the header lacks xlo xhi, ylo yhi or zlo zhi", file));
  }
  std::vector<AtomRow> atoms;
  std::unordered_map<std::int64_t, std::size_t> index;
  std::vector<VelocityRow> vel;
  std::vector<char> has_vel;
  bool saw_atoms = false, saw_velocities = false;
  while (!section.empty()) {
    if (section != "Atoms" && section != "Velocities" && section != "Masses") {
      throw InputError(fmt::format("{}:{}: section '{}' is not part of an atom_style sphere file",
                                   file, in.line_number(), section));
    }
    if (section == "Atoms") {
      if (!style.empty() && style != "sphere") {
        throw InputError(
            fmt::format("{}:{}: atom style '{}': layerscope reads atom_style sphere data files",
                        file, in.line_number(), style));
      }
      saw_atoms = true;
    }
    if (section == "Velocities") {
      saw_velocities = true;
      vel.assign(atoms.size(), {});
      has_vel.assign(atoms.size(), 0);
    }
    const std::string current = section;
    section.clear();
    while (in.next(line)) {
      std::string comment;
      const std::string body = strip_comment(line, &comment);
      if (body.empty()) continue;
      const auto f = split(body);
      if (f.size() == 1 && is_section(std::string(f[0]))) {
        section = std::string(f[0]);
        style = comment;
        break;
      }
      if (current == "Masses") continue;
      if (current == "Atoms") {
        if (f.size() != 7 && f.size() != 10) {
          throw InputError(fmt::format(
              "{}:{}: {} fields; atom_style sphere lines are 'id type diameter density x y z "
              "[ix iy iz]' (7 or 10 fields)",
              file, in.line_number(), f.size()));
        }
        if (static_cast<long long>(atoms.size()) >= h.atoms) {
          throw InputError(fmt::format("{}:{}: more Atoms lines than the header's {} atoms", file,
                                       in.line_number(), h.atoms));
        }
        AtomRow a{whole_number(f[0], in, "id"),
                  number(f[2], in, "diameter"),
                  number(f[3], in, "density"),
                  number(f[4], in, "x"),
                  number(f[5], in, "y"),
                  number(f[6], in, "z"),
                  in.line_number()};
        if (!index.emplace(a.id, atoms.size()).second) {
          throw InputError(fmt::format("{}:{}: atom id {} appears twice (first on line {})", file,
                                       in.line_number(), a.id, atoms[index[a.id]].line));
        }
        if (!(a.diameter > 0) || !(a.density > 0)) {
          throw InputError(
              fmt::format("{}:{}: atom {} has diameter {} and density {}; both must "
                          "be positive (a granular sphere)",
                          file, in.line_number(), a.id, f[2], f[3]));
        }
        atoms.push_back(a);
      } else {  // Velocities
        if (f.size() != 7) {
          throw InputError(
              fmt::format("{}:{}: {} fields; sphere Velocities lines are 'id vx vy vz wx wy wz'",
                          file, in.line_number(), f.size()));
        }
        const auto id = static_cast<std::int64_t>(whole_number(f[0], in, "id"));
        const auto it = index.find(id);
        if (it == index.end()) {
          throw InputError(fmt::format("{}:{}: velocity of atom {}, which the Atoms section lacks",
                                       file, in.line_number(), id));
        }
        if (has_vel[it->second]) {
          throw InputError(
              fmt::format("{}:{}: atom {} has two velocity lines", file, in.line_number(), id));
        }
        has_vel[it->second] = 1;
        static const char* names[6] = {"vx", "vy", "vz", "wx", "wy", "wz"};
        for (int k = 0; k < 6; ++k)
          vel[it->second].v[k] = number(f[static_cast<std::size_t>(k + 1)], in, names[k]);
      }
    }
  }
  if (!saw_atoms) throw InputError(fmt::format("{}: no Atoms section", file));
  if (static_cast<long long>(atoms.size()) != h.atoms) {
    throw InputError(fmt::format("{}: the header says {} atoms, the Atoms section holds {}", file,
                                 h.atoms, atoms.size()));
  }
  LammpsState s;
  s.box_lo = h.lo, s.box_hi = h.hi;
  s.units = units;
  s.source = file;
  s.has_velocities = saw_velocities;
  const double extent = std::min({h.hi[0] - h.lo[0], h.hi[1] - h.lo[1], h.hi[2] - h.lo[2]});
  for (std::size_t k = 0; k < atoms.size(); ++k) {
    const AtomRow& a = atoms[k];
    const double r = 0.5 * a.diameter * u.length;
    const Vec3 p{a.x * u.length, a.y * u.length, a.z * u.length};
    if (2 * r > extent) {
      throw InputError(fmt::format(
          "{}:{}: atom {} has a diameter of {:.6g} m, more than the box's smallest extent "
          "{:.6g} m: are the units ({}) right?",
          file, a.line, a.id, 2 * r, extent, units));
    }
    for (std::size_t d = 0; d < 3; ++d) {
      const double c = d == 0 ? p.x : d == 1 ? p.y : p.z;
      if (c < h.lo[d] || c > h.hi[d]) {
        throw InputError(
            fmt::format("{}:{}: atom {} is outside the box ({} = {:.9g} m, box {:.9g} "
                        "to {:.9g} m)",
                        file, a.line, a.id, "xyz"[d], c, h.lo[d], h.hi[d]));
      }
    }
    if (saw_velocities && !has_vel[k]) {
      throw InputError(
          fmt::format("{}: atom {} has no line in the Velocities section", file, a.id));
    }
    const Vec3 v =
        saw_velocities ? Vec3{vel[k].v[0], vel[k].v[1], vel[k].v[2]} * u.velocity : Vec3{};
    s.particles.add(p, r, a.density * u.density, v);
    s.particles.id.back() = a.id;
    if (saw_velocities) {
      s.particles.wx.back() = vel[k].v[3] * u.omega;
      s.particles.wy.back() = vel[k].v[4] * u.omega;
      s.particles.wz.back() = vel[k].v[5] * u.omega;
    }
  }
  return s;
}

LammpsState read_lammps_state(const std::string& file, const std::string& units,
                              double dump_density_kg_m3) {
  std::string first;
  {
    LineReader in(file);
    std::string line;
    while (in.next(line) && (first = trim(line)).empty()) {
    }
  }
  if (first.rfind("ITEM:", 0) != 0) return read_lammps_data(file, units);
  const ParticleSnapshot snap = read_lammps_dump({file}, std::nullopt, units);
  LammpsState s;
  s.box_lo = snap.box_lo, s.box_hi = snap.box_hi;
  s.units = snap.units;
  s.source = snap.source;
  s.has_velocities = !snap.vx.empty();
  for (std::size_t i = 0; i < snap.spheres.size(); ++i) {
    const Vec3 p{snap.spheres.x[i], snap.spheres.y[i], snap.spheres.z[i]};
    for (std::size_t d = 0; d < 3; ++d) {
      const double c = d == 0 ? p.x : d == 1 ? p.y : p.z;
      if (c < s.box_lo[d] || c > s.box_hi[d]) {
        throw InputError(fmt::format("{}: atom {} is outside the box ({} = {:.9g} m)", s.source,
                                     snap.id[i], "xyz"[d], c));
      }
    }
    const Vec3 v = s.has_velocities ? Vec3{snap.vx[i], snap.vy[i], snap.vz[i]} : Vec3{};
    s.particles.add(p, snap.spheres.r[i], dump_density_kg_m3, v);
    s.particles.id.back() = snap.id[i];
    if (!snap.wx.empty()) {
      s.particles.wx.back() = snap.wx[i], s.particles.wy.back() = snap.wy[i],
      s.particles.wz.back() = snap.wz[i];
    }
  }
  return s;
}

std::string lammps_data_text(const Particles& p, const std::array<double, 3>& lo,
                             const std::array<double, 3>& hi, const std::string& comment) {
  std::string out = comment + "\n\n";
  out += fmt::format("{} atoms\n1 atom types\n\n", p.size());
  for (int a = 0; a < 3; ++a)
    out += fmt::format("{:.17g} {:.17g} {}lo {}hi\n", lo[static_cast<std::size_t>(a)],
                       hi[static_cast<std::size_t>(a)], "xyz"[a], "xyz"[a]);
  // LAMMPS ids start at 1: ours (from 0) are shifted when any is below 1.
  std::int64_t shift = 0;
  for (const auto id : p.id)
    shift = std::max(shift, 1 - id);
  out += "\nAtoms # sphere\n\n";
  for (std::size_t i = 0; i < p.size(); ++i) {
    const double r = p.radius[i];
    const double rho = p.mass[i] / (4.0 / 3.0 * std::numbers::pi * r * r * r);
    out += fmt::format("{} 1 {:.17g} {:.17g} {:.17g} {:.17g} {:.17g}\n", p.id[i] + shift, 2 * r,
                       rho, p.x[i], p.y[i], p.z[i]);
  }
  out += "\nVelocities\n\n";
  for (std::size_t i = 0; i < p.size(); ++i) {
    out += fmt::format("{} {:.17g} {:.17g} {:.17g} {:.17g} {:.17g} {:.17g}\n", p.id[i] + shift,
                       p.vx[i], p.vy[i], p.vz[i], p.wx[i], p.wy[i], p.wz[i]);
  }
  return out;
}

void write_lammps_data(const std::filesystem::path& file, const Particles& p,
                       const std::array<double, 3>& lo, const std::array<double, 3>& hi,
                       const std::string& comment, bool force) {
  write_text_atomically(file, force, lammps_data_text(p, lo, hi, comment));
}

}  // namespace layerscope::dem

// Particle readers for `dem depth` (LAMMPS/LIGGGHTS dumps, CSV, layerscope HDF5).
#include "layerscope/dem/dump.hpp"

#include <fmt/format.h>
#include <hdf5.h>
#include <zlib.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <map>
#include <numeric>

#include "layerscope/error.hpp"
#include "layerscope/h5_util.hpp"
#include "text_reader.hpp"

namespace layerscope::dem {

namespace {

struct Columns {
  int id = -1, x = -1, y = -1, z = -1, r = -1;
  int v[3] = {-1, -1, -1};  // vx vy vz, when dumped
  int w[3] = {-1, -1, -1};  // omegax omegay omegaz, when dumped
  char xkind = 'x';         // 'x' plain/unwrapped, 's' scaled
  bool diameter = false;
  std::size_t count = 0;
};

Columns atom_columns(const std::vector<std::string_view>& names, const LineReader& in) {
  Columns c;
  c.count = names.size();
  char kinds[3] = {0, 0, 0};
  for (std::size_t k = 0; k < names.size(); ++k) {
    const auto n = names[k];
    const int col = static_cast<int>(k);
    if (n == "id") c.id = col;
    for (int a = 0; a < 3; ++a) {
      const char axis = "xyz"[a];
      int* slot = a == 0 ? &c.x : a == 1 ? &c.y : &c.z;
      const std::string plain(1, axis), unwrapped = plain + "u", scaled = plain + "s",
                                        scaled_unwrapped = plain + "su";
      if (n == plain || n == unwrapped) *slot = col, kinds[a] = 'x';
      if (n == scaled || n == scaled_unwrapped) *slot = col, kinds[a] = 's';
    }
    if (n == "radius") c.r = col, c.diameter = false;
    if (n == "diameter") c.r = col, c.diameter = true;
    if (n == "vx") c.v[0] = col;
    if (n == "vy") c.v[1] = col;
    if (n == "vz") c.v[2] = col;
    if (n == "omegax") c.w[0] = col;
    if (n == "omegay") c.w[1] = col;
    if (n == "omegaz") c.w[2] = col;
  }
  if (c.x < 0 || c.y < 0 || c.z < 0) {
    throw InputError(fmt::format("{}:{}: ATOMS header lacks x, y or z (or xs/xu ...) columns",
                                 in.path(), in.line_number()));
  }
  if (c.r < 0) {
    throw InputError(
        fmt::format("{}:{}: ATOMS header has neither 'radius' nor 'diameter' (dump them, e.g. "
                    "'dump d all custom N file id x y z radius')",
                    in.path(), in.line_number()));
  }
  if (kinds[0] != kinds[1] || kinds[1] != kinds[2]) {
    throw InputError(
        fmt::format("{}:{}: mixed scaled and unscaled coordinates", in.path(), in.line_number()));
  }
  c.xkind = kinds[0] == 's' ? 's' : 'x';
  return c;
}

std::string lammps_unit_name(const std::string& style) {
  if (style == "si") return "si";
  if (style == "cgs") return "cgs";
  if (style == "micro") return "micro";
  if (style == "nano") return "nano";
  if (style == "real" || style == "metal") return "angstrom";
  return {};
}

/// m/s per velocity unit of a LAMMPS units style (si m/s, cgs cm/s, micro µm/µs); 0 when the
/// style's velocity unit is not one of those.
double lammps_velocity_m_s(const std::string& style) {
  if (style == "si") return 1.0;
  if (style == "cgs") return 0.01;
  if (style == "micro") return 1.0;
  return 0.0;
}

struct RawSnapshot {
  long long timestep = 0;
  std::optional<double> time;
  std::string units;  // LAMMPS style, if given
  std::array<double, 3> lo{}, hi{};
  std::array<bool, 3> periodic{};
  std::vector<std::int64_t> id;
  std::vector<double> x, y, z, r;
  std::vector<double> vx, vy, vz;  // when every snapshot column vx vy vz is dumped
  std::vector<double> wx, wy, wz;  // omegax omegay omegaz, likewise
  std::string where;
};

}  // namespace

double length_unit_m(const std::string& name) {
  static const std::map<std::string, double> units = {
      {"m", 1.0},          {"si", 1.0},     {"cm", 1e-2},    {"cgs", 1e-2}, {"mm", 1e-3},
      {"um", 1e-6},        {"µm", 1e-6},    {"micro", 1e-6}, {"nm", 1e-9},  {"nano", 1e-9},
      {"angstrom", 1e-10}, {"real", 1e-10}, {"metal", 1e-10}};
  if (auto it = units.find(name); it != units.end()) return it->second;
  throw ConfigError(fmt::format(
      "unknown length unit '{}'; expected m, si, cm, cgs, mm, um, micro, nm, nano, angstrom, "
      "real or metal",
      name));
}

ParticleSnapshot read_lammps_dump(const std::vector<std::string>& files,
                                  std::optional<long long> timestep,
                                  const std::optional<std::string>& units) {
  if (files.empty()) throw ConfigError("dem depth: no dump file given");
  std::optional<RawSnapshot> best;
  std::vector<long long> seen;
  for (const auto& file : files) {
    LineReader in(file);
    std::string line;
    RawSnapshot cur;
    bool have_ts = false;
    std::size_t natoms = 0;
    bool have_natoms = false;
    std::string pending_units;
    std::optional<double> pending_time;
    while (in.next(line)) {
      if (trim(line).empty()) continue;
      if (line.rfind("ITEM:", 0) != 0) {
        throw InputError(fmt::format("{}:{}: expected an 'ITEM:' line, found '{}'", file,
                                     in.line_number(), line.substr(0, 60)));
      }
      const std::string item = trim(line.substr(5));
      auto next_line = [&](const char* what) {
        if (!in.next(line)) {
          throw InputError(
              fmt::format("{}:{}: file ends inside ITEM: {}", file, in.line_number(), what));
        }
        return line;
      };
      if (item == "UNITS") {
        pending_units = trim(next_line("UNITS"));
      } else if (item == "TIME") {
        pending_time = number(trim(next_line("TIME")), in, "TIME");
      } else if (item == "TIMESTEP") {
        cur = RawSnapshot{};
        cur.timestep = whole_number(trim(next_line("TIMESTEP")), in, "TIMESTEP");
        cur.units = pending_units;
        cur.time = pending_time;
        pending_units.clear(), pending_time.reset();
        cur.where = fmt::format("{} (timestep {})", file, cur.timestep);
        have_ts = true;
        have_natoms = false;
      } else if (item == "NUMBER OF ATOMS") {
        natoms = static_cast<std::size_t>(
            whole_number(trim(next_line("NUMBER OF ATOMS")), in, "NUMBER OF ATOMS", 0, 20e6));
        have_natoms = true;
      } else if (item.rfind("BOX BOUNDS", 0) == 0) {
        const auto flags = split(std::string_view(item).substr(10));
        if (!flags.empty() && (flags[0] == "xy" || flags[0] == "abc")) {
          throw InputError(
              fmt::format("{}:{}: triclinic boxes are not supported", file, in.line_number()));
        }
        for (int a = 0; a < 3; ++a) {
          const std::string bounds = next_line("BOX BOUNDS");
          const auto f = split(bounds);
          if (f.size() < 2) {
            throw InputError(fmt::format("{}:{}: expected 'lo hi'", file, in.line_number()));
          }
          cur.lo[static_cast<std::size_t>(a)] = number(f[0], in, "box lo");
          cur.hi[static_cast<std::size_t>(a)] = number(f[1], in, "box hi");
          cur.periodic[static_cast<std::size_t>(a)] =
              flags.size() == 3 && flags[static_cast<std::size_t>(a)] == "pp";
        }
      } else if (item.rfind("ATOMS", 0) == 0) {
        if (!have_ts || !have_natoms) {
          throw InputError(fmt::format("{}:{}: ITEM: ATOMS before TIMESTEP and NUMBER OF ATOMS",
                                       file, in.line_number()));
        }
        const auto names = split(std::string_view(item).substr(5));
        const Columns c = atom_columns(names, in);
        const std::string header_line = line;
        const bool want = !timestep || *timestep == cur.timestep;
        seen.push_back(cur.timestep);
        for (std::size_t k = 0; k < natoms; ++k) {
          if (!in.next(line)) {
            throw InputError(fmt::format("{}:{}: file ends after {} of {} atoms (timestep {})",
                                         file, in.line_number(), k, natoms, cur.timestep));
          }
          if (!want) continue;
          const auto f = split(line);
          if (f.size() != c.count) {
            throw InputError(fmt::format("{}:{}: {} columns, the ATOMS header names {}", file,
                                         in.line_number(), f.size(), c.count));
          }
          double v[4] = {number(f[static_cast<std::size_t>(c.x)], in, "x"),
                         number(f[static_cast<std::size_t>(c.y)], in, "y"),
                         number(f[static_cast<std::size_t>(c.z)], in, "z"),
                         number(f[static_cast<std::size_t>(c.r)], in, "radius")};
          if (c.xkind == 's') {
            for (std::size_t a = 0; a < 3; ++a)
              v[a] = cur.lo[a] + v[a] * (cur.hi[a] - cur.lo[a]);
          }
          if (c.diameter) v[3] *= 0.5;
          if (!(v[3] > 0)) {
            throw InputError(
                fmt::format("{}:{}: radius {} is not positive", file, in.line_number(), v[3]));
          }
          cur.x.push_back(v[0]), cur.y.push_back(v[1]), cur.z.push_back(v[2]),
              cur.r.push_back(v[3]);
          if (c.v[0] >= 0 && c.v[1] >= 0 && c.v[2] >= 0) {
            cur.vx.push_back(number(f[static_cast<std::size_t>(c.v[0])], in, "vx"));
            cur.vy.push_back(number(f[static_cast<std::size_t>(c.v[1])], in, "vy"));
            cur.vz.push_back(number(f[static_cast<std::size_t>(c.v[2])], in, "vz"));
          }
          if (c.w[0] >= 0 && c.w[1] >= 0 && c.w[2] >= 0) {
            cur.wx.push_back(number(f[static_cast<std::size_t>(c.w[0])], in, "omegax"));
            cur.wy.push_back(number(f[static_cast<std::size_t>(c.w[1])], in, "omegay"));
            cur.wz.push_back(number(f[static_cast<std::size_t>(c.w[2])], in, "omegaz"));
          }
          cur.id.push_back(c.id >= 0 ? whole_number(f[static_cast<std::size_t>(c.id)], in, "id")
                                     : static_cast<std::int64_t>(k + 1));
        }
        if (want && (!best || cur.timestep >= best->timestep)) best = std::move(cur);
        cur = RawSnapshot{};
        have_ts = false;
      } else {
        // Other items (e.g. LIGGGHTS mesh dumps) are not particle data.
        throw InputError(
            fmt::format("{}:{}: unsupported item 'ITEM: {}'", file, in.line_number(), item));
      }
    }
  }
  if (!best) {
    if (timestep) {
      std::string list;
      for (std::size_t k = 0; k < seen.size() && k < 20; ++k)
        list += fmt::format("{}{}", k ? ", " : "", seen[k]);
      throw InputError(fmt::format("no snapshot with timestep {} in the dump (found: {})",
                                   *timestep, list.empty() ? "none" : list));
    }
    throw InputError(fmt::format("{}: no ITEM: ATOMS snapshot found", files.front()));
  }
  // Units: the dump's own, unless absent (then --units is required).
  std::string unit;
  if (!best->units.empty()) {
    unit = lammps_unit_name(best->units);
    if (unit.empty()) {
      throw InputError(fmt::format("{}: units style '{}' has no length unit layerscope knows",
                                   best->where, best->units));
    }
    if (units && length_unit_m(*units) != length_unit_m(unit)) {
      throw ConfigError(fmt::format("--units {} contradicts the dump's 'ITEM: UNITS {}' ({})",
                                    *units, best->units, best->where));
    }
  } else if (units) {
    unit = *units;
  } else {
    throw ConfigError(fmt::format(
        "{}: the dump has no 'ITEM: UNITS' (LAMMPS: dump_modify ... units yes); give --units "
        "(si, micro, mm, ...)",
        best->where));
  }
  const double s = length_unit_m(unit);
  // Sort by atom id (dumps list atoms in processor order).
  std::vector<std::size_t> order(best->id.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t a, std::size_t b) { return best->id[a] < best->id[b]; });
  ParticleSnapshot out;
  const double vs = lammps_velocity_m_s(best->units.empty() ? unit : best->units);
  const bool velocities = best->vx.size() == best->x.size() && vs > 0;
  // Angular velocity: rad per time unit (s for si and cgs, µs for micro).
  const double ws = vs > 0 ? vs / s : 0.0;
  const bool omegas = best->wx.size() == best->x.size() && ws > 0;
  for (std::size_t k : order) {
    out.spheres.add(best->x[k] * s, best->y[k] * s, best->z[k] * s, best->r[k] * s);
    out.id.push_back(best->id[k]);
    if (velocities) {
      out.vx.push_back(best->vx[k] * vs), out.vy.push_back(best->vy[k] * vs),
          out.vz.push_back(best->vz[k] * vs);
    }
    if (omegas) {
      out.wx.push_back(best->wx[k] * ws), out.wy.push_back(best->wy[k] * ws),
          out.wz.push_back(best->wz[k] * ws);
    }
  }
  for (std::size_t k = 1; k < order.size(); ++k) {
    if (out.id[k] == out.id[k - 1]) {
      throw InputError(fmt::format("{}: atom id {} appears twice", best->where, out.id[k]));
    }
  }
  out.has_box = true;
  for (std::size_t a = 0; a < 3; ++a)
    out.box_lo[a] = best->lo[a] * s, out.box_hi[a] = best->hi[a] * s;
  out.periodic = best->periodic;
  out.timestep = best->timestep;
  if (best->time) out.time_s = *best->time;  // in the dump's time unit
  out.source = best->where;
  out.units = unit;
  out.format = "lammps";
  return out;
}

ParticleSnapshot read_particle_csv(const std::string& file, const std::string& units) {
  const double s = length_unit_m(units);
  LineReader in(file);
  std::string line;
  int cx = 0, cy = 1, cz = 2, cr = 3;
  bool diameter = false, first = true;
  std::size_t ncol = 4;
  ParticleSnapshot out;
  while (in.next(line)) {
    const std::string t = trim(line);
    if (t.empty() || t[0] == '#') continue;
    auto f = split(t, ", \t;");
    if (first) {
      first = false;
      double probe = 0;
      if (!f.empty() && !parse_double(f[0], probe)) {  // header
        cx = cy = cz = cr = -1;
        for (std::size_t k = 0; k < f.size(); ++k) {
          const auto n = f[k];
          const int col = static_cast<int>(k);
          if (n == "x") cx = col;
          if (n == "y") cy = col;
          if (n == "z") cz = col;
          if (n == "r" || n == "radius") cr = col, diameter = false;
          if (n == "d" || n == "diameter") cr = col, diameter = true;
        }
        if (cx < 0 || cy < 0 || cz < 0 || cr < 0) {
          throw InputError(
              fmt::format("{}:{}: CSV header needs x, y, z and r (or radius, d, diameter) columns",
                          file, in.line_number()));
        }
        ncol = f.size();
        continue;
      }
    }
    if (f.size() < ncol) {
      throw InputError(
          fmt::format("{}:{}: {} values, expected {}", file, in.line_number(), f.size(), ncol));
    }
    const double r = number(f[static_cast<std::size_t>(cr)], in, "r") * (diameter ? 0.5 : 1.0);
    if (!(r > 0)) {
      throw InputError(fmt::format("{}:{}: radius {} is not positive", file, in.line_number(), r));
    }
    out.spheres.add(number(f[static_cast<std::size_t>(cx)], in, "x") * s,
                    number(f[static_cast<std::size_t>(cy)], in, "y") * s,
                    number(f[static_cast<std::size_t>(cz)], in, "z") * s, r * s);
    out.id.push_back(static_cast<std::int64_t>(out.id.size() + 1));
  }
  if (out.spheres.size() == 0) throw InputError(fmt::format("{}: no particle rows", file));
  out.source = file;
  out.units = units;
  out.format = "csv";
  return out;
}

namespace {
using H5Id = h5::Handle;
}  // namespace

ParticleSnapshot read_particle_h5(const std::string& file, const std::string& group) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  if (H5Fis_hdf5(file.c_str()) <= 0) throw InputError(fmt::format("{}: not an HDF5 file", file));
  H5Id f{H5Fopen(file.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose};
  if (f.id < 0) throw InputError(fmt::format("{}: cannot open", file));
  H5Id g{H5Lexists(f.id, group.c_str(), H5P_DEFAULT) > 0
             ? H5Gopen2(f.id, group.c_str(), H5P_DEFAULT)
             : H5I_INVALID_HID,
         H5Gclose};
  if (g.id < 0) {
    throw InputError(
        fmt::format("{}: no /{} group (not a layerscope particle state)", file, group));
  }
  const std::string where = "/" + group;
  auto column = [&](const char* name) { return h5::read_vector(g.id, name, file, where.c_str()); };
  const auto x = column("x"), y = column("y"), z = column("z"), r = column("radius");
  if (y.size() != x.size() || z.size() != x.size() || r.size() != x.size()) {
    throw InputError(fmt::format("{}: {} datasets differ in length", file, where));
  }
  ParticleSnapshot out;
  for (std::size_t k = 0; k < x.size(); ++k) {
    if (!(r[k] > 0)) {
      throw InputError(fmt::format("{}: {} particle {} has radius {}", file, where, k, r[k]));
    }
    if (!std::isfinite(x[k]) || !std::isfinite(y[k]) || !std::isfinite(z[k])) {
      throw InputError(fmt::format("{}: {} particle {} has a non-finite position", file, where, k));
    }
    out.spheres.add(x[k], y[k], z[k], r[k]);
    out.id.push_back(static_cast<std::int64_t>(k));
  }
  if (H5Lexists(g.id, "vx", H5P_DEFAULT) > 0) {
    out.vx = column("vx"), out.vy = column("vy"), out.vz = column("vz");
    if (out.vx.size() != x.size() || out.vy.size() != x.size() || out.vz.size() != x.size()) {
      throw InputError(fmt::format("{}: {} velocities differ in length from x", file, where));
    }
  }
  out.nominal_period_y_m = h5::read_double_attr(g.id, "period_y_m");
  const auto w0 = h5::read_double_attr(g.id, "window_x0_m"),
             w1 = h5::read_double_attr(g.id, "window_x1_m");
  if (w0 && w1) out.window_x_m = std::array<double, 2>{*w0, *w1};
  if (auto t = h5::read_double_attr(g.id, "time_s")) out.time_s = *t;
  out.source = group == "particles" ? file : file + ":" + where;
  out.units = "si";
  out.format = "layerscope-h5";
  return out;
}

std::vector<SnapshotEntry> list_snapshots(const std::string& file) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  std::vector<SnapshotEntry> out;
  if (H5Fis_hdf5(file.c_str()) <= 0) throw InputError(fmt::format("{}: not an HDF5 file", file));
  H5Id f{H5Fopen(file.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose};
  if (f.id < 0) throw InputError(fmt::format("{}: cannot open", file));
  if (H5Lexists(f.id, "snapshots", H5P_DEFAULT) <= 0) return out;
  H5Id g{H5Gopen2(f.id, "snapshots", H5P_DEFAULT), H5Gclose};
  if (g.id < 0) throw InputError(fmt::format("{}: /snapshots is not a group", file));
  // The names are collected by iterating the group (bounded by the links it holds, whatever
  // count its header claims), in name order: the snapshots are named by their zero-padded index.
  const auto names = h5::link_names(g.id);
  if (!names)
    throw InputError(fmt::format("{}: /snapshots cannot be listed (corrupt file?)", file));
  for (const std::string& name : *names) {
    H5Id s{H5Gopen2(g.id, name.c_str(), H5P_DEFAULT), H5Gclose};
    if (s.id < 0) continue;
    const auto t = h5::read_double_attr(s.id, "time_s");
    if (!t) throw InputError(fmt::format("{}: /snapshots/{} has no time_s", file, name));
    out.push_back({"snapshots/" + name, *t});
  }
  return out;
}

ParticleSnapshot read_particles(const std::vector<std::string>& files,
                                std::optional<long long> timestep,
                                const std::optional<std::string>& units) {
  if (files.empty()) throw ConfigError("no particle file given");
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  const std::string& f0 = files.front();
  if (H5Fis_hdf5(f0.c_str()) > 0) {
    if (files.size() > 1) throw ConfigError("give one layerscope HDF5 particle file at a time");
    return read_particle_h5(f0, "particles");
  }
  std::string first;
  {
    LineReader in(f0);
    std::string line;
    while (in.next(line)) {
      if (!trim(line).empty()) {
        first = trim(line);
        break;
      }
    }
  }
  if (first.rfind("ITEM:", 0) == 0) return read_lammps_dump(files, timestep, units);
  if (files.size() > 1) throw ConfigError("give one CSV particle file at a time");
  if (!units) {
    throw ConfigError(fmt::format("{}: a CSV of x, y, z, r needs --units (m, mm, um ...)", f0));
  }
  return read_particle_csv(f0, *units);
}

DepthGridSpec resolve_depth_window(const ParticleSnapshot& snap, const DepthWindowRequest& r) {
  DepthGridSpec spec;
  spec.pixel_m = r.pixel_m;
  spec.subsample = r.subsample;
  // Extent in x and y: explicit, else the box (dumps), else the particles' extent.
  double xlo = 1e300, xhi = -1e300, ylo = 1e300, yhi = -1e300;
  for (std::size_t i = 0; i < snap.spheres.size(); ++i) {
    xlo = std::min(xlo, snap.spheres.x[i] - snap.spheres.r[i]);
    xhi = std::max(xhi, snap.spheres.x[i] + snap.spheres.r[i]);
    ylo = std::min(ylo, snap.spheres.y[i] - snap.spheres.r[i]);
    yhi = std::max(yhi, snap.spheres.y[i] + snap.spheres.r[i]);
  }
  bool periodic = false;
  double period = 0;
  if (snap.has_box) {
    xlo = snap.box_lo[0], xhi = snap.box_hi[0], ylo = snap.box_lo[1], yhi = snap.box_hi[1];
    periodic = snap.periodic[1];
    period = yhi - ylo;
  }
  if (snap.nominal_period_y_m) ylo = 0, yhi = period = *snap.nominal_period_y_m, periodic = true;
  if (!r.y_range_mm.empty()) {
    if (r.y_range_mm.size() != 2 || !(r.y_range_mm[1] > r.y_range_mm[0]))
      throw ConfigError("--y-range-mm: expected two increasing values, e.g. 0,1");
    ylo = r.y_range_mm[0] * 1e-3, yhi = r.y_range_mm[1] * 1e-3;
  }
  if (r.periodic == "yes") {
    periodic = true;
    if (!(period > 0) || !r.y_range_mm.empty()) period = yhi - ylo;
  } else if (r.periodic == "no") {
    periodic = false;
  } else if (r.periodic != "auto") {
    throw ConfigError(fmt::format("--periodic-y {}: expected auto, yes or no", r.periodic));
  }
  if (!r.window_x_mm.empty()) {
    if (r.window_x_mm.size() != 2 || !(r.window_x_mm[1] > r.window_x_mm[0]))
      throw ConfigError("--window-x-mm: expected two increasing values, e.g. 2.5,9.5");
    spec.x0_m = r.window_x_mm[0] * 1e-3;
    spec.length_x_m = (r.window_x_mm[1] - r.window_x_mm[0]) * 1e-3;
  } else if (snap.window_x_m) {
    spec.x0_m = (*snap.window_x_m)[0];
    spec.length_x_m = (*snap.window_x_m)[1] - (*snap.window_x_m)[0];
  } else {
    const double len = std::min(r.window_m, xhi - xlo);
    spec.x0_m = 0.5 * (xlo + xhi - len);
    spec.length_x_m = len;
  }
  spec.y0_m = ylo;
  spec.length_y_m = yhi - ylo;
  spec.period_y_m = periodic ? period : 0.0;
  return spec;
}

}  // namespace layerscope::dem

// Checkpoints of a Simulation in HDF5 (C API, as the result store in lib/).
#include <fmt/format.h>
#include <hdf5.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include "layerscope/dem/simulation.hpp"
#include "layerscope/error.hpp"
#include "layerscope/h5_util.hpp"
#include "layerscope/memory_budget.hpp"
#include "layerscope/store.hpp"
#include "layerscope/version.hpp"

namespace layerscope::dem {

namespace {

using Id = h5::Handle;
void put(hid_t loc, const char* name, hid_t mem, hid_t file_type, const void* data, std::size_t n,
         std::size_t width = 1) {
  const hsize_t dims[2] = {n, width};
  Id sp{H5Screate_simple(width > 1 ? 2 : 1, dims, nullptr), H5Sclose};
  Id ds{H5Dcreate2(loc, name, file_type, sp.id, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Dclose};
  if (ds.id < 0 || (n > 0 && H5Dwrite(ds.id, mem, H5S_ALL, H5S_ALL, H5P_DEFAULT, data) < 0)) {
    throw OutputError(fmt::format("checkpoint: writing dataset {} failed", name));
  }
}
void put_d(hid_t loc, const char* name, const std::vector<double>& v, std::size_t width = 1) {
  put(loc, name, H5T_NATIVE_DOUBLE, H5T_IEEE_F64LE, v.data(), v.size() / width, width);
}
template <class T>
void get(hid_t loc, const char* name, hid_t mem, std::vector<T>& v, std::size_t n,
         std::size_t width, const std::string& file) {
  Id ds{H5Dopen2(loc, name, H5P_DEFAULT), H5Dclose};
  if (ds.id < 0) throw InputError(fmt::format("{}: checkpoint lacks dataset '{}'", file, name));
  // The whole dataset is read into n × width values: it must hold exactly that many.
  Id sp{H5Dget_space(ds.id), H5Sclose};
  const hssize_t have = sp.id < 0 ? -1 : H5Sget_simple_extent_npoints(sp.id);
  const bool fits = n <= std::numeric_limits<std::size_t>::max() / width;  // n × width exact
  if (!h5::is_plain_number(ds.id)) {
    throw InputError(fmt::format("{}: checkpoint dataset '{}' is not numeric", file, name));
  }
  if (have < 0 || !fits || static_cast<std::size_t>(have) != n * width) {
    throw InputError(fmt::format(
        "{}: checkpoint dataset '{}' holds {} values; expected {} ({} × {}): a damaged or "
        "mismatched checkpoint",
        file, name, have, n * width, n, width));
  }
  check_memory_budget(static_cast<double>(n * width) * sizeof(T),
                      fmt::format("{}: checkpoint dataset '{}'", file, name),
                      fmt::format("{} × {} values", n, width));
  v.assign(n * width, T{});
  if (n > 0 && H5Dread(ds.id, mem, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()) < 0) {
    throw InputError(fmt::format("{}: checkpoint dataset '{}' unreadable", file, name));
  }
}
std::size_t length(hid_t loc, const char* name) {
  Id ds{H5Dopen2(loc, name, H5P_DEFAULT), H5Dclose};
  if (ds.id < 0) return 0;
  Id sp{H5Dget_space(ds.id), H5Sclose};
  hsize_t dims[H5S_MAX_RANK] = {0};  // room for any rank the file claims
  H5Sget_simple_extent_dims(sp.id, dims, nullptr);
  return dims[0];
}
void attr_d(hid_t loc, const char* name, double v) {
  h5::write_attr(loc, name, v);
}
double attr_d(hid_t loc, const char* name, const std::string& file) {
  const auto v = h5::read_double_attr(loc, name);
  if (!v) throw InputError(fmt::format("{}: checkpoint lacks attribute '{}'", file, name));
  return *v;
}
void attr_s(hid_t loc, const char* name, const std::string& v) {
  h5::write_attr(loc, name, v);
}
std::vector<double> pack(const std::vector<ContactHistory>& h) {
  std::vector<double> v;
  v.reserve(h.size() * 8);
  for (const auto& c : h) {
    for (double x : {c.tangential_spring.x, c.tangential_spring.y, c.tangential_spring.z,
                     c.rolling_spring.x, c.rolling_spring.y, c.rolling_spring.z,
                     c.tangential_stick ? 1.0 : 0.0, c.rolling_stick ? 1.0 : 0.0}) {
      v.push_back(x);
    }
  }
  return v;
}
std::vector<ContactHistory> unpack(const std::vector<double>& v) {
  std::vector<ContactHistory> h(v.size() / 8);
  for (std::size_t k = 0; k < h.size(); ++k) {
    const double* d = v.data() + 8 * k;
    h[k].tangential_spring = {d[0], d[1], d[2]};
    h[k].rolling_spring = {d[3], d[4], d[5]};
    h[k].tangential_stick = d[6] != 0.0;
    h[k].rolling_stick = d[7] != 0.0;
  }
  return h;
}

}  // namespace

void Simulation::save_checkpoint(const std::string& path, const std::string& config, bool force,
                                 const CheckpointExtra& extra) const {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  write_atomically(path, force, [&](const fs::path& tmp) {
    Id f{H5Fcreate(tmp.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT), H5Fclose};
    if (f.id < 0) throw OutputError(fmt::format("{}: cannot create checkpoint", path));
    attr_s(f.id, "format", "layerscope-dem-checkpoint/1");
    attr_s(f.id, "layerscope_version", fmt::format("{} ({})", kVersion, kGitRevision));
    attr_s(f.id, "config", config);
    attr_d(f.id, "time_s", time_);
    attr_d(f.id, "step", static_cast<double>(step_));
    attr_d(f.id, "dt_s", dt_);
    attr_d(f.id, "force_time_s", force_time_);
    attr_d(f.id, "neighbour_builds", static_cast<double>(builds_));
    attr_d(f.id, "plan_resplits", static_cast<double>(resplits_));
    // Whether the saved forces are the state's (not before the first evaluation).
    attr_d(f.id, "forces_valid", forces_valid_ ? 1.0 : 0.0);
    Id g{H5Gcreate2(f.id, "particles", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose};
    const char* names[] = {"x",  "y",  "z",  "vx", "vy", "vz", "wx",     "wy",   "wz",
                           "fx", "fy", "fz", "tx", "ty", "tz", "radius", "mass", "inertia"};
    const std::vector<double>* arrays[] = {
        &p_.x,  &p_.y,  &p_.z,  &p_.vx, &p_.vy, &p_.vz, &p_.wx,     &p_.wy,   &p_.wz,
        &p_.fx, &p_.fy, &p_.fz, &p_.tx, &p_.ty, &p_.tz, &p_.radius, &p_.mass, &p_.inertia};
    for (std::size_t k = 0; k < 18; ++k)
      put_d(g.id, names[k], *arrays[k]);
    put(g.id, "id", H5T_NATIVE_INT64, H5T_STD_I64LE, p_.id.data(), p_.id.size());
    put_d(g.id, "x_ref", x0_);
    put_d(g.id, "y_ref", y0_);
    put_d(g.id, "z_ref", z0_);
    if (half_skin_.size() == p_.size()) put_d(g.id, "half_skin", half_skin_);
    Id pg{H5Gcreate2(f.id, "pairs", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose};
    std::vector<std::uint32_t> ij;
    std::vector<ContactHistory> hist;
    // In the engine's order (each chunk's pairs in contact at the last build first) with the
    // split points, so a resumed run sums in the same order.
    for (std::size_t k = 0; k < pair_i_.size(); ++k)
      ij.push_back(pair_i_[k]), ij.push_back(pair_j_[k]), hist.push_back(histories_.get(k));
    if (split_) {
      put(pg.id, "chunk_split", H5T_NATIVE_UINT32, H5T_STD_U32LE, chunk_split_.data(),
          chunk_split_.size());
      attr_d(pg.id, "chunk_particles", static_cast<double>(split_chunk_));
    }
    put(pg.id, "ij", H5T_NATIVE_UINT32, H5T_STD_U32LE, ij.data(), pair_i_.size(), 2);
    put_d(pg.id, "history", pack(hist), 8);
    if (narrow_) {  // (a narrow period's images, as exact doubles)
      put_d(pg.id, "image", std::vector<double>(pair_m_.begin(), pair_m_.end()));
    }
    Id wg{H5Gcreate2(f.id, "walls", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose};
    std::vector<double> poses;
    for (const auto& w : walls_)
      poses.insert(poses.end(), {w.point.x, w.point.y, w.point.z});
    put_d(wg.id, "points", poses, 3);
    for (std::size_t w = 0; w < walls_.size(); ++w) {
      put_d(wg.id, fmt::format("history_{}", w).c_str(), pack(wall_history_[w]), 8);
    }
    if (roller_) {
      put_d(wg.id, "roller_history", pack(roller_history_), 8);
      // The roller's force and torque of the saved state (N, N m; read before the next step).
      put_d(wg.id, "roller_force_torque",
            {roller_force_.x, roller_force_.y, roller_force_.z, roller_torque_.x, roller_torque_.y,
             roller_torque_.z},
            6);
    }
    if (blade_) put_d(wg.id, "blade_history", pack(blade_history_), 8);
    Id sg{H5Gcreate2(f.id, "scenario", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose};
    for (const auto& [k, v] : extra.numbers)
      attr_d(sg.id, k.c_str(), v);
    for (const auto& [k, v] : extra.texts)
      attr_s(sg.id, k.c_str(), v);
    for (const auto& [k, v] : extra.arrays)
      put_d(sg.id, k.c_str(), v);
  });
}

Simulation Simulation::load_checkpoint(const std::string& path, ContactLaw law, Domain domain,
                                       SimulationSettings settings,
                                       const std::vector<PlaneWall>& walls,
                                       const std::optional<Roller>& roller,
                                       const std::optional<Blade>& blade) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  if (H5Fis_hdf5(path.c_str()) <= 0)
    throw InputError(fmt::format("{}: not an HDF5 checkpoint", path));
  Id f{H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose};
  Id g{H5Gopen2(f.id, "particles", H5P_DEFAULT), H5Gclose};
  if (g.id < 0)
    throw InputError(fmt::format("{}: no /particles group: not a layerscope DEM checkpoint", path));
  const std::size_t n = length(g.id, "x");
  Particles p;
  const char* names[] = {"x",  "y",  "z",  "vx", "vy", "vz", "wx",     "wy",   "wz",
                         "fx", "fy", "fz", "tx", "ty", "tz", "radius", "mass", "inertia"};
  std::vector<double>* arrays[] = {&p.x,  &p.y,  &p.z,  &p.vx,     &p.vy,   &p.vz,
                                   &p.wx, &p.wy, &p.wz, &p.fx,     &p.fy,   &p.fz,
                                   &p.tx, &p.ty, &p.tz, &p.radius, &p.mass, &p.inertia};
  for (std::size_t k = 0; k < 18; ++k)
    get(g.id, names[k], H5T_NATIVE_DOUBLE, *arrays[k], n, 1, path);
  get(g.id, "id", H5T_NATIVE_INT64, p.id, n, 1, path);
  settings.dt_s = attr_d(f.id, "dt_s", path);
  Simulation sim(std::move(p), std::move(law), domain, settings);
  for (const auto& w : walls)
    sim.add_wall(w);
  if (roller) sim.set_roller(*roller);
  if (blade) sim.set_blade(*blade);
  // (Saved before the first neighbour build, the reference positions and skins are empty.)
  const std::size_t n_ref = length(g.id, "x_ref") == 0 ? 0 : n;
  get(g.id, "x_ref", H5T_NATIVE_DOUBLE, sim.x0_, n_ref, 1, path);
  get(g.id, "y_ref", H5T_NATIVE_DOUBLE, sim.y0_, n_ref, 1, path);
  get(g.id, "z_ref", H5T_NATIVE_DOUBLE, sim.z0_, n_ref, 1, path);
  if (H5Lexists(g.id, "half_skin", H5P_DEFAULT) > 0) {
    get(g.id, "half_skin", H5T_NATIVE_DOUBLE, sim.half_skin_, n_ref, 1, path);
  } else if (sim.x0_.size() == n) {  // written before adaptive skins: a uniform skin
    sim.half_skin_.assign(n, 0.5 * settings.skin_m);
  }
  Id pg{H5Gopen2(f.id, "pairs", H5P_DEFAULT), H5Gclose};
  const std::size_t np = length(pg.id, "ij");
  std::vector<std::uint32_t> ij;
  std::vector<double> hist;
  get(pg.id, "ij", H5T_NATIVE_UINT32, ij, np, 2, path);
  get(pg.id, "history", H5T_NATIVE_DOUBLE, hist, np, 8, path);
  std::vector<double> image(np, 0.0);
  if (sim.narrow_) {
    if (H5Lexists(pg.id, "image", H5P_DEFAULT) <= 0) {
      throw InputError(fmt::format(
          "{}: checkpoint of a narrow periodic width has no /pairs/image (written by an older "
          "version?); start the run again",
          path));
    }
    get(pg.id, "image", H5T_NATIVE_DOUBLE, image, np, 1, path);
    for (std::size_t k = 0; k < np; ++k) {
      if (!(std::abs(image[k]) < 1e9 && image[k] == std::nearbyint(image[k]))) {
        throw InputError(fmt::format("{}: checkpoint pair {} has image {}; expected an integer",
                                     path, k, image[k]));
      }
    }
  }
  for (std::size_t k = 0; k < np; ++k) {
    if (!(ij[2 * k] < ij[2 * k + 1] && ij[2 * k + 1] < n)) {
      throw InputError(fmt::format(
          "{}: checkpoint pair {} joins particles {} and {}; expected i < j < {} (the particles)",
          path, k, ij[2 * k], ij[2 * k + 1], n));
    }
  }
  {  // each pair once (a pair listed twice would add its force twice)
    std::vector<std::pair<std::uint64_t, double>> key(np);  // (i, j) and the image
    for (std::size_t k = 0; k < np; ++k)
      key[k] = {std::uint64_t{ij[2 * k]} << 32 | ij[2 * k + 1], image[k]};
    std::vector<std::uint32_t> ord(np);
    for (std::size_t k = 0; k < np; ++k)
      ord[k] = static_cast<std::uint32_t>(k);
    std::sort(ord.begin(), ord.end(), [&key](std::uint32_t a, std::uint32_t b) {
      return key[a] != key[b] ? key[a] < key[b] : a < b;
    });
    for (std::size_t q = 1; q < np; ++q) {
      if (key[ord[q]] == key[ord[q - 1]]) {
        throw InputError(fmt::format(
            "{}: checkpoint pair {} joins particles {} and {}, as pair {} does; each pair is "
            "listed once",
            path, ord[q], ij[2 * ord[q]], ij[2 * ord[q] + 1], ord[q - 1]));
      }
    }
  }
  const auto h = unpack(hist);
  sim.pair_i_.resize(np), sim.pair_j_.resize(np);
  sim.histories_.assign_fresh(np);
  for (std::size_t k = 0; k < np; ++k)
    sim.pair_i_[k] = ij[2 * k], sim.pair_j_[k] = ij[2 * k + 1], sim.histories_.set(k, h[k]);
  if (sim.narrow_) sim.pair_m_.assign(image.begin(), image.end());
  if (H5Lexists(pg.id, "chunk_split", H5P_DEFAULT) > 0) {  // the saved evaluation order
    const std::size_t nc = length(pg.id, "chunk_split");
    get(pg.id, "chunk_split", H5T_NATIVE_UINT32, sim.chunk_split_, nc, 1, path);
    sim.split_ = true;
    sim.split_chunk_ =
        static_cast<std::size_t>(h5::read_double_attr(pg.id, "chunk_particles").value_or(0));
  }
  try {
    sim.build_force_plan();
  } catch (const InputError& e) {
    throw InputError(fmt::format("{}: {}", path, e.what()));
  }
  Id wg{H5Gopen2(f.id, "walls", H5P_DEFAULT), H5Gclose};
  std::vector<double> poses;
  get(wg.id, "points", H5T_NATIVE_DOUBLE, poses, sim.walls_.size(), 3, path);
  for (std::size_t w = 0; w < sim.walls_.size(); ++w) {
    sim.walls_[w].point = {poses[3 * w], poses[3 * w + 1], poses[3 * w + 2]};
    std::vector<double> wh;
    get(wg.id, fmt::format("history_{}", w).c_str(), H5T_NATIVE_DOUBLE, wh, n, 8, path);
    sim.wall_history_[w] = unpack(wh);
  }
  if (roller) {
    std::vector<double> rh;
    get(wg.id, "roller_history", H5T_NATIVE_DOUBLE, rh, n, 8, path);
    sim.roller_history_ = unpack(rh);
    if (H5Lexists(wg.id, "roller_force_torque", H5P_DEFAULT) > 0) {  // (older ones lack it)
      std::vector<double> ft;
      get(wg.id, "roller_force_torque", H5T_NATIVE_DOUBLE, ft, 1, 6, path);
      sim.roller_force_ = {ft[0], ft[1], ft[2]}, sim.roller_torque_ = {ft[3], ft[4], ft[5]};
    }
  }
  if (blade) {
    std::vector<double> bh;
    get(wg.id, "blade_history", H5T_NATIVE_DOUBLE, bh, n, 8, path);
    sim.blade_history_ = unpack(bh);
  }
  sim.refresh_touch();
  sim.time_ = attr_d(f.id, "time_s", path);
  sim.step_ = static_cast<std::uint64_t>(attr_d(f.id, "step", path));
  sim.force_time_ = attr_d(f.id, "force_time_s", path);
  sim.builds_ = static_cast<std::size_t>(attr_d(f.id, "neighbour_builds", path));
  // (absent from checkpoints written before the re-splits: none counted)
  sim.resplits_ = static_cast<std::size_t>(h5::read_double_attr(f.id, "plan_resplits").value_or(0));
  // The forces of the saved state were restored with the particles (older checkpoints were all
  // written between steps).
  sim.forces_valid_ = h5::read_double_attr(f.id, "forces_valid").value_or(1.0) != 0.0;
  return sim;
}

CheckpointExtra Simulation::read_checkpoint_extra(const std::string& path) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  if (H5Fis_hdf5(path.c_str()) <= 0)
    throw InputError(fmt::format("{}: not an HDF5 checkpoint", path));
  Id f{H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose};
  CheckpointExtra out;
  Id g{H5Gopen2(f.id, "scenario", H5P_DEFAULT), H5Gclose};
  if (g.id < 0) return out;
  for (const std::string& name : h5::attribute_names(g.id)) {
    if (auto text = h5::read_text_attr(g.id, name.c_str())) {
      out.texts[name] = *text;
    } else if (auto v = h5::read_double_attr(g.id, name.c_str())) {
      out.numbers[name] = *v;
    }
  }
  const std::vector<std::string> names = h5::link_names(g.id).value_or(std::vector<std::string>{});
  for (const auto& name : names) {
    std::vector<double> v;
    get(g.id, name.c_str(), H5T_NATIVE_DOUBLE, v, length(g.id, name.c_str()), 1, path);
    out.arrays[name] = std::move(v);
  }
  return out;
}

std::string Simulation::read_checkpoint_config(const std::string& path) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  if (H5Fis_hdf5(path.c_str()) <= 0)
    throw InputError(fmt::format("{}: not an HDF5 checkpoint", path));
  Id f{H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose};
  const auto s = h5::read_text_attr(f.id, "config");
  if (!s) throw InputError(fmt::format("{}: checkpoint has no config", path));
  return *s;
}

}  // namespace layerscope::dem

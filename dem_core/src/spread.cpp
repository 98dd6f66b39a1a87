// The spreading scenario: heap generation and settling, spreader pass, ray casting, output.
#include "layerscope/dem/spread.hpp"

#include <fmt/format.h>
#include <hdf5.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <random>

#include "h5_util.hpp"
#include "layerscope/dem/depth.hpp"
#include "layerscope/dem/io/vtk.hpp"
#include "layerscope/dem/simulation.hpp"
#include "layerscope/error.hpp"
#include "layerscope/stats.hpp"
#include "layerscope/store.hpp"
#include "layerscope/version.hpp"

namespace layerscope::dem {

namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

using H5 = h5::Handle;
using h5::read_text_attr;
std::vector<double> read_vec(hid_t g, const char* name, const std::string& file) {
  return h5::read_vector(g, name, file, "/particles");
}

/// /particles group of a particle state (full double precision, SI).
void write_particles_group(hid_t loc, const char* name, const Particles& p,
                           const std::map<std::string, double>& attrs) {
  H5 g{H5Gcreate2(loc, name, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose};
  if (g.id < 0) throw OutputError(fmt::format("cannot create group {}", name));
  const std::pair<const char*, const std::vector<double>*> cols[] = {
      {"x", &p.x},   {"y", &p.y},           {"z", &p.z},       {"vx", &p.vx},
      {"vy", &p.vy}, {"vz", &p.vz},         {"wx", &p.wx},     {"wy", &p.wy},
      {"wz", &p.wz}, {"radius", &p.radius}, {"mass", &p.mass}, {"inertia", &p.inertia}};
  for (const auto& [n, v] : cols) {
    const char* u = n[0] == 'v'   ? "m/s"
                    : n[0] == 'w' ? "rad/s"
                    : n[0] == 'm' ? "kg"
                    : n[0] == 'i' ? "kg m^2"
                                  : "m";
    h5::write_vector(g.id, n, *v, u);
  }
  std::vector<double> id(p.id.begin(), p.id.end());
  h5::write_vector(g.id, "id", id);
  for (const auto& [k, v] : attrs)
    h5::write_attr(g.id, k.c_str(), v);
}

Particles read_particles_group(const std::string& file, std::string& heap_config) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  if (H5Fis_hdf5(file.c_str()) <= 0)
    throw InputError(fmt::format("{}: not an HDF5 heap file", file));
  H5 f{H5Fopen(file.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose};
  H5 g{H5Gopen2(f.id, "particles", H5P_DEFAULT), H5Gclose};
  if (g.id < 0) throw InputError(fmt::format("{}: no /particles group", file));
  heap_config = read_text_attr(f.id, "heap_config").value_or("");
  Particles p;
  p.x = read_vec(g.id, "x", file), p.y = read_vec(g.id, "y", file), p.z = read_vec(g.id, "z", file);
  p.vx = read_vec(g.id, "vx", file), p.vy = read_vec(g.id, "vy", file);
  p.vz = read_vec(g.id, "vz", file);
  p.wx = read_vec(g.id, "wx", file), p.wy = read_vec(g.id, "wy", file);
  p.wz = read_vec(g.id, "wz", file);
  p.radius = read_vec(g.id, "radius", file), p.mass = read_vec(g.id, "mass", file);
  p.inertia = read_vec(g.id, "inertia", file);
  auto id = read_vec(g.id, "id", file);
  const std::size_t n = p.x.size();
  for (const std::vector<double>* v : {&p.y, &p.z, &p.vx, &p.vy, &p.vz, &p.wx, &p.wy, &p.wz,
                                       &p.radius, &p.mass, &p.inertia, &id}) {
    if (v->size() != n)
      throw InputError(fmt::format("{}: /particles datasets differ in length", file));
  }
  p.id.assign(id.begin(), id.end());
  p.fx.assign(n, 0), p.fy.assign(n, 0), p.fz.assign(n, 0);
  p.tx.assign(n, 0), p.ty.assign(n, 0), p.tz.assign(n, 0);
  return p;
}

/// First line where two config texts differ (for a clear "heap does not match" message).
std::string first_difference(const std::string& a, const std::string& b) {
  std::size_t i = 0, j = 0;
  while (i < a.size() || j < b.size()) {
    const auto ie = std::min(a.find('\n', i), a.size()), je = std::min(b.find('\n', j), b.size());
    const std::string la = a.substr(i, ie - i), lb = b.substr(j, je - j);
    if (la != lb) return fmt::format("heap has '{}', this run needs '{}'", la, lb);
    i = ie + 1, j = je + 1;
  }
  return "identical";
}

/// Mixed into the seed for the lattice jitter, so it does not repeat the radii's stream.
constexpr std::uint64_t kJitterSeedMix = 0x9e3779b97f4a7c15ULL;

/// Particles on a jittered cubic lattice in the heap box, no two overlapping.
Particles make_heap_particles(const SpreadConfig& c) {
  const std::size_t n = c.particle_count();
  const auto radii = c.radii.sample(n, c.seed);
  double rmax = 0;
  for (double r : radii)
    rmax = std::max(rmax, r);
  const double a = 2.0 * rmax * 1.05;
  const long nx = static_cast<long>(std::floor(c.heap_length_m / a));
  const long ny = static_cast<long>(std::floor(c.width_m / a));
  if (nx < 1 || ny < 1) throw ConfigError("spread config: heap box narrower than one particle");
  const double ax = c.heap_length_m / static_cast<double>(nx),
               ay = c.width_m / static_cast<double>(ny);
  std::mt19937_64 rng(c.seed ^ kJitterSeedMix);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Particles p;
  for (std::size_t k = 0; k < n; ++k) {
    const long layer = static_cast<long>(k) / (nx * ny), rem = static_cast<long>(k) % (nx * ny);
    const long iy = rem / nx, ix = rem % nx;
    const double r = radii[k];
    const double jx = 0.5 * (ax - 2 * r) * 0.9, jy = 0.5 * (ay - 2 * r) * 0.9,
                 jz = 0.5 * (a - 2 * r) * 0.9;
    const double ux = u(rng), uy = u(rng), uz = u(rng);
    p.add({(static_cast<double>(ix) + 0.5) * ax + jx * ux,
           (static_cast<double>(iy) + 0.5) * ay + jy * uy,
           rmax * 1.05 + static_cast<double>(layer) * a + jz * uz},
          r, c.density_kg_m3);
  }
  return p;
}

double rms_speed(const Particles& p, const std::function<bool(std::size_t)>& include) {
  double mv2 = 0, m = 0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    if (!include(i)) continue;
    mv2 += p.mass[i] * (p.vx[i] * p.vx[i] + p.vy[i] * p.vy[i] + p.vz[i] * p.vz[i]);
    m += p.mass[i];
  }
  return m > 0 ? std::sqrt(mv2 / m) : 0.0;
}

struct ForceHistory {
  std::vector<double> t, x, fx, fy, fz, tx, ty, tz;
  void add(double time, double cx, const Vec3& f, const Vec3& m) {
    t.push_back(time), x.push_back(cx);
    fx.push_back(f.x), fy.push_back(f.y), fz.push_back(f.z);
    tx.push_back(m.x), ty.push_back(m.y), tz.push_back(m.z);
  }
  std::vector<std::pair<std::string, std::vector<double>*>> columns() {
    return {{"time_s", &t},        {"centre_x_m", &x},   {"force_x_n", &fx},
            {"force_y_n", &fy},    {"force_z_n", &fz},   {"torque_x_n_m", &tx},
            {"torque_y_n_m", &ty}, {"torque_z_n_m", &tz}};
  }
};

struct Geometry {
  Roller roller;
  Blade blade;
  double x_lost_lo = 0, x_lost_hi = 0, z_lost_hi = 0, z_lost_lo = 0;
  double spread_end_s = 0;  // when the spreader is parked
};

/// What the spreader's placement depends on: the heap's rear edge, top and largest radius.
struct HeapExtent {
  double xmin = 1e300, top = 0, rmax = 0;
};

HeapExtent heap_extent(const Particles& heap) {
  HeapExtent e;
  for (std::size_t i = 0; i < heap.size(); ++i) {
    e.top = std::max(e.top, heap.z[i] + heap.radius[i]);
    e.rmax = std::max(e.rmax, heap.radius[i]);
    e.xmin = std::min(e.xmin, heap.x[i] - heap.radius[i]);
  }
  return e;
}

Geometry spreader_geometry(const SpreadConfig& c, const HeapExtent& e) {
  Geometry g;
  const double xmin = e.xmin, top = e.top, rmax = e.rmax;
  const double R = 0.5 * c.roller_diameter_m, margin = 50e-6;
  const double start = std::min(0.0, xmin) - margin;  // behind the heap
  if (c.spreader == "roller") {
    g.roller.radius_m = R;
    g.roller.facets = c.facets;
    g.roller.centre_z_m = c.gap_m + R;
    const double h = std::min(top, R + c.gap_m) - (R + c.gap_m);  // ≤ 0: below the axis
    g.roller.centre_x0_m = start - std::sqrt(std::max(0.0, R * R - h * h));
    g.roller.traverse_m_s = c.traverse_m_s;
    g.roller.omega_rad_s = c.roller_omega_rad_s();
    g.roller.stop_x_m = c.bed_length_m;
    g.spread_end_s = g.roller.stop_time_s();
    g.x_lost_lo = g.roller.centre_x0_m - R - 1e-3;
    g.x_lost_hi = c.bed_length_m + R + 3e-3;
    g.z_lost_hi = c.gap_m + 2 * R + 3e-3;
  } else {
    g.blade.x_max_m = start;
    g.blade.x_min_m = start - c.blade_thickness_m;
    g.blade.z_min_m = c.gap_m;
    g.blade.z_max_m = c.gap_m + c.blade_height_m;
    g.blade.edge_radius_m = c.blade_edge_radius_m;
    g.blade.traverse_m_s = c.traverse_m_s;
    g.blade.stop_shift_m = c.bed_length_m + c.blade_thickness_m - start;
    g.spread_end_s = g.blade.stop_shift_m / c.traverse_m_s;
    g.x_lost_lo = g.blade.x_min_m - 2e-3;
    g.x_lost_hi = c.bed_length_m + 5e-3;
    g.z_lost_hi = c.gap_m + c.blade_height_m + 3e-3;
  }
  g.z_lost_lo = -rmax;
  return g;
}

std::vector<PlaneWall> settle_walls(const SpreadConfig& c) {
  return {PlaneWall{{0, 0, 0}, {0, 0, 1}, {}, "substrate"},
          PlaneWall{{0, 0, 0}, {1, 0, 0}, {}, "heap_back"},
          PlaneWall{{c.heap_length_m, 0, 0}, {-1, 0, 0}, {}, "heap_front"}};
}

}  // namespace

SpreadResult run_spread(const SpreadConfig& config, const SpreadOptions& opt,
                        const SpreadCallbacks& cb) {
  SpreadConfig c = config;
  c.resolve();
  const auto wall_start = Clock::now();
  const std::string config_toml = c.to_toml();
  const std::string heap_toml = c.heap_toml();
  const std::string ckpt = opt.checkpoint.empty() ? opt.output + ".checkpoint.h5" : opt.checkpoint;
  const std::string snap_dir = opt.snapshot_dir.empty()
                                   ? (fs::path(opt.output).parent_path() /
                                      (fs::path(opt.output).stem().string() + "_snapshots"))
                                         .string()
                                   : opt.snapshot_dir;
  if (opt.output.empty()) throw ConfigError("dem spread: no output file");
  if (fs::exists(opt.output) && !opt.force) {
    throw OutputError(fmt::format("{} exists; use --force to replace it", opt.output));
  }
  if (!opt.resume && fs::exists(ckpt) && !opt.force) {
    throw OutputError(fmt::format(
        "{} holds the checkpoint of an unfinished run: continue it with --resume, or discard it "
        "with --force",
        ckpt));
  }
  if (opt.resume && !fs::exists(ckpt)) {
    throw InputError(fmt::format("--resume: no checkpoint {}", ckpt));
  }
  if (c.snapshot_interval_s > 0 && !opt.resume && fs::exists(snap_dir) && !fs::is_empty(snap_dir) &&
      !opt.force) {
    throw OutputError(fmt::format("snapshot directory {} is not empty; use --force", snap_dir));
  }
  const auto parent = fs::path(opt.output).parent_path();
  if (!parent.empty() && !fs::is_directory(parent)) {
    throw OutputError(fmt::format("{}: directory {} does not exist", opt.output, parent.string()));
  }

  Domain dom;
  dom.period_y_m = c.width_m;
  SimulationSettings set;
  set.dt_s = c.time_step_s();
  set.skin_m = c.skin_m;
  set.skin_max_factor = c.skin_max_factor;
  set.skin_lookahead_steps = c.skin_lookahead_steps;
  set.overlap_limit_fraction = c.overlap_limit_fraction;

  SpreadResult res;
  ForceHistory forces;
  std::string phase = "settle";
  double settle_time = 0, rest_since = -1;
  std::uint64_t settle_steps = 0;
  std::size_t lost = 0, initial = 0, snapshot_count = 0;
  double next_snapshot = 0;
  bool heap_reused = false, settled = true;
  std::string heap_source;
  PvdSeries pvd;

  std::optional<Simulation> sim;
  std::optional<HeapExtent> extent;  // fixed when spreading starts; kept in checkpoints
  std::optional<Geometry> geo;
  if (opt.resume) {
    const std::string saved = Simulation::read_checkpoint_config(ckpt);
    if (saved != config_toml) {
      throw ConfigError(fmt::format("--resume: {} was written with another configuration ({})",
                                    ckpt, first_difference(saved, config_toml)));
    }
    auto extra = Simulation::read_checkpoint_extra(ckpt);
    phase = extra.texts["phase"];
    settle_time = extra.numbers["settle_time_s"];
    settle_steps = static_cast<std::uint64_t>(extra.numbers["settle_steps"]);
    rest_since = extra.numbers["rest_since_s"];
    lost = static_cast<std::size_t>(extra.numbers["lost"]);
    initial = static_cast<std::size_t>(extra.numbers["initial"]);
    snapshot_count = static_cast<std::size_t>(extra.numbers["snapshot_count"]);
    next_snapshot = extra.numbers["next_snapshot_s"];
    heap_reused = extra.numbers["heap_reused"] != 0;
    settled = extra.numbers["settled"] != 0;
    heap_source = extra.texts["heap_source"];
    for (auto& [name, v] : forces.columns())
      *v = extra.arrays["force_" + name];
    for (std::size_t k = 0; k < snapshot_count; ++k) {
      pvd.entries.emplace_back(extra.arrays["snapshot_times"].at(k),
                               fmt::format("snap_{:05d}.vtp", k));
    }
    if (phase == "settle") {
      sim.emplace(
          Simulation::load_checkpoint(ckpt, c.law, dom, set, settle_walls(c), std::nullopt));
    } else {
      const auto& hx = extra.arrays["heap_extent"];
      extent = HeapExtent{hx.at(0), hx.at(1), hx.at(2)};
      geo = spreader_geometry(c, *extent);
      std::optional<Roller> ro;
      std::optional<Blade> bl;
      if (c.spreader == "roller")
        ro = geo->roller;
      else
        bl = geo->blade;
      sim.emplace(Simulation::load_checkpoint(
          ckpt, c.law, dom, set, {PlaneWall{{0, 0, 0}, {0, 0, 1}, {}, "substrate"}}, ro, bl));
    }
    spdlog::info("resuming {} at t = {:.6g} s (step {})", ckpt, sim->time_s(), sim->steps_done());
  } else if (!opt.heap.empty() && fs::exists(opt.heap)) {
    std::string made_with;
    Particles heap = read_particles_group(opt.heap, made_with);
    if (made_with != heap_toml) {
      throw ConfigError(
          fmt::format("{}: this settled heap was made with another configuration ({})", opt.heap,
                      first_difference(made_with, heap_toml)));
    }
    heap_reused = true;
    heap_source = opt.heap + " (" + sha256_file(opt.heap) + ")";
    initial = heap.size();
    phase = "spread";
    sim.emplace(std::move(heap), c.law, dom, set);
    spdlog::info("reusing the settled heap {} ({} particles)", opt.heap, initial);
  } else {
    Particles p = make_heap_particles(c);
    initial = p.size();
    sim.emplace(std::move(p), c.law, dom, set);
    for (const auto& w : settle_walls(c))
      sim->add_wall(w);
    spdlog::info("settling {} particles in a {:.3g} mm heap box (dt {:.3g} µs)", initial,
                 c.heap_length_m * 1e3, sim->dt_s() * 1e6);
  }
  const double dt = sim->dt_s();
  const auto chunk = static_cast<std::uint64_t>(std::max(1.0, std::round(c.force_sample_s / dt)));
  auto last_ckpt = Clock::now();
  std::uint64_t steps_this_run = 0;
  const auto t_run = Clock::now();
  double particle_steps = 0;
  // This invocation's wall time and throughput so far.
  auto run_seconds = [&]() { return std::chrono::duration<double>(Clock::now() - t_run).count(); };
  auto throughput = [&]() {
    const double s = run_seconds();
    return s > 0 ? particle_steps / s : 0.0;
  };

  auto extra_state = [&]() {
    CheckpointExtra e;
    e.texts["phase"] = phase;
    e.texts["heap_source"] = heap_source;
    // The random-number state: every draw is made when the heap's particles are created (sizes,
    // lattice jitter); stepping draws none, so the seed is the whole state a resumed run needs.
    e.texts["rng"] = fmt::format(
        "std::mt19937_64: radii seeded with {}, lattice jitter with {} (seed ^ {:#x}); all draws "
        "made when the heap was created, none while stepping",
        c.seed, c.seed ^ kJitterSeedMix, kJitterSeedMix);
    e.numbers["settle_time_s"] = settle_time;
    e.numbers["settle_steps"] = static_cast<double>(settle_steps);
    e.numbers["rest_since_s"] = rest_since;
    e.numbers["lost"] = static_cast<double>(lost);
    e.numbers["initial"] = static_cast<double>(initial);
    e.numbers["snapshot_count"] = static_cast<double>(snapshot_count);
    e.numbers["next_snapshot_s"] = next_snapshot;
    e.numbers["heap_reused"] = heap_reused ? 1 : 0;
    e.numbers["settled"] = settled ? 1 : 0;
    for (auto& [name, v] : forces.columns())
      e.arrays["force_" + name] = *v;
    std::vector<double> st;
    for (const auto& en : pvd.entries)
      st.push_back(en.first);
    e.arrays["snapshot_times"] = st;
    if (extent) e.arrays["heap_extent"] = {extent->xmin, extent->top, extent->rmax};
    if (geo) {  // for progress estimates outside (bench/spread_seed.sh); not read back
      e.numbers["spreader_start_x_m"] =
          c.spreader == "roller" ? geo->roller.centre_x0_m : geo->blade.x_max_m;
      e.numbers["spread_end_s"] = geo->spread_end_s;
    }
    return e;
  };
  // Between step batches: checkpoint on time, stop on request.
  auto between_batches = [&]() {
    const bool stop_steps = opt.stop_after_steps > 0 && steps_this_run >= opt.stop_after_steps;
    const double wall_min = std::chrono::duration<double>(Clock::now() - wall_start).count() / 60;
    const bool stop_wall = opt.walltime_minutes > 0 && wall_min >= opt.walltime_minutes;
    const bool stop_signal = cb.stop_requested && cb.stop_requested();
    const bool due = std::chrono::duration<double>(Clock::now() - last_ckpt).count() >=
                     60 * c.checkpoint_minutes;
    if (due || stop_steps || stop_wall || stop_signal) {
      sim->save_checkpoint(ckpt, config_toml, true, extra_state());
      last_ckpt = Clock::now();
    }
    if (stop_steps || stop_wall || stop_signal) {
      // What this invocation did, for batch jobs that stop and resume (the whole run's figures
      // go to /run at the end).
      const auto& pt = sim->phase_times();
      spdlog::info(
          "this invocation: {} steps in {:.1f} s, {:.3g} particle-steps/s; pairs {:.1f} s, "
          "gather + walls {:.1f} s, neighbour builds {:.1f} s, integration {:.1f} s",
          steps_this_run, run_seconds(), throughput(), pt.pairs, pt.walls, pt.neighbours,
          pt.integration);
      throw Interrupted(fmt::format(
          "stopped at t = {:.6g} s (step {}) after writing the checkpoint {}; continue with the "
          "same command and --resume",
          sim->time_s(), sim->steps_done(), ckpt));
    }
  };
  auto report = [&](double end_estimate) {
    if (!cb.progress) return;
    SpreadProgress pr;
    pr.phase = phase == "settle" ? "settling" : "spreading";
    pr.time_s = sim->time_s();
    pr.end_estimate_s = end_estimate;
    pr.steps = sim->steps_done();
    pr.particles = sim->particles().size();
    pr.particle_steps_per_s = throughput();
    cb.progress(pr);
  };
  auto run_batch = [&](std::uint64_t steps) {
    sim->run(steps);
    steps_this_run += steps;
    particle_steps += static_cast<double>(steps) * static_cast<double>(sim->particles().size());
  };

  // 1. settling ---------------------------------------------------------------------------
  if (phase == "settle") {
    const auto check = static_cast<std::uint64_t>(std::max(1.0, std::round(0.5e-3 / dt)));
    while (true) {
      run_batch(check);
      const double v = rms_speed(sim->particles(), [](std::size_t) { return true; });
      report(c.settle_max_time_s);
      if (sim->time_s() >= c.settle_min_time_s && v < c.settle_rms_speed_m_s) break;
      if (sim->time_s() >= c.settle_max_time_s) {
        settled = false;
        spdlog::warn("the heap did not settle within {:.4g} ms (rms speed {:.3g} mm/s); going on",
                     c.settle_max_time_s * 1e3, v * 1e3);
        break;
      }
      between_batches();
    }
    settle_time = sim->time_s();
    settle_steps = sim->steps_done();
    Particles heap = sim->particles();
    if (!opt.heap.empty()) {
      write_atomically(opt.heap, opt.force, [&](const fs::path& tmp) {
        H5 f{H5Fcreate(tmp.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT), H5Fclose};
        if (f.id < 0) throw OutputError(fmt::format("{}: cannot create", opt.heap));
        h5::write_attr(f.id, "format", std::string("layerscope-dem-heap/1"));
        h5::write_attr(f.id, "layerscope_version", fmt::format("{} ({})", kVersion, kGitRevision));
        h5::write_attr(f.id, "heap_config", heap_toml);
        h5::write_attr(f.id, "settle_time_s", settle_time);
        h5::write_attr(f.id, "surface_energy_mj_m2", c.surface_energy_mj_m2);
        write_particles_group(f.id, "particles", heap, {{"period_y_m", c.width_m}});
      });
      heap_source = opt.heap + " (made by this run)";
      spdlog::info("settled heap saved to {}", opt.heap);
    }
    phase = "spread";
    sim.emplace(std::move(heap), c.law, dom, set);
  }

  // 2. spreading ---------------------------------------------------------------------------
  if (!geo) {
    extent = heap_extent(sim->particles());
    geo = spreader_geometry(c, *extent);
    sim->add_wall(PlaneWall{{0, 0, 0}, {0, 0, 1}, {}, "substrate"});
    if (c.spreader == "roller")
      sim->set_roller(geo->roller);
    else
      sim->set_blade(geo->blade);
  }
  const double R = 0.5 * c.roller_diameter_m;
  const double rmax = c.radii.max_m;
  const auto snapshot = [&]() {
    fs::create_directories(snap_dir);
    const std::string base = fmt::format("snap_{:05d}", snapshot_count);
    write_vtp((fs::path(snap_dir) / (base + ".vtp")).string(), sim->particles(), sim->time_s(),
              true);
    write_atomically(fs::path(snap_dir) / (base + ".h5"), true, [&](const fs::path& tmp) {
      H5 f{H5Fcreate(tmp.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT), H5Fclose};
      write_particles_group(f.id, "particles", sim->particles(),
                            {{"time_s", sim->time_s()}, {"period_y_m", c.width_m}});
    });
    pvd.entries.emplace_back(sim->time_s(), base + ".vtp");
    pvd.write((fs::path(snap_dir) / "snapshots.pvd").string(), true);
    ++snapshot_count;
    next_snapshot += c.snapshot_interval_s;
  };
  bool at_rest = true;
  while (true) {
    if (c.snapshot_interval_s > 0 && sim->time_s() + 0.5 * dt >= next_snapshot) snapshot();
    run_batch(chunk);
    const double t = sim->time_s();
    const Vec3 centre = c.spreader == "roller"
                            ? geo->roller.centre(t)
                            : Vec3{geo->blade.x_max_m + geo->blade.shift(t), 0, 0};
    forces.add(t, centre.x, sim->roller_force(), sim->roller_torque());
    // Lost particles: outside the domain box; counted and removed.
    const auto& p = sim->particles();
    std::vector<std::uint8_t> keep(p.size(), 1);
    bool any = false;
    for (std::size_t i = 0; i < p.size(); ++i) {
      if (p.x[i] < geo->x_lost_lo || p.x[i] > geo->x_lost_hi || p.z[i] < geo->z_lost_lo ||
          p.z[i] > geo->z_lost_hi) {
        keep[i] = 0, any = true;
      }
    }
    if (any) {
      const std::size_t k = sim->remove_particles(keep);
      lost += k;
      spdlog::debug("t = {:.6g} s: {} particle(s) left the domain ({} in all)", t, k, lost);
    }
    report(geo->spread_end_s + 0.2 * c.rest_max_time_s);
    if (t >= geo->spread_end_s) {
      // Rest: rms speed of the bed particles away from the parked spreader.
      const Vec3 rc = geo->roller.centre(t);
      const double v = rms_speed(sim->particles(), [&](std::size_t i) {
        const auto& q = sim->particles();
        if (q.x[i] >= c.bed_length_m) return false;
        if (c.spreader == "roller") {
          const double dx = q.x[i] - rc.x, dz = q.z[i] - rc.z;
          return dx * dx + dz * dz > (R + 2 * rmax + 50e-6) * (R + 2 * rmax + 50e-6);
        }
        return true;
      });
      if (rest_since < 0) rest_since = t;
      if (v < c.rest_rms_speed_m_s) break;
      if (t - rest_since >= c.rest_max_time_s) {
        at_rest = false;
        spdlog::warn("the layer was not at rest {:.4g} ms after the pass (rms {:.3g} mm/s)",
                     c.rest_max_time_s * 1e3, v * 1e3);
        break;
      }
    }
    between_batches();
  }
  if (c.snapshot_interval_s > 0) snapshot();

  // 3. effective depth --------------------------------------------------------------------
  const auto& p = sim->particles();
  SphereSet spheres;
  for (std::size_t i = 0; i < p.size(); ++i)
    spheres.add(p.x[i], p.y[i], p.z[i], p.radius[i]);
  DepthGridSpec spec;
  spec.pixel_m = c.pixel_m;
  spec.subsample = c.subsample;
  spec.x0_m = 0.5 * (c.bed_length_m - c.window_m);
  spec.length_x_m = c.window_m;
  spec.y0_m = 0;
  spec.length_y_m = c.width_m;
  spec.period_y_m = c.width_m;
  LayerMap layer = effective_depth_map(spheres, spec);
  layer.name = c.layer_name;
  layer.info.source = LayerSource::dem;
  layer.info.material = c.material;
  layer.info.nominal_thickness_um = c.gap_m * 1e6;
  layer.info.traverse_mm_s = c.traverse_m_s * 1e3;
  if (c.spreader == "roller") {
    layer.info.roller_rpm = c.counter_rotation ? c.rpm : -c.rpm;
    layer.info.roller_diameter_mm = c.roller_diameter_m * 1e3;
    layer.info.runout_um = 0.0;
  }
  res.in_heap = 0, res.in_bed = 0;
  for (std::size_t i = 0; i < p.size(); ++i)
    (p.x[i] < c.bed_length_m ? res.in_bed : res.in_heap) += 1;
  res.initial = initial;
  res.lost = lost;
  res.settle_steps = settle_steps;
  res.settle_time_s = settle_time;
  res.spread_steps = sim->steps_done();
  res.spread_time_s = sim->time_s();
  res.dt_s = dt;
  res.heap_reused = heap_reused;
  res.settled = settled;
  res.at_rest = at_rest;
  res.neighbour_builds = sim->neighbour_builds();
  res.plan_resplits = sim->plan_resplits();
  res.wall_s = std::chrono::duration<double>(Clock::now() - wall_start).count();
  res.particle_steps_per_s = throughput();
  auto& prov = layer.info.provenance;
  for (const auto& [k, v] : opt.provenance)
    prov[k] = v;
  prov["config"] = config_toml;
  prov["seed"] = std::to_string(c.seed);
  prov["layerscope_version"] = fmt::format("{} ({})", kVersion, kGitRevision);
  prov["window_x_mm"] =
      fmt::format("{:.9g} {:.9g}", spec.x0_m * 1e3,
                  (spec.x0_m + static_cast<double>(spec.pixels_x()) * c.pixel_m) * 1e3);
  prov["window_y_mm"] =
      fmt::format("0 {:.9g}", static_cast<double>(spec.pixels_y()) * c.pixel_m * 1e3);
  prov["periodic_y_mm"] = fmt::format("{:.9g}", spec.period_y_m * 1e3);
  prov["subsample"] = std::to_string(spec.subsample);
  prov["particles"] = fmt::format("initial {}, in bed {}, in heap beyond the bed {}, lost {}",
                                  initial, res.in_bed, res.in_heap, lost);
  prov["heap"] = heap_source.empty() ? "settled in this run" : heap_source;
  prov["settled"] = settled ? "true" : "false";
  prov["at_rest"] = at_rest ? "true" : "false";

  // 4. output ------------------------------------------------------------------------------
  write_atomically(opt.output, opt.force, [&](const fs::path& tmp) {
    write_layers_h5(tmp, {layer}, true);
    H5 f{H5Fopen(tmp.c_str(), H5F_ACC_RDWR, H5P_DEFAULT), H5Fclose};
    if (f.id < 0) throw OutputError(fmt::format("{}: cannot reopen", tmp.string()));
    h5::write_attr(f.id, "config", config_toml);
    write_particles_group(
        f.id, "particles", p,
        {{"period_y_m", c.width_m},
         {"window_x0_m", spec.x0_m},
         {"window_x1_m", spec.x0_m + static_cast<double>(spec.pixels_x()) * c.pixel_m},
         {"time_s", sim->time_s()}});
    {
      H5 g{H5Gcreate2(f.id, "roller_forces", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose};
      h5::write_attr(
          g.id, "description",
          std::string("force and torque (about the spreader centre) exerted by the particles "
                      "on the spreader, sampled every output.force_sample_us"));
      h5::write_attr(g.id, "spreader", c.spreader);
      for (auto& [name, v] : forces.columns()) {
        const char* u = name == "time_s"              ? "s"
                        : name == "centre_x_m"        ? "m"
                        : name.rfind("force", 0) == 0 ? "N"
                                                      : "N m";
        h5::write_vector(g.id, name, *v, u);
      }
    }
    {
      H5 g{H5Gcreate2(f.id, "run", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose};
      h5::write_attr(g.id, "particles_initial", static_cast<double>(initial));
      h5::write_attr(g.id, "particles_in_bed", static_cast<double>(res.in_bed));
      h5::write_attr(g.id, "particles_in_heap", static_cast<double>(res.in_heap));
      h5::write_attr(g.id, "particles_lost", static_cast<double>(lost));
      h5::write_attr(g.id, "settle_time_s", settle_time);
      h5::write_attr(g.id, "settle_steps", static_cast<double>(settle_steps));
      h5::write_attr(g.id, "spread_time_s", sim->time_s());
      h5::write_attr(g.id, "spread_steps", static_cast<double>(sim->steps_done()));
      h5::write_attr(g.id, "dt_s", dt);
      h5::write_attr(g.id, "neighbour_builds", static_cast<double>(res.neighbour_builds));
      h5::write_attr(g.id, "plan_resplits", static_cast<double>(res.plan_resplits));
      const auto& pt = sim->phase_times();
      h5::write_attr(g.id, "time_pairs_s", pt.pairs);
      h5::write_attr(g.id, "time_gather_walls_s", pt.walls);
      h5::write_attr(g.id, "time_neighbours_s", pt.neighbours);
      h5::write_attr(g.id, "time_integration_s", pt.integration);
      h5::write_attr(g.id, "wall_time_s", res.wall_s);
      h5::write_attr(g.id, "particle_steps_per_s", res.particle_steps_per_s);
      h5::write_attr(g.id, "heap", prov["heap"]);
      h5::write_attr(g.id, "settled", settled ? 1.0 : 0.0);
      h5::write_attr(g.id, "at_rest", at_rest ? 1.0 : 0.0);
    }
    if (snapshot_count > 0) {
      H5 g{H5Gcreate2(f.id, "snapshots", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose};
      for (std::size_t k = 0; k < snapshot_count; ++k) {
        const auto src = fs::path(snap_dir) / fmt::format("snap_{:05d}.h5", k);
        H5 sf{H5Fopen(src.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose};
        if (sf.id < 0) throw InputError(fmt::format("{}: snapshot missing", src.string()));
        if (H5Ocopy(sf.id, "particles", g.id, fmt::format("{:05d}", k).c_str(), H5P_DEFAULT,
                    H5P_DEFAULT) < 0)
          throw OutputError(fmt::format("copying snapshot {} failed", src.string()));
      }
    }
  });
  std::error_code ec;
  fs::remove(ckpt, ec);  // the run is complete
  res.layer = std::move(layer);
  return res;
}

}  // namespace layerscope::dem

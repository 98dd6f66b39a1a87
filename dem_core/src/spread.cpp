// The spreading scenario: heap generation and settling, spreader pass, ray casting, output.
#include "layerscope/dem/spread.hpp"

#include <fmt/format.h>
#include <hdf5.h>
#include <spdlog/spdlog.h>

#include <signal.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <numbers>
#include <random>

#include "hopper.hpp"
#include "layerscope/dem/depth.hpp"
#include "layerscope/dem/io/vtk.hpp"
#include "layerscope/dem/lammps_data.hpp"
#include "layerscope/dem/simulation.hpp"
#include "layerscope/error.hpp"
#include "layerscope/h5_util.hpp"
#include "layerscope/output_lock.hpp"
#include "layerscope/stats.hpp"
#include "layerscope/store.hpp"
#include "layerscope/version.hpp"
#include "particles_h5.hpp"
#include "spread_geometry.hpp"

namespace layerscope::dem {

void write_particles_group(hid_t loc, const char* name, const Particles& p,
                           const std::map<std::string, double>& attrs) {
  h5::Handle g{H5Gcreate2(loc, name, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose};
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

namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

using H5 = h5::Handle;
using h5::read_text_attr;
std::vector<double> read_vec(hid_t g, const char* name, const std::string& file) {
  return h5::read_vector(g, name, file, "/particles");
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
  std::vector<std::pair<std::string, const std::vector<double>*>> columns() const {
    const auto cols = const_cast<ForceHistory*>(this)->columns();  // (the same, read-only)
    return {cols.begin(), cols.end()};
  }
};

std::vector<PlaneWall> settle_walls(const SpreadConfig& c) {
  return {PlaneWall{{0, 0, 0}, {0, 0, 1}, {}, "substrate"},
          PlaneWall{{0, 0, 0}, {1, 0, 0}, {}, "heap_back"},
          PlaneWall{{c.heap_length_m, 0, 0}, {-1, 0, 0}, {}, "heap_front"}};
}

/// The driver's state beside the simulation: exactly what a checkpoint's /scenario group saves
/// (to_extra) and a resume restores (from_extra, where a missing key is an error naming it).
struct SpreadState {
  std::string phase = "settle";  // "settle", "deposit" (the hopper) or "spread"
  std::string heap_source;       // the reused heap file and its SHA-256, or empty
  double settle_time_s = 0, rest_since_s = -1, next_snapshot_s = 0;
  std::uint64_t settle_steps = 0;
  std::size_t lost = 0, initial = 0, snapshot_count = 0;
  bool heap_reused = false, settled = true;
  ForceHistory forces;
  PvdSeries pvd;                     // the snapshots written so far
  std::optional<HeapExtent> extent;  // fixed when spreading starts
  // The hopper: the next layer, the particles released so far, when the last left (−1: not
  // yet), and the settled deposit (its map is written beside the layer's).
  std::uint64_t hopper_layer = 0;
  std::size_t hopper_released = 0;
  double hopper_done_s = -1;
  std::vector<double> deposit_x, deposit_y, deposit_z, deposit_r;

  CheckpointExtra to_extra(const SpreadConfig& c, const std::optional<Geometry>& geo) const;
  static SpreadState from_extra(const CheckpointExtra& e, const std::string& file);
};

CheckpointExtra SpreadState::to_extra(const SpreadConfig& c,
                                      const std::optional<Geometry>& geo) const {
  CheckpointExtra e;
  e.texts["phase"] = phase;
  e.texts["heap_source"] = heap_source;
  // The random-number state: every draw is made when the heap's particles are created (sizes,
  // lattice jitter); stepping draws none, so the seed is the whole state a resumed run needs.
  e.texts["rng"] = fmt::format(
      "std::mt19937_64: radii seeded with {}, lattice jitter with {} (seed ^ {:#x}); all draws "
      "made when the heap was created, none while stepping",
      c.seed, c.seed ^ kJitterSeedMix, kJitterSeedMix);
  e.numbers["settle_time_s"] = settle_time_s;
  e.numbers["settle_steps"] = static_cast<double>(settle_steps);
  e.numbers["rest_since_s"] = rest_since_s;
  e.numbers["lost"] = static_cast<double>(lost);
  e.numbers["initial"] = static_cast<double>(initial);
  e.numbers["snapshot_count"] = static_cast<double>(snapshot_count);
  e.numbers["next_snapshot_s"] = next_snapshot_s;
  e.numbers["heap_reused"] = heap_reused ? 1 : 0;
  e.numbers["settled"] = settled ? 1 : 0;
  for (auto& [name, v] : forces.columns())
    e.arrays["force_" + name] = *v;
  std::vector<double> st;
  for (const auto& en : pvd.entries)
    st.push_back(en.first);
  e.arrays["snapshot_times"] = st;
  if (extent) e.arrays["heap_extent"] = {extent->xmin, extent->top, extent->rmax};
  if (c.scenario == "hopper") {
    e.numbers["hopper_layer"] = static_cast<double>(hopper_layer);
    e.numbers["hopper_released"] = static_cast<double>(hopper_released);
    e.numbers["hopper_done_s"] = hopper_done_s;
    e.arrays["deposit_x"] = deposit_x, e.arrays["deposit_y"] = deposit_y;
    e.arrays["deposit_z"] = deposit_z, e.arrays["deposit_r"] = deposit_r;
  }
  if (geo) {  // for progress estimates outside (bench/spread_seed.sh); not read back
    e.numbers["spreader_start_x_m"] =
        c.spreader == "roller" ? geo->roller.centre_x0_m : geo->blade.x_max_m;
    e.numbers["spread_end_s"] = geo->spread_end_s;
  }
  return e;
}

SpreadState SpreadState::from_extra(const CheckpointExtra& e, const std::string& file) {
  const auto missing = [&](const std::string& kind, const std::string& key) {
    return InputError(fmt::format("{}: checkpoint /scenario has no {} '{}'", file, kind, key));
  };
  const auto number = [&](const std::string& key) {
    const auto it = e.numbers.find(key);
    if (it == e.numbers.end()) throw missing("attribute", key);
    return it->second;
  };
  const auto text = [&](const std::string& key) {
    const auto it = e.texts.find(key);
    if (it == e.texts.end()) throw missing("attribute", key);
    return it->second;
  };
  const auto array = [&](const std::string& key, std::size_t at_least) {
    const auto it = e.arrays.find(key);
    if (it == e.arrays.end()) throw missing("dataset", key);
    if (it->second.size() < at_least) {
      throw InputError(fmt::format("{}: checkpoint dataset '{}' holds {} values, {} needed", file,
                                   key, it->second.size(), at_least));
    }
    return it->second;
  };
  SpreadState s;
  s.phase = text("phase");
  if (s.phase != "settle" && s.phase != "deposit" && s.phase != "spread")
    throw InputError(fmt::format("{}: checkpoint phase '{}' is none of settle, deposit and spread",
                                 file, s.phase));
  s.heap_source = text("heap_source");
  s.settle_time_s = number("settle_time_s");
  s.settle_steps = static_cast<std::uint64_t>(number("settle_steps"));
  s.rest_since_s = number("rest_since_s");
  s.lost = static_cast<std::size_t>(number("lost"));
  s.initial = static_cast<std::size_t>(number("initial"));
  s.snapshot_count = static_cast<std::size_t>(number("snapshot_count"));
  s.next_snapshot_s = number("next_snapshot_s");
  s.heap_reused = number("heap_reused") != 0;
  s.settled = number("settled") != 0;
  for (auto& [name, v] : s.forces.columns())
    *v = array("force_" + name, 0);
  const auto times = array("snapshot_times", s.snapshot_count);
  for (std::size_t k = 0; k < s.snapshot_count; ++k)
    s.pvd.entries.emplace_back(times[k], fmt::format("snap_{:05d}.vtp", k));
  if (s.phase == "spread") {
    const auto hx = array("heap_extent", 3);
    s.extent = HeapExtent{hx[0], hx[1], hx[2]};
  }
  if (e.numbers.count("hopper_layer")) {
    s.hopper_layer = static_cast<std::uint64_t>(number("hopper_layer"));
    s.hopper_released = static_cast<std::size_t>(number("hopper_released"));
    s.hopper_done_s = number("hopper_done_s");
    s.deposit_x = array("deposit_x", 0), s.deposit_y = array("deposit_y", 0);
    s.deposit_z = array("deposit_z", 0), s.deposit_r = array("deposit_r", 0);
    const std::size_t n = s.deposit_x.size();
    if (s.deposit_y.size() != n || s.deposit_z.size() != n || s.deposit_r.size() != n)
      throw InputError(fmt::format("{}: checkpoint deposit arrays differ in length", file));
  }
  return s;
}

/// One invocation of the scenario as its stages (run()): preflight, start (resume, reuse a heap
/// or make one), settle, spread, effective depth, output.
class SpreadRun {
 public:
  SpreadRun(const SpreadConfig& config, const SpreadOptions& opt, const SpreadCallbacks& cb);
  SpreadResult run();

 private:
  void preflight() const;
  void resume_from_checkpoint();
  void reuse_heap();
  void make_heap();
  void use_initial();
  void settle();
  void start_deposit();  // the hopper's first layer on the plate's simulation
  void deposit();        // the hopper's release and the deposit's settling
  void release_layer();
  void finish_settling();  // times, the deposit's map, the heap saved; a fresh simulation spreads
  void keep_deposit(const Particles& p);  // the settled deposit, for its map
  void save_heap(const Particles& heap);
  void start_spreading();
  void spread();
  void snapshot();
  void remove_lost_particles(double t);
  /// The rms speed of the bed's particles away from the parked spreader.
  double bed_rms_speed(double t) const;
  LayerMap depth_map(DepthGridSpec& spec, SpreadResult& res) const;
  /// The map of spheres over the analysis window (spec filled), named and described.
  LayerMap window_map(const SphereSet& spheres, DepthGridSpec& spec, const std::string& name) const;
  void write_output(const std::vector<LayerMap>& layers, const DepthGridSpec& spec,
                    const SpreadResult& res) const;
  void run_batch(std::uint64_t steps);
  void between_batches();  // checkpoint on time, stop on request
  void report(double end_estimate) const;
  double run_seconds() const {
    return std::chrono::duration<double>(Clock::now() - t_run_).count();
  }
  double throughput() const {
    const double s = run_seconds();
    return s > 0 ? particle_steps_ / s : 0.0;
  }
  Simulation& sim() { return *sim_; }
  const Simulation& sim() const { return *sim_; }

  SpreadConfig c_;
  const SpreadOptions& opt_;
  const SpreadCallbacks& cb_;
  Clock::time_point wall_start_;
  std::string config_toml_, heap_toml_, ckpt_, snap_dir_;
  Domain domain_;
  SimulationSettings settings_;
  SpreadState st_;
  std::optional<Simulation> sim_;
  std::optional<Geometry> geo_;
  std::optional<Particles> initial_;    // --initial: the LAMMPS state, shifted to our origin
  std::optional<HopperSource> hopper_;  // scenario hopper
  Clock::time_point last_ckpt_, t_run_;
  std::uint64_t steps_this_run_ = 0;
  double particle_steps_ = 0;
  bool at_rest_ = true;
};

SpreadRun::SpreadRun(const SpreadConfig& config, const SpreadOptions& opt,
                     const SpreadCallbacks& cb)
    : c_(config), opt_(opt), cb_(cb) {
  if (!c_.initial_file.empty()) initial_ = load_initial_state(c_);
  c_.resolve();
  if (c_.scenario == "hopper") hopper_.emplace(c_);
  wall_start_ = Clock::now();
  config_toml_ = c_.to_toml();
  heap_toml_ = c_.heap_toml();
  const std::string& ckpt_base = opt.settle_only ? opt.heap : opt.output;
  ckpt_ = opt.checkpoint.empty() ? ckpt_base + ".checkpoint.h5" : opt.checkpoint;
  snap_dir_ = opt.snapshot_dir.empty() ? (fs::path(opt.output).parent_path() /
                                          (fs::path(opt.output).stem().string() + "_snapshots"))
                                             .string()
                                       : opt.snapshot_dir;
  domain_.period_y_m = c_.width_m;
  settings_ = simulation_settings(c_);
}

void SpreadRun::preflight() const {
  if (opt_.settle_only && opt_.heap.empty() && !(opt_.settled && !opt_.checkpoint.empty()))
    throw ConfigError("dem spread: no heap file to settle");
  if (!opt_.settle_only && opt_.output.empty()) throw ConfigError("dem spread: no output file");
  if (!opt_.settle_only && fs::exists(opt_.output) && !opt_.force) {
    throw OutputError(fmt::format("{} exists; use --force to replace it", opt_.output));
  }
  if (!opt_.resume && fs::exists(ckpt_) && !opt_.force) {
    throw OutputError(fmt::format(
        "{} holds the checkpoint of an unfinished run: continue it with --resume, or discard it "
        "with --force",
        ckpt_));
  }
  if (opt_.resume && !fs::exists(ckpt_)) {
    throw InputError(fmt::format("--resume: no checkpoint {}", ckpt_));
  }
  if (c_.snapshot_interval_s > 0 && !opt_.resume && fs::exists(snap_dir_) &&
      !fs::is_empty(snap_dir_) && !opt_.force) {
    throw OutputError(fmt::format("snapshot directory {} is not empty; use --force", snap_dir_));
  }
  const auto parent = fs::path(opt_.output).parent_path();
  if (!parent.empty() && !fs::is_directory(parent)) {
    throw OutputError(fmt::format("{}: directory {} does not exist", opt_.output, parent.string()));
  }
}

void SpreadRun::resume_from_checkpoint() {
  const std::string saved = Simulation::read_checkpoint_config(ckpt_);
  if (saved != config_toml_) {
    throw ConfigError(fmt::format("--resume: {} was written with another configuration ({})", ckpt_,
                                  first_difference(saved, config_toml_)));
  }
  st_ = SpreadState::from_extra(Simulation::read_checkpoint_extra(ckpt_), ckpt_);
  if (st_.phase == "settle") {
    sim_.emplace(Simulation::load_checkpoint(ckpt_, c_.law, domain_, settings_, settle_walls(c_),
                                             std::nullopt));
  } else if (st_.phase == "deposit") {
    sim_.emplace(Simulation::load_checkpoint(ckpt_, c_.law, domain_, settings_,
                                             {PlaneWall{{0, 0, 0}, {0, 0, 1}, {}, "substrate"}},
                                             std::nullopt));
  } else {
    geo_ = spreader_geometry(c_, *st_.extent);
    std::optional<Roller> ro;
    std::optional<Blade> bl;
    if (c_.spreader == "roller")
      ro = geo_->roller;
    else
      bl = geo_->blade;
    sim_.emplace(Simulation::load_checkpoint(ckpt_, c_.law, domain_, settings_,
                                             {PlaneWall{{0, 0, 0}, {0, 0, 1}, {}, "substrate"}}, ro,
                                             bl));
  }
  spdlog::info("resuming {} at t = {:.6g} s (step {})", ckpt_, sim().time_s(), sim().steps_done());
}

void SpreadRun::reuse_heap() {
  std::string made_with;
  Particles heap = read_particles_group(opt_.heap, made_with);
  if (made_with != heap_toml_) {
    throw ConfigError(fmt::format("{}: this settled heap was made with another configuration ({})",
                                  opt_.heap, first_difference(made_with, heap_toml_)));
  }
  st_.heap_reused = true;
  st_.heap_source = opt_.heap + " (" + sha256_file(opt_.heap) + ")";
  if (hopper_) keep_deposit(heap);
  st_.initial = heap.size();
  st_.phase = "spread";
  sim_.emplace(std::move(heap), c_.law, domain_, settings_);
  spdlog::info("reusing the settled heap {} ({} particles)", opt_.heap, st_.initial);
}

void SpreadRun::use_initial() {
  st_.initial = initial_->size();
  st_.phase = "spread";
  st_.heap_source = fmt::format("initial state {} ({}, units {})", c_.initial_file,
                                sha256_file(c_.initial_file), c_.initial_units);
  sim_.emplace(std::move(*initial_), c_.law, domain_, settings_);
  initial_.reset();
  spdlog::info("starting from the LAMMPS state {} ({} particles)", c_.initial_file, st_.initial);
}

void SpreadRun::make_heap() {
  Particles p = make_heap_particles(c_);
  st_.initial = p.size();
  sim_.emplace(std::move(p), c_.law, domain_, settings_);
  for (const auto& w : settle_walls(c_))
    sim().add_wall(w);
  spdlog::info("settling {} particles in a {:.3g} mm heap box (dt {:.3g} µs)", st_.initial,
               c_.heap_length_m * 1e3, sim().dt_s() * 1e6);
}

void SpreadRun::run_batch(std::uint64_t steps) {
  sim().run(steps);
  steps_this_run_ += steps;
  particle_steps_ += static_cast<double>(steps) * static_cast<double>(sim().particles().size());
}

void SpreadRun::between_batches() {
  const bool stop_steps = opt_.stop_after_steps > 0 && steps_this_run_ >= opt_.stop_after_steps;
  const double wall_min = std::chrono::duration<double>(Clock::now() - wall_start_).count() / 60;
  const bool stop_wall = opt_.walltime_minutes > 0 && wall_min >= opt_.walltime_minutes;
  const bool stop_signal = cb_.stop_requested && cb_.stop_requested();
  const bool due = std::chrono::duration<double>(Clock::now() - last_ckpt_).count() >=
                   60 * c_.checkpoint_minutes;
  if (due || stop_steps || stop_wall || stop_signal) {
    sim().save_checkpoint(ckpt_, config_toml_, true, st_.to_extra(c_, geo_));
    last_ckpt_ = Clock::now();
  }
  if (stop_steps || stop_wall || stop_signal) {
    // What this invocation did, for batch jobs that stop and resume (the whole run's figures
    // go to /run at the end).
    const auto& pt = sim().phase_times();
    spdlog::info(
        "this invocation: {} steps in {:.1f} s, {:.3g} particle-steps/s; pairs {:.1f} s, "
        "gather + walls {:.1f} s, neighbour builds {:.1f} s, integration {:.1f} s",
        steps_this_run_, run_seconds(), throughput(), pt.pairs, pt.walls, pt.neighbours,
        pt.integration);
    throw Interrupted(fmt::format(
        "stopped at t = {:.6g} s (step {}) after writing the checkpoint {}; continue with the "
        "same command and --resume",
        sim().time_s(), sim().steps_done(), ckpt_));
  }
}

void SpreadRun::report(double end_estimate) const {
  if (!cb_.progress) return;
  SpreadProgress pr;
  pr.phase = st_.phase == "settle"    ? "settling"
             : st_.phase == "deposit" ? "depositing"
                                      : "spreading";
  pr.time_s = sim().time_s();
  pr.end_estimate_s = end_estimate;
  pr.steps = sim().steps_done();
  pr.particles = sim().particles().size();
  pr.particle_steps_per_s = throughput();
  cb_.progress(pr);
}

void SpreadRun::settle() {
  const double dt = sim().dt_s();
  const auto check = static_cast<std::uint64_t>(std::max(1.0, std::round(0.5e-3 / dt)));
  while (true) {
    run_batch(check);
    const double v = rms_speed(sim().particles());
    report(c_.settle_max_time_s);
    if (sim().time_s() >= c_.settle_min_time_s && v < c_.settle_rms_speed_m_s) break;
    if (sim().time_s() >= c_.settle_max_time_s) {
      st_.settled = false;
      spdlog::warn("the heap did not settle within {:.4g} ms (rms speed {:.3g} mm/s); going on",
                   c_.settle_max_time_s * 1e3, v * 1e3);
      break;
    }
    between_batches();
  }
  finish_settling();
}

void SpreadRun::finish_settling() {
  st_.settle_time_s = sim().time_s();
  st_.settle_steps = sim().steps_done();
  Particles heap = sim().particles();
  if (st_.phase == "deposit") keep_deposit(heap);
  if (!opt_.heap.empty()) save_heap(heap);
  st_.phase = "spread";
  sim_.emplace(std::move(heap), c_.law, domain_, settings_);
}

void SpreadRun::save_heap(const Particles& heap) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);  // errors come back as exceptions
  write_atomically(opt_.heap, opt_.force, [&](const fs::path& tmp) {
    H5 f{H5Fcreate(tmp.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT), H5Fclose};
    if (f.id < 0) throw OutputError(fmt::format("{}: cannot create", opt_.heap));
    h5::write_attr(f.id, "format", std::string("layerscope-dem-heap/1"));
    h5::write_attr(f.id, "layerscope_version", fmt::format("{} ({})", kVersion, kGitRevision));
    h5::write_attr(f.id, "heap_config", heap_toml_);
    h5::write_attr(f.id, "settle_time_s", st_.settle_time_s);
    h5::write_attr(f.id, "surface_energy_mj_m2", c_.surface_energy_mj_m2);
    write_particles_group(f.id, "particles", heap, {{"period_y_m", c_.width_m}});
  });
  st_.heap_source = opt_.heap + " (made by this run)";
  spdlog::info("settled heap saved to {}", opt_.heap);
}

void SpreadRun::start_deposit() {
  st_.phase = "deposit";
  const Particles none;
  Particles first = hopper_->layer(0, 0, 0.0, none);
  st_.hopper_layer = 1, st_.hopper_released = first.size();
  st_.initial = hopper_->dose();
  sim_.emplace(std::move(first), c_.law, domain_, settings_);
  sim().add_wall(PlaneWall{{0, 0, 0}, {0, 0, 1}, {}, "substrate"});
  spdlog::info(
      "hopper: {} particles in {} layers from {:.3g} to {:.3g} mm at {:.3g} mm/s, exit {:.3g} mm "
      "above the plate (dt {:.3g} µs)",
      hopper_->dose(), hopper_->layers(), c_.hopper.start_x_m * 1e3, c_.hopper.end_x_m * 1e3,
      c_.hopper.traverse_m_s * 1e3, c_.hopper.height_m * 1e3, sim().dt_s() * 1e6);
}

void SpreadRun::release_layer() {
  Particles p =
      hopper_->layer(st_.hopper_layer, st_.hopper_released, sim().time_s(), sim().particles());
  ++st_.hopper_layer;
  st_.hopper_released += p.size();
  sim().add_particles(p);
  if (st_.hopper_released == hopper_->dose()) st_.hopper_done_s = sim().time_s();
  // The exit stays blocked only when the deposit reaches it.
  if (st_.hopper_layer > 2 * hopper_->layers() + 1000) {
    throw AnalysisError(fmt::format(
        "hopper: {} of {} particles released after {} layers; the deposit blocks the exit "
        "(raise hopper.height_mm or widen hopper.slot_width_mm)",
        st_.hopper_released, hopper_->dose(), st_.hopper_layer));
  }
}

void SpreadRun::deposit() {
  const double dt = sim().dt_s();
  const std::uint64_t per_layer = c_.hopper_steps_per_layer();
  const auto check = static_cast<std::uint64_t>(std::max(1.0, std::round(0.5e-3 / dt)));
  const double end_estimate = c_.hopper.release_time_s() + c_.settle_min_time_s;
  while (true) {
    const bool releasing = st_.hopper_released < hopper_->dose();
    if (releasing) release_layer();
    run_batch(releasing ? per_layer : check);
    report(end_estimate);
    if (st_.hopper_done_s >= 0) {
      const double since = sim().time_s() - st_.hopper_done_s;
      const double v = rms_speed(sim().particles());
      if (since >= c_.settle_min_time_s && v < c_.settle_rms_speed_m_s) break;
      if (since >= c_.settle_max_time_s) {
        st_.settled = false;
        spdlog::warn(
            "the deposit did not settle within {:.4g} ms (rms speed {:.3g} mm/s); going on",
            c_.settle_max_time_s * 1e3, v * 1e3);
        break;
      }
    }
    between_batches();
  }
  finish_settling();
}

void SpreadRun::keep_deposit(const Particles& p) {
  st_.deposit_x = p.x, st_.deposit_y = p.y, st_.deposit_z = p.z, st_.deposit_r = p.radius;
}

void SpreadRun::start_spreading() {
  if (geo_) return;  // (resumed while spreading)
  st_.extent = heap_extent(sim().particles());
  geo_ = spreader_geometry(c_, *st_.extent);
  sim().add_wall(PlaneWall{{0, 0, 0}, {0, 0, 1}, {}, "substrate"});
  if (c_.spreader == "roller")
    sim().set_roller(geo_->roller);
  else
    sim().set_blade(geo_->blade);
}

void SpreadRun::snapshot() {
  fs::create_directories(snap_dir_);
  const std::string base = fmt::format("snap_{:05d}", st_.snapshot_count);
  write_vtp((fs::path(snap_dir_) / (base + ".vtp")).string(), sim().particles(), sim().time_s(),
            true);
  write_atomically(fs::path(snap_dir_) / (base + ".h5"), true, [&](const fs::path& tmp) {
    H5 f{H5Fcreate(tmp.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT), H5Fclose};
    write_particles_group(f.id, "particles", sim().particles(),
                          {{"time_s", sim().time_s()}, {"period_y_m", c_.width_m}});
  });
  st_.pvd.entries.emplace_back(sim().time_s(), base + ".vtp");
  st_.pvd.write((fs::path(snap_dir_) / "snapshots.pvd").string(), true);
  ++st_.snapshot_count;
  st_.next_snapshot_s += c_.snapshot_interval_s;
}

void SpreadRun::remove_lost_particles(double t) {
  // Lost particles: outside the domain box; counted and removed.
  const auto& p = sim().particles();
  std::vector<std::uint8_t> keep(p.size(), 1);
  bool any = false;
  for (std::size_t i = 0; i < p.size(); ++i) {
    if (p.x[i] < geo_->x_lost_lo || p.x[i] > geo_->x_lost_hi || p.z[i] < geo_->z_lost_lo ||
        p.z[i] > geo_->z_lost_hi) {
      keep[i] = 0, any = true;
    }
  }
  if (any) {
    const std::size_t k = sim().remove_particles(keep);
    st_.lost += k;
    spdlog::debug("t = {:.6g} s: {} particle(s) left the domain ({} in all)", t, k, st_.lost);
  }
}

double SpreadRun::bed_rms_speed(double t) const {
  const double R = 0.5 * c_.roller_diameter_m;
  const double rmax = c_.radii.max_m;
  const Vec3 rc = geo_->roller.centre(t);
  return rms_speed(sim().particles(), [&](std::size_t i) {
    const auto& q = sim().particles();
    if (q.x[i] >= c_.bed_length_m) return false;
    if (c_.spreader == "roller") {
      const double dx = q.x[i] - rc.x, dz = q.z[i] - rc.z;
      return dx * dx + dz * dz > (R + 2 * rmax + 50e-6) * (R + 2 * rmax + 50e-6);
    }
    return true;
  });
}

void SpreadRun::spread() {
  const double dt = sim().dt_s();
  const auto chunk = static_cast<std::uint64_t>(std::max(1.0, std::round(c_.force_sample_s / dt)));
  while (true) {
    if (c_.snapshot_interval_s > 0 && sim().time_s() + 0.5 * dt >= st_.next_snapshot_s) snapshot();
    run_batch(chunk);
    const double t = sim().time_s();
    const Vec3 centre = c_.spreader == "roller"
                            ? geo_->roller.centre(t)
                            : Vec3{geo_->blade.x_max_m + geo_->blade.shift(t), 0, 0};
    st_.forces.add(t, centre.x, sim().roller_force(), sim().roller_torque());
    remove_lost_particles(t);
    report(geo_->spread_end_s + 0.2 * c_.rest_max_time_s);
    if (t >= geo_->spread_end_s) {
      const double v = bed_rms_speed(t);
      if (st_.rest_since_s < 0) st_.rest_since_s = t;
      if (v < c_.rest_rms_speed_m_s) break;
      if (t - st_.rest_since_s >= c_.rest_max_time_s) {
        at_rest_ = false;
        spdlog::warn("the layer was not at rest {:.4g} ms after the pass (rms {:.3g} mm/s)",
                     c_.rest_max_time_s * 1e3, v * 1e3);
        break;
      }
    }
    between_batches();
  }
  if (c_.snapshot_interval_s > 0) snapshot();
}

LayerMap SpreadRun::depth_map(DepthGridSpec& spec, SpreadResult& res) const {
  const auto& p = sim().particles();
  SphereSet spheres;
  for (std::size_t i = 0; i < p.size(); ++i)
    spheres.add(p.x[i], p.y[i], p.z[i], p.radius[i]);
  LayerMap layer = window_map(spheres, spec, c_.layer_name);
  res.in_heap = 0, res.in_bed = 0;
  for (std::size_t i = 0; i < p.size(); ++i)
    (p.x[i] < c_.bed_length_m ? res.in_bed : res.in_heap) += 1;
  res.initial = st_.initial;
  res.lost = st_.lost;
  res.settle_steps = st_.settle_steps;
  res.settle_time_s = st_.settle_time_s;
  res.spread_steps = sim().steps_done();
  res.spread_time_s = sim().time_s();
  res.dt_s = sim().dt_s();
  res.heap_reused = st_.heap_reused;
  res.settled = st_.settled;
  res.at_rest = at_rest_;
  res.neighbour_builds = sim().neighbour_builds();
  res.plan_resplits = sim().plan_resplits();
  res.wall_s = std::chrono::duration<double>(Clock::now() - wall_start_).count();
  res.particle_steps_per_s = throughput();
  auto& prov = layer.info.provenance;
  prov["particles"] = fmt::format("initial {}, in bed {}, in heap beyond the bed {}, lost {}",
                                  st_.initial, res.in_bed, res.in_heap, st_.lost);
  prov["at_rest"] = at_rest_ ? "true" : "false";
  return layer;
}

LayerMap SpreadRun::window_map(const SphereSet& spheres, DepthGridSpec& spec,
                               const std::string& name) const {
  spec.pixel_m = c_.pixel_m;
  spec.subsample = c_.subsample;
  spec.x0_m = c_.window_x_m ? (*c_.window_x_m)[0] : 0.5 * (c_.bed_length_m - c_.window_m);
  spec.length_x_m = c_.window_x_m ? (*c_.window_x_m)[1] - (*c_.window_x_m)[0] : c_.window_m;
  spec.y0_m = 0;
  spec.length_y_m = c_.width_m;
  spec.period_y_m = c_.width_m;
  LayerMap layer = effective_depth_map(spheres, spec);
  layer.name = name;
  layer.info.source = LayerSource::dem;
  layer.info.material = c_.material;
  layer.info.nominal_thickness_um = c_.gap_m * 1e6;
  layer.info.traverse_mm_s = c_.traverse_m_s * 1e3;
  if (c_.spreader == "roller") {
    layer.info.roller_rpm = c_.counter_rotation ? c_.rpm : -c_.rpm;
    layer.info.roller_diameter_mm = c_.roller_diameter_m * 1e3;
    layer.info.runout_um = 0.0;
  }
  auto& prov = layer.info.provenance;
  for (const auto& [k, v] : opt_.provenance)
    prov[k] = v;
  prov["config"] = config_toml_;
  prov["seed"] = std::to_string(c_.seed);
  prov["layerscope_version"] = fmt::format("{} ({})", kVersion, kGitRevision);
  prov["window_x_mm"] =
      fmt::format("{:.9g} {:.9g}", spec.x0_m * 1e3,
                  (spec.x0_m + static_cast<double>(spec.pixels_x()) * c_.pixel_m) * 1e3);
  prov["window_y_mm"] =
      fmt::format("0 {:.9g}", static_cast<double>(spec.pixels_y()) * c_.pixel_m * 1e3);
  prov["periodic_y_mm"] = fmt::format("{:.9g}", spec.period_y_m * 1e3);
  prov["subsample"] = std::to_string(spec.subsample);
  prov["heap"] = st_.heap_source.empty()
                     ? (hopper_ ? "deposited by the hopper in this run" : "settled in this run")
                     : st_.heap_source;
  prov["settled"] = st_.settled ? "true" : "false";
  prov["scenario"] = c_.scenario;
  return layer;
}

void SpreadRun::write_output(const std::vector<LayerMap>& layers, const DepthGridSpec& spec,
                             const SpreadResult& res) const {
  const auto& p = sim().particles();
  const auto& prov = layers.back().info.provenance;
  write_atomically(opt_.output, opt_.force, [&](const fs::path& tmp) {
    write_layers_h5(tmp, layers, true);
    H5 f{H5Fopen(tmp.c_str(), H5F_ACC_RDWR, H5P_DEFAULT), H5Fclose};
    if (f.id < 0) throw OutputError(fmt::format("{}: cannot reopen", tmp.string()));
    h5::write_attr(f.id, "config", config_toml_);
    write_particles_group(
        f.id, "particles", p,
        {{"period_y_m", c_.width_m},
         {"window_x0_m", spec.x0_m},
         {"window_x1_m", spec.x0_m + static_cast<double>(spec.pixels_x()) * c_.pixel_m},
         {"time_s", sim().time_s()}});
    {
      H5 g{H5Gcreate2(f.id, "roller_forces", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose};
      h5::write_attr(
          g.id, "description",
          std::string("force and torque (about the spreader centre) exerted by the particles "
                      "on the spreader, sampled every output.force_sample_us"));
      h5::write_attr(g.id, "spreader", c_.spreader);
      if (c_.spreader == "roller") {  // its kinematics, for drawing it at any time
        const Roller& ro = geo_->roller;
        h5::write_attr(g.id, "roller_radius_m", ro.radius_m);
        h5::write_attr(g.id, "roller_centre_x0_m", ro.centre_x0_m);
        h5::write_attr(g.id, "roller_centre_z_m", ro.centre_z_m);
        h5::write_attr(g.id, "roller_traverse_m_s", ro.traverse_m_s);
        h5::write_attr(g.id, "roller_stop_x_m", ro.stop_x_m);
        h5::write_attr(g.id, "roller_omega_rad_s", ro.omega_rad_s);
      }
      for (auto& [name, v] : st_.forces.columns()) {
        const char* u = name == "time_s"              ? "s"
                        : name == "centre_x_m"        ? "m"
                        : name.rfind("force", 0) == 0 ? "N"
                                                      : "N m";
        h5::write_vector(g.id, name, *v, u);
      }
    }
    {
      H5 g{H5Gcreate2(f.id, "run", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose};
      h5::write_attr(g.id, "particles_initial", static_cast<double>(st_.initial));
      h5::write_attr(g.id, "particles_in_bed", static_cast<double>(res.in_bed));
      h5::write_attr(g.id, "particles_in_heap", static_cast<double>(res.in_heap));
      h5::write_attr(g.id, "particles_lost", static_cast<double>(st_.lost));
      h5::write_attr(g.id, "settle_time_s", st_.settle_time_s);
      h5::write_attr(g.id, "settle_steps", static_cast<double>(st_.settle_steps));
      h5::write_attr(g.id, "spread_time_s", sim().time_s());
      h5::write_attr(g.id, "spread_steps", static_cast<double>(sim().steps_done()));
      h5::write_attr(g.id, "dt_s", sim().dt_s());
      h5::write_attr(g.id, "neighbour_builds", static_cast<double>(res.neighbour_builds));
      h5::write_attr(g.id, "plan_resplits", static_cast<double>(res.plan_resplits));
      const auto& pt = sim().phase_times();
      h5::write_attr(g.id, "time_pairs_s", pt.pairs);
      h5::write_attr(g.id, "time_gather_walls_s", pt.walls);
      h5::write_attr(g.id, "time_neighbours_s", pt.neighbours);
      h5::write_attr(g.id, "time_integration_s", pt.integration);
      h5::write_attr(g.id, "wall_time_s", res.wall_s);
      h5::write_attr(g.id, "particle_steps_per_s", res.particle_steps_per_s);
      h5::write_attr(g.id, "heap", prov.at("heap"));
      h5::write_attr(g.id, "scenario", c_.scenario);
      if (hopper_) {
        h5::write_attr(g.id, "hopper_layers", static_cast<double>(st_.hopper_layer));
        h5::write_attr(g.id, "hopper_released", static_cast<double>(st_.hopper_released));
        h5::write_attr(g.id, "hopper_last_release_s", st_.hopper_done_s);
      }
      h5::write_attr(g.id, "settled", st_.settled ? 1.0 : 0.0);
      h5::write_attr(g.id, "at_rest", at_rest_ ? 1.0 : 0.0);
    }
    if (st_.snapshot_count > 0) {
      H5 g{H5Gcreate2(f.id, "snapshots", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose};
      for (std::size_t k = 0; k < st_.snapshot_count; ++k) {
        const auto src = fs::path(snap_dir_) / fmt::format("snap_{:05d}.h5", k);
        H5 sf{H5Fopen(src.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose};
        if (sf.id < 0) throw InputError(fmt::format("{}: snapshot missing", src.string()));
        if (H5Ocopy(sf.id, "particles", g.id, fmt::format("{:05d}", k).c_str(), H5P_DEFAULT,
                    H5P_DEFAULT) < 0)
          throw OutputError(fmt::format("copying snapshot {} failed", src.string()));
      }
    }
  });
}

/// Temporaries that a killed writer of `target` left beside it (".<name>.tmp-<pid>-<hex>" of a
/// process that no longer runs) are removed: the target itself is whole (renamed into place).
void remove_stale_temporaries(const fs::path& target) {
  std::error_code ec;
  const fs::path dir = target.has_parent_path() ? target.parent_path() : fs::path(".");
  const std::string prefix = "." + target.filename().string() + ".tmp-";
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    const std::string name = e.path().filename().string();
    if (name.rfind(prefix, 0) != 0) continue;
    const long pid = std::strtol(name.c_str() + prefix.size(), nullptr, 10);
    if (pid > 0 && ::kill(static_cast<pid_t>(pid), 0) != 0 && errno == ESRCH)
      fs::remove(e.path(), ec);
  }
}

SpreadResult SpreadRun::run() {
  // One process per output (and its checkpoint); a heap is settled by one process while the
  // others that need it wait, then reuse it.
  std::optional<OutputLock> out_lock, heap_lock;
  if (!opt_.settle_only) {
    out_lock.emplace(opt_.output, OutputLock::Wait::no, "being written (with its checkpoint)");
  }
  if (!opt_.heap.empty() && !initial_) {
    heap_lock.emplace(opt_.heap, OutputLock::Wait::yes, "being settled",
                      [](const std::string& heap, long pid) {
                        spdlog::info("{}: being settled by process {}; waiting for it", heap, pid);
                      });
  }
  preflight();
  remove_stale_temporaries(ckpt_);
  remove_stale_temporaries(opt_.output);
  if (opt_.resume) {
    resume_from_checkpoint();
  } else if (initial_) {
    use_initial();
  } else if (!opt_.heap.empty() && fs::exists(opt_.heap)) {
    reuse_heap();
  } else if (hopper_) {
    start_deposit();
  } else {
    make_heap();
  }
  last_ckpt_ = Clock::now();
  t_run_ = Clock::now();
  if (st_.phase == "settle") settle();
  if (st_.phase == "deposit") deposit();
  heap_lock.reset();       // the heap is saved (or was there)
  if (opt_.settle_only) {  // the heap is saved (or was there): no spreading
    if (opt_.settled) *opt_.settled = sim().particles();
    std::error_code ec;
    fs::remove(ckpt_, ec);
    SpreadResult res;
    res.initial = st_.initial;
    res.settle_steps = st_.settle_steps;
    res.settle_time_s = st_.settle_time_s;
    res.settled = st_.settled;
    res.heap_reused = st_.heap_reused;
    res.dt_s = sim().dt_s();
    res.wall_s = std::chrono::duration<double>(Clock::now() - wall_start_).count();
    res.particle_steps_per_s = throughput();
    return res;
  }
  start_spreading();
  spread();
  SpreadResult res;
  DepthGridSpec spec;
  std::vector<LayerMap> layers;
  if (hopper_) {  // the deposit before the spreader, in the same window
    SphereSet spheres;
    for (std::size_t i = 0; i < st_.deposit_x.size(); ++i)
      spheres.add(st_.deposit_x[i], st_.deposit_y[i], st_.deposit_z[i], st_.deposit_r[i]);
    layers.push_back(window_map(spheres, spec, c_.layer_name + "_deposit"));
    layers.back().info.provenance["particles"] = fmt::format(
        "the hopper's settled deposit of {} particles, before the spreader", st_.deposit_x.size());
  }
  layers.push_back(depth_map(spec, res));
  write_output(layers, spec, res);
  std::error_code ec;
  fs::remove(ckpt_, ec);  // the run is complete
  res.layer = std::move(layers.back());
  return res;
}
}  // namespace

SimulationSettings simulation_settings(const SpreadConfig& c) {
  SimulationSettings s;
  s.dt_s = c.time_step_s();
  s.skin_m = c.skin_m;
  s.skin_max_factor = c.skin_max_factor;
  s.skin_lookahead_steps = c.skin_lookahead_steps;
  s.overlap_limit_fraction = c.overlap_limit_fraction;
  return s;
}

Particles load_initial_state(SpreadConfig& c) {
  // The state's box gives the periodic width, the bed and the substrate (its lower z face).
  LammpsState b = read_lammps_state(c.initial_file, c.initial_units, c.density_kg_m3);
  c.width_m = b.box_hi[1] - b.box_lo[1];
  c.bed_length_m = b.box_hi[0] - b.box_lo[0];
  c.count = b.particles.size();
  auto& p = b.particles;
  for (std::size_t i = 0; i < p.size(); ++i) {
    p.x[i] -= b.box_lo[0], p.y[i] -= b.box_lo[1], p.z[i] -= b.box_lo[2];
    const double r = p.radius[i];
    const double rho = p.mass[i] / (4.0 / 3.0 * std::numbers::pi * r * r * r);
    if (std::abs(rho - c.density_kg_m3) > 1e-6 * c.density_kg_m3) {
      throw ConfigError(fmt::format(
          "{}: atom {} has density {:.9g} kg/m³, the configuration's material ({}) {:.9g} kg/m³",
          c.initial_file, p.id[i], rho, c.material, c.density_kg_m3));
    }
  }
  return std::move(b.particles);
}

Particles read_heap_file(const std::string& file, const SpreadConfig* config) {
  std::string made_with;
  Particles p = read_particles_group(file, made_with);
  if (config) {
    SpreadConfig c = *config;
    c.resolve();
    const std::string want = c.heap_toml();
    if (made_with != want) {
      throw ConfigError(
          fmt::format("{}: this settled heap was made with another configuration ({})", file,
                      first_difference(made_with, want)));
    }
  }
  return p;
}

SpreadResult run_spread(const SpreadConfig& config, const SpreadOptions& opt,
                        const SpreadCallbacks& cb) {
  return SpreadRun(config, opt, cb).run();
}

}  // namespace layerscope::dem

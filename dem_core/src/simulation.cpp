/// The simulation's set-up (walls, roller, blade, particle removal), the time loop (run: the
/// velocity-Verlet step with its phases) and the force evaluation as a sequence of phases; the
/// phases themselves are in neighbour_list.cpp, force_plan.cpp, pair_phase.cpp, wall_phase.cpp
/// and integration.cpp.
#include "layerscope/dem/simulation.hpp"

#include <fmt/format.h>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <utility>

#include "layerscope/error.hpp"
#include "pair_batch.hpp"
#include "simulation_arrays.hpp"

namespace layerscope::dem {

Simulation::Simulation(Particles particles, ContactLaw law, Domain domain,
                       SimulationSettings settings)
    : p_(std::move(particles)), law_(std::move(law)), domain_(domain), settings_(settings) {
  law_.validate();
  constants_ = law_.constants();
  if (p_.size() == 0) throw ConfigError("simulation: no particle");
  double m_min = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < p_.size(); ++i) {
    m_min = std::min(m_min, p_.mass[i]);
    r_max_ = std::max(r_max_, p_.radius[i]);
  }
  dt_ = settings_.dt_s > 0 ? settings_.dt_s : critical_time_step(law_, m_min);
  if (!(settings_.skin_m > 0)) throw ConfigError("simulation.skin_m: expected > 0");
  touch_.assign(p_.size(), 0);
  inv_period_y_ = domain_.period_y_m > 0 ? 1.0 / domain_.period_y_m : 0.0;
  const double reach = 2.0 * r_max_ + law_.interaction_range_m();  // the interaction diameter
  if (domain_.period_y_m > 0 && domain_.period_y_m < reach) {
    throw ConfigError(fmt::format(
        "domain.period_y_m = {:.6g} m is less than the largest interaction diameter {:.6g} m "
        "(2 × the largest radius + the interaction range): a particle would touch its own image",
        domain_.period_y_m, reach));
  }
  // Wide periods hold three cells of the largest cut-off (with the largest skins) across, so the
  // ±1 neighbour cells are distinct and each pair meets through one image only.
  const double h_max = 0.5 * settings_.skin_m * std::max(1.0, settings_.skin_max_factor);
  narrow_ = domain_.period_y_m > 0 && domain_.period_y_m < 3.0 * (reach + 2.0 * h_max);
}

void Simulation::add_wall(const PlaneWall& w) {
  PlaneWall wall = w;
  const double len = norm(wall.normal);
  if (!(len > 0)) throw ConfigError(fmt::format("wall '{}': normal has zero length", w.name));
  wall.normal = wall.normal / len;
  if (walls_.size() >= kMaxWalls)
    throw ConfigError(fmt::format("wall '{}': at most {} plane walls", w.name, kMaxWalls));
  walls_.push_back(wall);
  wall_history_.emplace_back(p_.size());
  refresh_touch();
  forces_valid_ = false;
}

void Simulation::set_roller(const Roller& r) {
  r.validate();
  roller_ = r;
  roller_history_.assign(p_.size(), {});
  roller_f_.assign(p_.size(), {});
  roller_t_.assign(p_.size(), {});
  refresh_touch();
  forces_valid_ = false;
}

void Simulation::set_blade(const Blade& b) {
  b.validate();
  blade_ = b;
  blade_history_.assign(p_.size(), {});
  refresh_touch();
  forces_valid_ = false;
}

Vec3 Simulation::separation(std::size_t i, std::size_t j) const {
  Vec3 d{p_.x[j] - p_.x[i], p_.y[j] - p_.y[i], p_.z[j] - p_.z[i]};
  if (domain_.period_y_m > 0) d.y -= domain_.period_y_m * std::nearbyint(d.y * inv_period_y_);
  return d;
}

Vec3 Simulation::pair_separation(std::size_t q) const {
  const std::size_t i = pair_i_[q], j = pair_j_[q];
  if (!narrow_) return separation(i, j);
  return {p_.x[j] - p_.x[i], p_.y[j] - p_.y[i] + pair_m_[q] * domain_.period_y_m,
          p_.z[j] - p_.z[i]};
}

bool Simulation::remove_wall(const std::string& name) {
  for (std::size_t w = 0; w < walls_.size(); ++w) {
    if (walls_[w].name == name) {
      walls_.erase(walls_.begin() + static_cast<std::ptrdiff_t>(w));
      wall_history_.erase(wall_history_.begin() + static_cast<std::ptrdiff_t>(w));
      refresh_touch();
      return true;
    }
  }
  return false;
}

void Simulation::add_particles(const Particles& more) {
  if (more.size() == 0) return;
  double r_max = r_max_;
  for (const double r : more.radius)
    r_max = std::max(r_max, r);
  const double reach = 2.0 * r_max + law_.interaction_range_m();
  const double h_max = 0.5 * settings_.skin_m * std::max(1.0, settings_.skin_max_factor);
  const bool narrow = domain_.period_y_m > 0 && domain_.period_y_m < 3.0 * (reach + 2.0 * h_max);
  if (narrow != narrow_ || (domain_.period_y_m > 0 && domain_.period_y_m < reach)) {
    throw ConfigError(fmt::format(
        "adding particles of radius up to {:.6g} m to a period of {:.6g} m would change how its "
        "images are found; start with the largest particle",
        r_max, domain_.period_y_m));
  }
  r_max_ = r_max;
  const std::size_t n0 = p_.size();
  p_.append(more);
  const std::size_t n = p_.size();
  for (std::size_t i = n0; i < n; ++i) {  // the weight alone (no partner within reach)
    p_.fx[i] = p_.mass[i] * domain_.gravity.x, p_.fy[i] = p_.mass[i] * domain_.gravity.y;
    p_.fz[i] = p_.mass[i] * domain_.gravity.z;
    p_.tx[i] = p_.ty[i] = p_.tz[i] = 0.0;
  }
  for (auto& h : wall_history_)
    h.resize(n);
  if (roller_) roller_history_.resize(n), roller_f_.resize(n), roller_t_.resize(n);
  if (blade_) blade_history_.resize(n);
  touch_.resize(n, 0);
  // Reference positions of the old size: the next evaluation rebuilds the list (skin_exceeded).
  x0_.clear(), y0_.clear(), z0_.clear(), half_skin_.clear();
  drift_excess_.reset();
  records_valid_ = false;
}

std::size_t Simulation::remove_particles(const std::vector<std::uint8_t>& keep) {
  const std::size_t n = p_.size();
  if (keep.size() != n)
    throw ConfigError("remove_particles: mask size differs from particle count");
  std::vector<std::uint32_t> new_index(n, UINT32_MAX);
  std::size_t m = 0;
  for (std::size_t i = 0; i < n; ++i)
    if (keep[i]) new_index[i] = static_cast<std::uint32_t>(m++);
  if (m == n) return 0;
  if (m == 0) throw AnalysisError("every particle has left the domain");
  restore_key_order();
  auto squeeze = [&](auto& v) {
    if (v.size() != n) return;
    std::size_t k = 0;
    for (std::size_t i = 0; i < n; ++i)
      if (keep[i]) v[k++] = v[i];
    v.resize(m);
  };
  p_.compact(keep);
  for (auto& h : wall_history_)
    squeeze(h);
  squeeze(roller_history_), squeeze(roller_f_), squeeze(roller_t_), squeeze(blade_history_);
  squeeze(touch_);
  squeeze(x0_), squeeze(y0_), squeeze(z0_), squeeze(half_skin_);
  // The index map is monotonic, so the (i, j) order of the pair list is preserved.
  std::size_t k = 0;
  const auto arrays = histories_.arrays();
  for (std::size_t q = 0; q < pair_i_.size(); ++q) {
    if (!keep[pair_i_[q]] || !keep[pair_j_[q]]) continue;
    pair_i_[k] = new_index[pair_i_[q]], pair_j_[k] = new_index[pair_j_[q]];
    if (narrow_) pair_m_[k] = pair_m_[q];
    for (auto* v : arrays)
      (*v)[k] = (*v)[q];
    ++k;
  }
  pair_i_.resize(k), pair_j_.resize(k);
  if (narrow_) pair_m_.resize(k);
  for (auto* v : arrays)
    v->resize(k);
  build_force_plan();
  return n - m;
}

void Simulation::compute_forces() {
  forces(Kicks::none);
}

void Simulation::forces(Kicks kicks) {
  // The drift's records hold unless a re-sort renumbers the particles in the build below (the
  // flag is cleared first, so an exception leaves no stale records behind).
  const bool drift_records = std::exchange(records_valid_, false);
  const std::size_t resorts = resorts_;
  update_neighbours();
  const std::size_t sparse_contacts = pair_phase(drift_records, resorts);
  // The kicks after the forces (run()): the second half kick of a step, and within a run the next
  // step's first half kick and drift, block by block once the block's forces are complete (its
  // force arrays are still in the cache). None when a pair overlaps beyond the limit (the step
  // stops with the positions of its forces).
  if (first_bad_pair_ < pair_i_.size()) kicks = Kicks::none;
  wall_phase(kicks);
  resplit_if_many_sparse_contacts(sparse_contacts);
}

void Simulation::update_neighbours() {
  const auto t0 = Clock::now();
  if (skin_exceeded(std::exchange(drift_excess_, std::nullopt))) build_neighbours();
  times_.neighbours += since(t0);
}

void Simulation::resplit_if_many_sparse_contacts(std::size_t sparse_contacts) {
  // Contacts made since the split run in the sparse lanes' slow path (after a build of a bed at
  // rest, every contact: all histories were fresh). When they are many the plan is re-split now,
  // from this evaluation's contacts: the state alone decides (not the threads), and a checkpoint
  // (between steps) stores the new split. Not after a guard stop (it names a pair by index).
  const std::size_t n = p_.size();
  const bool finite = first_nonfinite_ >= n && first_bad_wall_ >= n;
  if (finite && first_bad_pair_ >= pair_i_.size() && settings_.resplit_min_contacts != SIZE_MAX &&
      sparse_contacts > dense_pairs_ / 8 + settings_.resplit_min_contacts)
    resplit();
}

void Simulation::step() {
  run(1);
}

void Simulation::run(std::size_t steps) {
  if (steps == 0) return;
  if (!forces_valid_) {
    force_time_ = time_;
    setup_evaluation_ = constants_.history_always && step_ == 0;
    forces(Kicks::none);
    setup_evaluation_ = false;
  }
  // The first half kick and drift, in blocks of particles (the records for the AVX2 and AVX-512
  // lanes are written from the block's fresh values; with track, the largest skin excess for the
  // neighbour check).
  auto t0 = Clock::now();
  {
    const std::size_t n = p_.size();
    const batch::KickArrays a = kick_arrays(true);
    const bool track = x0_.size() == n && half_skin_.size() == n;
    constexpr std::size_t kKickBlock = 512;
    const auto nb = static_cast<std::ptrdiff_t>((n + kKickBlock - 1) / kKickBlock);
    const double h = 0.5 * dt_, dt = dt_;
    double e1 = -1e300;
#pragma omp parallel for schedule(static) reduction(max : e1)
    for (std::ptrdiff_t blk = 0; blk < nb; ++blk) {
      const std::size_t lo = static_cast<std::size_t>(blk) * kKickBlock;
      batch::kick(a, lo, std::min(n, lo + kKickBlock), h, dt, 1, true, track, e1);
    }
    if (track) drift_excess_ = e1;
    if (a.pos4) records_valid_ = true;
  }
  times_.integration += since(t0);
  for (std::size_t s = 0; s < steps; ++s) {
    // Move prescribed walls (the roller's pose is a function of the time of the forces).
    t0 = Clock::now();
    for (auto& w : walls_)
      w.point += dt_ * w.velocity;
    force_time_ = time_ + dt_;
    times_.integration += since(t0);
    // Neighbour update (inside forces() when the skin is exceeded), forces, and block by block
    // the second half kick; within a run fused with the next step's first half kick and drift.
    forces(s + 1 < steps ? Kicks::fused_with_next_step : Kicks::second_half);
    // Guard (evaluated inside forces()): NaN or runaway overlap stops the run with step,
    // particle and contact named.
    if (first_bad_pair_ < pair_i_.size()) {
      const PairContact pc{pair_i_[first_bad_pair_], pair_j_[first_bad_pair_], {}};
      throw AnalysisError(fmt::format(
          "DEM step {} (t = {:.6g} s): particles {} and {} overlap by {:.3g} m, more than {} of "
          "the smaller radius; reduce the time step or check the stiffness",
          step_ + 1, time_ + dt_, p_.id[pc.i], p_.id[pc.j],
          p_.radius[pc.i] + p_.radius[pc.j] - norm(pair_separation(first_bad_pair_)),
          settings_.overlap_limit_fraction));
    }
    if (first_bad_wall_ < p_.size()) throw AnalysisError(wall_overlap_message());
    if (first_nonfinite_ < p_.size()) {
      throw AnalysisError(
          fmt::format("DEM step {} (t = {:.6g} s): particle {} has a non-finite position, force "
                      "or angular velocity",
                      step_ + 1, time_ + dt_, p_.id[first_nonfinite_]));
    }
    time_ += dt_;
    ++step_;
  }
}

double Simulation::kinetic_energy() const {
  double e = 0.0;
  for (std::size_t i = 0; i < p_.size(); ++i) {
    e += 0.5 * p_.mass[i] * (p_.vx[i] * p_.vx[i] + p_.vy[i] * p_.vy[i] + p_.vz[i] * p_.vz[i]);
    e += 0.5 * p_.inertia[i] * (p_.wx[i] * p_.wx[i] + p_.wy[i] * p_.wy[i] + p_.wz[i] * p_.wz[i]);
  }
  return e;
}

double Simulation::spring_energy() const {
  double e = 0.0;
  const double k = law_.normal.stiffness_n_m;
  for (std::size_t q = 0; q < pair_i_.size(); ++q) {
    const double gap = norm(pair_separation(q)) - p_.radius[pair_i_[q]] - p_.radius[pair_j_[q]];
    if (gap < 0) e += 0.5 * k * gap * gap;
  }
  for (const auto& w : walls_) {
    for (std::size_t i = 0; i < p_.size(); ++i) {
      const double gap = dot(p_.position(i) - w.point, w.normal) - p_.radius[i];
      if (gap < 0) e += 0.5 * k * gap * gap;
    }
  }
  if (roller_) {
    const RollerPose pose(*roller_, time_);  // the facet nodes once, not per particle
    RollerContactSet contacts;
    for (std::size_t i = 0; i < p_.size(); ++i) {
      roller_contacts(pose, p_.position(i), p_.radius[i], 0.0, contacts);
      for (int c = 0; c < contacts.n; ++c) {
        const double gap = contacts.c[static_cast<std::size_t>(c)].gap;
        e += 0.5 * k * gap * gap;
      }
    }
  }
  return e;
}

}  // namespace layerscope::dem

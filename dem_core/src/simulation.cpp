#include "layerscope/dem/simulation.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <unordered_map>

#include "layerscope/error.hpp"

namespace layerscope::dem {

Simulation::Simulation(Particles particles, ContactLaw law, Domain domain,
                       SimulationSettings settings)
    : p_(std::move(particles)), law_(std::move(law)), dom_(domain), set_(settings) {
  law_.validate();
  if (p_.size() == 0) throw ConfigError("simulation: no particle");
  double m_min = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < p_.size(); ++i) {
    m_min = std::min(m_min, p_.mass[i]);
    r_max_ = std::max(r_max_, p_.radius[i]);
  }
  dt_ = set_.dt_s > 0 ? set_.dt_s : critical_time_step(law_, m_min);
  if (!(set_.skin_m > 0)) throw ConfigError("simulation.skin_m: expected > 0");
  if (dom_.period_y_m > 0 && dom_.period_y_m < 3.0 * (2.0 * r_max_ + law_.interaction_range_m())) {
    throw ConfigError(fmt::format(
        "domain.period_y_m = {} m is less than three interaction diameters", dom_.period_y_m));
  }
}

void Simulation::add_wall(const PlaneWall& w) {
  PlaneWall wall = w;
  const double len = norm(wall.normal);
  if (!(len > 0)) throw ConfigError(fmt::format("wall '{}': normal has zero length", w.name));
  wall.normal = wall.normal / len;
  walls_.push_back(wall);
  wall_history_.emplace_back(p_.size());
  forces_valid_ = false;
}

void Simulation::set_roller(const Roller& r) {
  r.validate();
  roller_ = r;
  roller_history_.assign(p_.size(), {});
  roller_f_.assign(p_.size(), {});
  roller_t_.assign(p_.size(), {});
  forces_valid_ = false;
}

void Simulation::set_blade(const Blade& b) {
  b.validate();
  blade_ = b;
  blade_history_.assign(p_.size(), {});
  forces_valid_ = false;
}

Vec3 Simulation::separation(std::size_t i, std::size_t j) const {
  Vec3 d{p_.x[j] - p_.x[i], p_.y[j] - p_.y[i], p_.z[j] - p_.z[i]};
  if (dom_.period_y_m > 0) d.y -= dom_.period_y_m * std::nearbyint(d.y / dom_.period_y_m);
  return d;
}

bool Simulation::skin_exceeded() const {
  if (x0_.size() != p_.size()) return true;
  const double lim2 = 0.25 * set_.skin_m * set_.skin_m;
  const auto n = static_cast<std::ptrdiff_t>(p_.size());
  bool moved = false;
#pragma omp parallel for schedule(static) reduction(|| : moved)
  for (std::ptrdiff_t k = 0; k < n; ++k) {
    const auto i = static_cast<std::size_t>(k);
    double dy = p_.y[i] - y0_[i];
    if (dom_.period_y_m > 0) dy -= dom_.period_y_m * std::nearbyint(dy / dom_.period_y_m);
    const double dx = p_.x[i] - x0_[i], dz = p_.z[i] - z0_[i];
    moved = moved || (dx * dx + dy * dy + dz * dz > lim2);
  }
  return moved;
}

void Simulation::build_neighbours() {
  const std::size_t n = p_.size();
  const double reach = 2.0 * r_max_ + law_.interaction_range_m() + set_.skin_m;
  double xmin = 1e300, xmax = -1e300, zmin = 1e300, zmax = -1e300;
  for (std::size_t i = 0; i < n; ++i) {
    xmin = std::min(xmin, p_.x[i]), xmax = std::max(xmax, p_.x[i]);
    zmin = std::min(zmin, p_.z[i]), zmax = std::max(zmax, p_.z[i]);
  }
  const auto cells = [&](double lo, double hi) {
    return std::max<long>(1, static_cast<long>(std::floor((hi - lo) / reach)) + 1);
  };
  const long nx = cells(xmin, xmax), nz = cells(zmin, zmax);
  long ny = 1;
  const double ly = dom_.period_y_m;
  if (ly > 0) ny = std::max<long>(1, static_cast<long>(std::floor(ly / reach)));
  if (ny < 3) ny = 1;
  const double cy = ly > 0 ? ly / static_cast<double>(ny) : 1.0;
  auto cell_of = [&](std::size_t i, long& ix, long& iy, long& iz) {
    ix = std::min(nx - 1, static_cast<long>((p_.x[i] - xmin) / reach));
    iz = std::min(nz - 1, static_cast<long>((p_.z[i] - zmin) / reach));
    if (ny > 1) {
      double y = p_.y[i] - ly * std::floor(p_.y[i] / ly);
      iy = std::min(ny - 1, static_cast<long>(y / cy));
    } else {
      iy = 0;
    }
  };
  // Counting sort of particles into cells.
  const long ncell = nx * ny * nz;
  std::vector<std::uint32_t> head(static_cast<std::size_t>(ncell) + 1, 0), order(n);
  std::vector<long> cid(n);
  for (std::size_t i = 0; i < n; ++i) {
    long ix, iy, iz;
    cell_of(i, ix, iy, iz);
    cid[i] = (iz * ny + iy) * nx + ix;
    ++head[static_cast<std::size_t>(cid[i]) + 1];
  }
  for (long c = 0; c < ncell; ++c)
    head[static_cast<std::size_t>(c) + 1] += head[static_cast<std::size_t>(c)];
  {
    std::vector<std::uint32_t> fill(head.begin(), head.end() - 1);
    for (std::size_t i = 0; i < n; ++i)
      order[fill[static_cast<std::size_t>(cid[i])]++] = static_cast<std::uint32_t>(i);
  }
  // Old histories by particle ids, so they survive the rebuild.
  std::unordered_map<std::uint64_t, ContactHistory> old;
  auto key = [&](std::uint32_t i, std::uint32_t j) {
    return (static_cast<std::uint64_t>(p_.id[i]) << 32) ^ static_cast<std::uint64_t>(p_.id[j]);
  };
  for (const auto& pc : pairs_) {
    const auto& h = pc.history;
    if (norm(h.tangential_spring) > 0 || norm(h.rolling_spring) > 0 || !h.tangential_stick ||
        !h.rolling_stick) {
      old[key(pc.i, pc.j)] = h;
    }
  }
  std::vector<PairContact> pairs;
  for (std::size_t i = 0; i < n; ++i) {
    long ix, iy, iz;
    cell_of(i, ix, iy, iz);
    for (long dz = -1; dz <= 1; ++dz) {
      const long jz = iz + dz;
      if (jz < 0 || jz >= nz) continue;
      for (long dy = (ny > 1 ? -1 : 0); dy <= (ny > 1 ? 1 : 0); ++dy) {
        const long jy = ((iy + dy) % ny + ny) % ny;
        for (long dx = -1; dx <= 1; ++dx) {
          const long jx = ix + dx;
          if (jx < 0 || jx >= nx) continue;
          const auto c = static_cast<std::size_t>((jz * ny + jy) * nx + jx);
          for (std::uint32_t k = head[c]; k < head[c + 1]; ++k) {
            const std::uint32_t j = order[k];
            if (j <= i) continue;
            const Vec3 d = separation(i, j);
            const double cut =
                p_.radius[i] + p_.radius[j] + law_.interaction_range_m() + set_.skin_m;
            if (dot(d, d) < cut * cut) pairs.push_back({static_cast<std::uint32_t>(i), j, {}});
          }
        }
      }
    }
  }
  std::sort(pairs.begin(), pairs.end(), [](const PairContact& a, const PairContact& b) {
    return a.i != b.i ? a.i < b.i : a.j < b.j;
  });
  for (auto& pc : pairs) {
    if (auto it = old.find(key(pc.i, pc.j)); it != old.end()) pc.history = it->second;
  }
  pairs_ = std::move(pairs);
  contrib_.assign(pairs_.size(), {});
  build_csr();
  x0_ = p_.x, y0_ = p_.y, z0_ = p_.z;
  ++builds_;
}

void Simulation::build_csr() {
  // CSR of pair memberships per particle, in pair order.
  const std::size_t n = p_.size();
  csr_start_.assign(n + 1, 0);
  for (const auto& pc : pairs_)
    ++csr_start_[pc.i + 1], ++csr_start_[pc.j + 1];
  for (std::size_t i = 0; i < n; ++i)
    csr_start_[i + 1] += csr_start_[i];
  csr_pair_.assign(csr_start_[n], 0);
  csr_is_i_.assign(csr_start_[n], 0);
  std::vector<std::uint32_t> fill(csr_start_.begin(), csr_start_.end() - 1);
  for (std::uint32_t k = 0; k < pairs_.size(); ++k) {
    csr_pair_[fill[pairs_[k].i]] = k, csr_is_i_[fill[pairs_[k].i]++] = 1;
    csr_pair_[fill[pairs_[k].j]] = k, csr_is_i_[fill[pairs_[k].j]++] = 0;
  }
}

bool Simulation::remove_wall(const std::string& name) {
  for (std::size_t w = 0; w < walls_.size(); ++w) {
    if (walls_[w].name == name) {
      walls_.erase(walls_.begin() + static_cast<std::ptrdiff_t>(w));
      wall_history_.erase(wall_history_.begin() + static_cast<std::ptrdiff_t>(w));
      return true;
    }
  }
  return false;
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
  squeeze(x0_), squeeze(y0_), squeeze(z0_);
  // The index map is monotonic, so the (i, j) order of the pair list is preserved.
  std::size_t k = 0;
  for (std::size_t q = 0; q < pairs_.size(); ++q) {
    const auto& pc = pairs_[q];
    if (!keep[pc.i] || !keep[pc.j]) continue;
    pairs_[k] = {new_index[pc.i], new_index[pc.j], pc.history};
    contrib_[k] = contrib_[q];
    ++k;
  }
  pairs_.resize(k), contrib_.resize(k);
  build_csr();
  return n - m;
}

namespace {
using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}
}  // namespace

void Simulation::compute_forces() {
  auto t0 = Clock::now();
  if (skin_exceeded()) build_neighbours();
  times_.neighbours += since(t0);
  t0 = Clock::now();
  const std::size_t n = p_.size();
  const auto np = static_cast<std::ptrdiff_t>(pairs_.size());
#pragma omp parallel for schedule(static)
  for (std::ptrdiff_t k = 0; k < np; ++k) {
    auto& pc = pairs_[static_cast<std::size_t>(k)];
    const std::size_t i = pc.i, j = pc.j;
    const Vec3 d = separation(i, j);
    const double dist = norm(d);
    const double gap = dist - p_.radius[i] - p_.radius[j];
    auto& out = contrib_[static_cast<std::size_t>(k)];
    if (gap >= law_.interaction_range_m() || !(dist > 0)) {
      out = {};
      pc.history = {};
      continue;
    }
    ContactGeometry g{d / dist,
                      gap,
                      p_.radius[i],
                      p_.radius[j],
                      p_.mass[i] * p_.mass[j] / (p_.mass[i] + p_.mass[j]),
                      false};
    ContactKinematics kin{p_.velocity(i), p_.omega(i), p_.velocity(j), p_.omega(j)};
    out = law_.compute(g, kin, pc.history, dt_);
  }
  times_.pairs += since(t0);
  t0 = Clock::now();
  const auto nn = static_cast<std::ptrdiff_t>(n);
#pragma omp parallel for schedule(static)
  for (std::ptrdiff_t ii = 0; ii < nn; ++ii) {
    const auto i = static_cast<std::size_t>(ii);
    Vec3 f = p_.mass[i] * dom_.gravity, t;
    for (std::uint32_t e = csr_start_[i]; e < csr_start_[i + 1]; ++e) {
      const auto& c = contrib_[csr_pair_[e]];
      if (csr_is_i_[e]) {
        f += c.force_i, t += c.torque_i;
      } else {
        f -= c.force_i, t += c.torque_j;
      }
    }
    // Walls: the particle is partner i, the wall partner j with R_j = 0, m* = m_i.
    for (std::size_t w = 0; w < walls_.size(); ++w) {
      const auto& wall = walls_[w];
      const double dist = dot(p_.position(i) - wall.point, wall.normal);
      const double gap = dist - p_.radius[i];
      auto& h = wall_history_[w][i];
      if (gap >= law_.interaction_range_m()) {
        h = {};
        continue;
      }
      ContactGeometry g{-wall.normal, gap, p_.radius[i], 0.0, p_.mass[i], true};
      ContactKinematics kin{p_.velocity(i), p_.omega(i), wall.velocity, {}};
      const auto c = law_.compute(g, kin, h, dt_);
      f += c.force_i, t += c.torque_i;
    }
    if (roller_) {
      Vec3 fr, tr;
      const auto contacts = roller_contacts(*roller_, p_.position(i), p_.radius[i],
                                            law_.interaction_range_m(), force_time_);
      if (contacts.empty()) roller_history_[i] = {};
      const Vec3 c0 = roller_->centre(force_time_);
      for (std::size_t k = 0; k < contacts.size(); ++k) {
        const auto& rc = contacts[k];
        ContactHistory scratch;
        ContactHistory& h = k == 0 ? roller_history_[i] : scratch;
        ContactGeometry g{rc.n, rc.gap, p_.radius[i], 0.0, p_.mass[i], true};
        ContactKinematics kin{
            p_.velocity(i), p_.omega(i), roller_->velocity_at(rc.point, force_time_), {}};
        const auto c = law_.compute(g, kin, h, dt_);
        f += c.force_i, t += c.torque_i;
        fr -= c.force_i;
        tr += cross(Vec3{rc.point.x - c0.x, 0.0, rc.point.z - c0.z}, -c.force_i);
      }
      roller_f_[i] = fr;
      roller_t_[i] = tr;
    }
    if (blade_) {
      const auto bc = blade_->contact(p_.position(i), p_.radius[i], force_time_);
      auto& h = blade_history_[i];
      if (!bc || bc->gap >= law_.interaction_range_m()) {
        h = {};
      } else {
        ContactGeometry g{bc->n, bc->gap, p_.radius[i], 0.0, p_.mass[i], true};
        ContactKinematics kin{p_.velocity(i), p_.omega(i), blade_->velocity(force_time_), {}};
        const auto c = law_.compute(g, kin, h, dt_);
        f += c.force_i, t += c.torque_i;
      }
    }
    p_.fx[i] = f.x, p_.fy[i] = f.y, p_.fz[i] = f.z;
    p_.tx[i] = t.x, p_.ty[i] = t.y, p_.tz[i] = t.z;
  }
  if (roller_) {
    roller_force_ = {}, roller_torque_ = {};
    for (std::size_t i = 0; i < n; ++i)
      roller_force_ += roller_f_[i], roller_torque_ += roller_t_[i];
  }
  times_.walls += since(t0);  // per-particle gather of pair forces + substrate + roller
  forces_valid_ = true;
}

void Simulation::step() {
  if (!forces_valid_) {
    force_time_ = time_;
    compute_forces();
  }
  const std::size_t n = p_.size();
  const double h = 0.5 * dt_;
  auto t0 = Clock::now();
  // First half kick and drift.
#pragma omp parallel for schedule(static)
  for (std::size_t i = 0; i < n; ++i) {
    const double im = 1.0 / p_.mass[i], iI = 1.0 / p_.inertia[i];
    p_.vx[i] += h * p_.fx[i] * im, p_.vy[i] += h * p_.fy[i] * im, p_.vz[i] += h * p_.fz[i] * im;
    p_.wx[i] += h * p_.tx[i] * iI, p_.wy[i] += h * p_.ty[i] * iI, p_.wz[i] += h * p_.tz[i] * iI;
    p_.x[i] += dt_ * p_.vx[i], p_.y[i] += dt_ * p_.vy[i], p_.z[i] += dt_ * p_.vz[i];
  }
  // Move prescribed walls (the roller's pose is a function of the time of the forces).
  for (auto& w : walls_)
    w.point += dt_ * w.velocity;
  force_time_ = time_ + dt_;
  times_.integration += since(t0);
  // Neighbour update (inside compute_forces when the skin is exceeded), forces.
  compute_forces();
  t0 = Clock::now();
  // Guard: NaN or runaway overlap stops the run with step, particle and contact named.
  const double lim = set_.overlap_limit_fraction;
  const auto np = static_cast<std::ptrdiff_t>(pairs_.size());
  std::ptrdiff_t bad = np;  // first offending pair, whatever the thread count
#pragma omp parallel for schedule(static) reduction(min : bad)
  for (std::ptrdiff_t k = 0; k < np; ++k) {
    const auto& c = contrib_[static_cast<std::size_t>(k)];
    const auto& pc = pairs_[static_cast<std::size_t>(k)];
    if (c.in_contact && -c.gap > lim * std::min(p_.radius[pc.i], p_.radius[pc.j]))
      bad = std::min(bad, k);
  }
  if (bad < np) {
    const auto i = pairs_[static_cast<std::size_t>(bad)].i,
               j = pairs_[static_cast<std::size_t>(bad)].j;
    const double gap = contrib_[static_cast<std::size_t>(bad)].gap;
    {
      throw AnalysisError(
          fmt::format("DEM step {} (t = {:.6g} s): particles {} and {} overlap by {:.3g} m, more "
                      "than {} of the "
                      "smaller radius; reduce the time step or check the stiffness",
                      step_ + 1, time_ + dt_, p_.id[i], p_.id[j], -gap, lim));
    }
  }
  const auto nn = static_cast<std::ptrdiff_t>(n);
  std::ptrdiff_t nonfinite = nn;
#pragma omp parallel for schedule(static) reduction(min : nonfinite)
  for (std::ptrdiff_t k = 0; k < nn; ++k) {
    const auto i = static_cast<std::size_t>(k);
    if (!std::isfinite(p_.x[i] + p_.y[i] + p_.z[i] + p_.fx[i] + p_.fy[i] + p_.fz[i])) {
      nonfinite = std::min(nonfinite, k);
    }
  }
  if (nonfinite < nn) {
    const auto i = static_cast<std::size_t>(nonfinite);
    {
      throw AnalysisError(
          fmt::format("DEM step {} (t = {:.6g} s): particle {} has a non-finite "
                      "position or force",
                      step_ + 1, time_ + dt_, p_.id[i]));
    }
  }
  // Second half kick.
#pragma omp parallel for schedule(static)
  for (std::size_t i = 0; i < n; ++i) {
    const double im = 1.0 / p_.mass[i], iI = 1.0 / p_.inertia[i];
    p_.vx[i] += h * p_.fx[i] * im, p_.vy[i] += h * p_.fy[i] * im, p_.vz[i] += h * p_.fz[i] * im;
    p_.wx[i] += h * p_.tx[i] * iI, p_.wy[i] += h * p_.ty[i] * iI, p_.wz[i] += h * p_.tz[i] * iI;
  }
  time_ += dt_;
  ++step_;
  times_.integration += since(t0);
}

void Simulation::run(std::size_t steps) {
  for (std::size_t s = 0; s < steps; ++s)
    step();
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
  for (const auto& pc : pairs_) {
    const double gap = norm(separation(pc.i, pc.j)) - p_.radius[pc.i] - p_.radius[pc.j];
    if (gap < 0) e += 0.5 * k * gap * gap;
  }
  for (const auto& w : walls_) {
    for (std::size_t i = 0; i < p_.size(); ++i) {
      const double gap = dot(p_.position(i) - w.point, w.normal) - p_.radius[i];
      if (gap < 0) e += 0.5 * k * gap * gap;
    }
  }
  if (roller_) {
    for (std::size_t i = 0; i < p_.size(); ++i) {
      for (const auto& rc : roller_contacts(*roller_, p_.position(i), p_.radius[i], 0.0, time_)) {
        e += 0.5 * k * rc.gap * rc.gap;
      }
    }
  }
  return e;
}

}  // namespace layerscope::dem

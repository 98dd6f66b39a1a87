#include "layerscope/dem/simulation.hpp"

#include <fmt/format.h>
#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

#include "layerscope/error.hpp"

namespace layerscope::dem {

Simulation::Simulation(Particles particles, ContactLaw law, Domain domain,
                       SimulationSettings settings)
    : p_(std::move(particles)), law_(std::move(law)), dom_(domain), set_(settings) {
  law_.validate();
  lc_ = law_.constants();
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

namespace {
/// Cell grid of the neighbour search: cubic cells of side `reach` in x and z over the particles'
/// extent, and ny ≥ 3 cells across the period in y (else one).
struct CellGrid {
  double xmin = 0, zmin = 0, reach = 1, ly = 0, cy = 1;
  long nx = 1, ny = 1, nz = 1;
  long cell(double x, double y, double z, long& ix, long& iy, long& iz) const {
    ix = std::min(nx - 1, static_cast<long>((x - xmin) / reach));
    iz = std::min(nz - 1, static_cast<long>((z - zmin) / reach));
    if (ny > 1) {
      const double w = y - ly * std::floor(y / ly);
      iy = std::min(ny - 1, static_cast<long>(w / cy));
    } else {
      iy = 0;
    }
    return (iz * ny + iy) * nx + ix;
  }
};

CellGrid make_grid(const Particles& p, double reach, double ly) {
  CellGrid g;
  double xmin = 1e300, xmax = -1e300, zmin = 1e300, zmax = -1e300;
  for (std::size_t i = 0; i < p.size(); ++i) {
    xmin = std::min(xmin, p.x[i]), xmax = std::max(xmax, p.x[i]);
    zmin = std::min(zmin, p.z[i]), zmax = std::max(zmax, p.z[i]);
  }
  const auto cells = [&](double lo, double hi) {
    return std::max<long>(1, static_cast<long>(std::floor((hi - lo) / reach)) + 1);
  };
  g.xmin = xmin, g.zmin = zmin, g.reach = reach, g.ly = ly;
  g.nx = cells(xmin, xmax), g.nz = cells(zmin, zmax);
  if (ly > 0) g.ny = std::max<long>(1, static_cast<long>(std::floor(ly / reach)));
  if (g.ny < 3) g.ny = 1;
  g.cy = ly > 0 ? ly / static_cast<double>(g.ny) : 1.0;
  return g;
}

template <class T>
void permute(std::vector<T>& v, const std::vector<std::uint32_t>& perm) {
  if (v.size() != perm.size()) return;
  std::vector<T> out(v.size());
  for (std::size_t k = 0; k < perm.size(); ++k)
    out[k] = v[perm[k]];
  v.swap(out);
}
}  // namespace

void Simulation::resort_by_cell(double reach) {
  const std::size_t n = p_.size();
  const CellGrid grid = make_grid(p_, reach, dom_.period_y_m);
  std::vector<std::pair<long, std::uint32_t>> key(n);
  for (std::size_t i = 0; i < n; ++i) {
    long ix, iy, iz;
    key[i] = {grid.cell(p_.x[i], p_.y[i], p_.z[i], ix, iy, iz), static_cast<std::uint32_t>(i)};
  }
  std::sort(key.begin(), key.end());
  std::vector<std::uint32_t> perm(n), inv(n);  // perm[new] = old
  for (std::size_t k = 0; k < n; ++k)
    perm[k] = key[k].second, inv[key[k].second] = static_cast<std::uint32_t>(k);
  for (auto* v : {&p_.x, &p_.y, &p_.z, &p_.vx, &p_.vy, &p_.vz, &p_.wx, &p_.wy, &p_.wz, &p_.fx,
                  &p_.fy, &p_.fz, &p_.tx, &p_.ty, &p_.tz, &p_.radius, &p_.mass, &p_.inertia})
    permute(*v, perm);
  permute(p_.id, perm);
  for (auto& h : wall_history_)
    permute(h, perm);
  permute(roller_history_, perm), permute(roller_f_, perm), permute(roller_t_, perm);
  permute(blade_history_, perm);
  // Pairs keep their histories under the new indices (i < j; a swapped pair's tangential spring
  // changes sign with the relative velocity, the rolling spring does not).
  for (auto& pc : pairs_) {
    std::uint32_t i = inv[pc.i], j = inv[pc.j];
    if (i > j) {
      std::swap(i, j);
      pc.history.tangential_spring = -1.0 * pc.history.tangential_spring;
    }
    pc.i = i, pc.j = j;
  }
  std::sort(pairs_.begin(), pairs_.end(), [](const PairContact& a, const PairContact& b) {
    return a.i != b.i ? a.i < b.i : a.j < b.j;
  });
}

void Simulation::build_neighbours() {
  const double reach = 2.0 * r_max_ + lc_.range + set_.skin_m;
  if (set_.resort_every_builds > 0 && p_.size() >= set_.resort_min_particles && builds_ > 0 &&
      builds_ % static_cast<std::size_t>(set_.resort_every_builds) == 0) {
    resort_by_cell(reach);
  }
  const std::size_t n = p_.size();
  const CellGrid grid = make_grid(p_, reach, dom_.period_y_m);
  // Counting sort of particles into cells.
  const long ncell = grid.nx * grid.ny * grid.nz;
  std::vector<std::uint32_t> head(static_cast<std::size_t>(ncell) + 1, 0), order(n);
  std::vector<long> cid(n);
  for (std::size_t i = 0; i < n; ++i) {
    long ix, iy, iz;
    cid[i] = grid.cell(p_.x[i], p_.y[i], p_.z[i], ix, iy, iz);
    ++head[static_cast<std::size_t>(cid[i]) + 1];
  }
  for (long c = 0; c < ncell; ++c)
    head[static_cast<std::size_t>(c) + 1] += head[static_cast<std::size_t>(c)];
  {
    std::vector<std::uint32_t> fill(head.begin(), head.end() - 1);
    for (std::size_t i = 0; i < n; ++i)
      order[fill[static_cast<std::size_t>(cid[i])]++] = static_cast<std::uint32_t>(i);
  }
  // Candidate pairs (i < j) per particle, in parallel over contiguous blocks of i; each block's
  // list is sorted by (i, j), so their concatenation in block order is the same for any number
  // of threads.
  const long nx = grid.nx, ny = grid.ny, nz = grid.nz;
  const double range = lc_.range + set_.skin_m;
  const int nthreads = omp_get_max_threads();
  std::vector<std::vector<PairContact>> parts(static_cast<std::size_t>(nthreads));
#pragma omp parallel num_threads(nthreads)
  {
    const auto t = static_cast<std::size_t>(omp_get_thread_num());
    const auto nt = static_cast<std::size_t>(omp_get_num_threads());
    const std::size_t lo = n * t / nt, hi = n * (t + 1) / nt;
    auto& out = parts[t];
    out.reserve((hi - lo) * 8);
    std::vector<std::uint32_t> js;
    for (std::size_t i = lo; i < hi; ++i) {
      long ix, iy, iz;
      grid.cell(p_.x[i], p_.y[i], p_.z[i], ix, iy, iz);
      js.clear();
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
              const double cut = p_.radius[i] + p_.radius[j] + range;
              if (dot(d, d) < cut * cut) js.push_back(j);
            }
          }
        }
      }
      std::sort(js.begin(), js.end());
      for (std::uint32_t j : js)
        out.push_back({static_cast<std::uint32_t>(i), j, {}});
    }
  }
  std::size_t total = 0;
  for (const auto& part : parts)
    total += part.size();
  std::vector<PairContact> pairs;
  pairs.reserve(total);
  for (auto& part : parts)
    pairs.insert(pairs.end(), part.begin(), part.end());
  // Histories carried over by a merge of the two sorted lists (indices are stable between
  // builds; removals and re-sorting remap the old list first).
  std::size_t q = 0;
  for (auto& pc : pairs) {
    while (q < pairs_.size() &&
           (pairs_[q].i < pc.i || (pairs_[q].i == pc.i && pairs_[q].j < pc.j))) {
      ++q;
    }
    if (q < pairs_.size() && pairs_[q].i == pc.i && pairs_[q].j == pc.j)
      pc.history = pairs_[q].history;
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
  const double lim = set_.overlap_limit_fraction;
  std::ptrdiff_t bad = np;  // guard: first pair overlapping beyond the limit, for any thread count
#pragma omp parallel for schedule(static) reduction(min : bad)
  for (std::ptrdiff_t k = 0; k < np; ++k) {
    auto& pc = pairs_[static_cast<std::size_t>(k)];
    const std::size_t i = pc.i, j = pc.j;
    const Vec3 d = separation(i, j);
    const double dist = norm(d);
    const double gap = dist - p_.radius[i] - p_.radius[j];
    auto& out = contrib_[static_cast<std::size_t>(k)];
    if (gap >= lc_.range || !(dist > 0)) {
      out = {};
      auto& h = pc.history;
      if (!h.tangential_stick || !h.rolling_stick || norm2(h.tangential_spring) > 0 ||
          norm2(h.rolling_spring) > 0) {
        h = {};
      }
      continue;
    }
    ContactGeometry g{d / dist,
                      gap,
                      p_.radius[i],
                      p_.radius[j],
                      p_.mass[i] * p_.mass[j] / (p_.mass[i] + p_.mass[j]),
                      false};
    ContactKinematics kin{p_.velocity(i), p_.omega(i), p_.velocity(j), p_.omega(j)};
    out = law_.compute(g, kin, pc.history, dt_, lc_);
    if (-gap > lim * std::min(p_.radius[i], p_.radius[j])) bad = std::min(bad, k);
  }
  first_bad_pair_ = static_cast<std::size_t>(bad);
  times_.pairs += since(t0);
  t0 = Clock::now();
  const auto nn = static_cast<std::ptrdiff_t>(n);
  std::ptrdiff_t nonfinite = nn;  // guard: first particle with a non-finite position or force
#pragma omp parallel for schedule(static) reduction(min : nonfinite)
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
      const auto c = law_.compute(g, kin, h, dt_, lc_);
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
        const auto c = law_.compute(g, kin, h, dt_, lc_);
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
        const auto c = law_.compute(g, kin, h, dt_, lc_);
        f += c.force_i, t += c.torque_i;
      }
    }
    p_.fx[i] = f.x, p_.fy[i] = f.y, p_.fz[i] = f.z;
    p_.tx[i] = t.x, p_.ty[i] = t.y, p_.tz[i] = t.z;
    if (!std::isfinite(p_.x[i] + p_.y[i] + p_.z[i] + f.x + f.y + f.z))
      nonfinite = std::min(nonfinite, ii);
  }
  first_nonfinite_ = static_cast<std::size_t>(nonfinite);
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
  // Guard (evaluated inside compute_forces): NaN or runaway overlap stops the run with step,
  // particle and contact named.
  if (first_bad_pair_ < pairs_.size()) {
    const auto& pc = pairs_[first_bad_pair_];
    throw AnalysisError(fmt::format(
        "DEM step {} (t = {:.6g} s): particles {} and {} overlap by {:.3g} m, more than {} of the "
        "smaller radius; reduce the time step or check the stiffness",
        step_ + 1, time_ + dt_, p_.id[pc.i], p_.id[pc.j], -contrib_[first_bad_pair_].gap,
        set_.overlap_limit_fraction));
  }
  if (first_nonfinite_ < p_.size()) {
    throw AnalysisError(
        fmt::format("DEM step {} (t = {:.6g} s): particle {} has a non-finite position or force",
                    step_ + 1, time_ + dt_, p_.id[first_nonfinite_]));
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
